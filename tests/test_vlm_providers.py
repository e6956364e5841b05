"""The real SDKs against fake servers on 127.0.0.1: every scripted case ends as specified."""

from __future__ import annotations

import logging
from pathlib import Path

import cv2
import numpy as np
import pytest

from fakes.servers import EMPTY, REFUSE, FakeVlmServer, Request, slow, status, text
from fakes.vlmctx import FAKE_KEY, KEY_VARS, frontier_image, make_ctx, vlm_config
from vlmexplore.core.errors import UserError
from vlmexplore.selectors.vlm import make_selector
from vlmexplore.vlm.prompt import MAP_CAPTION, builtin_prompt

PROTOCOLS = ["gemini", "openai", "anthropic"]


def _selector(proto: str, srv: FakeVlmServer, tmp: Path, monkeypatch: pytest.MonkeyPatch, **kw: object):
    monkeypatch.setenv(KEY_VARS[proto], FAKE_KEY)
    cfg = vlm_config(proto, srv.url(proto), **kw)
    return make_selector(cfg, np.random.default_rng(0), tmp)


def _decode(png: bytes) -> np.ndarray:
    return cv2.cvtColor(cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)


def _assert_no_key(tmp: Path, caplog: pytest.LogCaptureFixture, *texts: str) -> None:
    for f in tmp.rglob("*"):
        if f.is_file():
            assert FAKE_KEY.encode() not in f.read_bytes(), f"key written to {f}"
    for rec in caplog.records:
        assert FAKE_KEY not in rec.getMessage()
    for t in texts:
        assert FAKE_KEY not in t


@pytest.mark.parametrize("proto", PROTOCOLS)
def test_good_answer_and_the_papers_order(proto: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    captured: list[int] = []
    with FakeVlmServer([text("2\nThe corridor on the right leads to unexplored rooms.")]) as srv:
        sel = _selector(proto, srv, tmp_path, monkeypatch)
        ch = sel.choose(make_ctx(n=3, captured=captured))
        sel.close()
    assert (ch.index, ch.reason, ch.fallback, ch.calls) == (2, "vlm", False, 1)
    assert "corridor" in ch.reasoning
    assert ch.tokens_in > 0 and ch.tokens_out > 0 and ch.latency_s > 0
    assert captured == [0, 1, 2]  # one image facing each frontier
    (req,) = srv.posts()
    if proto == "gemini":
        assert req.path.endswith("/models/gemini-2.5-pro:generateContent")
        assert req.headers.get("x-goog-api-key") == FAKE_KEY
    elif proto == "openai":
        assert req.path == "/v1/chat/completions"
    else:
        assert req.path == "/v1/messages"
    msgs = req.messages()
    assert len(msgs) == 1 and msgs[0]["role"] == "user"
    parts = msgs[0]["parts"]
    assert [k for k, _ in parts] == ["text", "image", "text"] + ["image", "text"] * 3
    assert parts[0][1] == builtin_prompt("paper_code")
    assert parts[2][1] == MAP_CAPTION
    for i in range(3):
        assert parts[4 + 2 * i][1] == f"Image for Frontier {i}."
        assert np.array_equal(_decode(parts[3 + 2 * i][1]), frontier_image(i))
    map_img = _decode(parts[1][1])
    assert max(map_img.shape[:2]) <= 768 and map_img.shape[2] == 3


@pytest.mark.parametrize("proto", PROTOCOLS)
def test_second_decision_carries_the_first_and_old_images_drop(
        proto: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    with FakeVlmServer([text("1\nfirst"), text("0\nsecond"), text("2\nthird")]) as srv:
        sel = _selector(proto, srv, tmp_path, monkeypatch, keep_images_turns=2)
        c1 = sel.choose(make_ctx(step=1))
        from vlmexplore.core.ports import DecisionRecord, Pose
        sel.outcome(DecisionRecord(1, Pose(0, 0, 0), 3, c1.index, (0.0, 0.0), "reached"))
        sel.choose(make_ctx(step=2))
        sel.choose(make_ctx(step=3))
        sel.close()
    r1, r2, r3 = srv.posts()
    m2 = r2.messages()
    assert [m["role"] for m in m2] == ["user", "model", "user"]
    assert m2[0]["parts"] == r1.messages()[0]["parts"]  # keep_images_turns=2: turn 1 still whole in r2
    assert m2[1]["parts"][0][1].startswith("1")  # the first reply is in the history
    assert "Previous decision: frontier 1" in m2[2]["parts"][0][1] and "reached" in m2[2]["parts"][0][1]
    m3 = r3.messages()
    assert [m["role"] for m in m3] == ["user", "model", "user", "model", "user"]
    n_img = [sum(1 for k, _ in m["parts"] if k == "image") for m in m3]
    assert n_img == [0, 0, 4, 0, 4]  # the oldest turn's images dropped, its text kept
    old = "\n".join(v for _, v in m3[0]["parts"])  # one string where no image is left (OpenAI, Anthropic)
    assert "Image for Frontier 2." in old and "[image omitted]" in old
    if proto != "gemini":
        assert all(isinstance(m3[k]["raw"], str) for k in (0, 1)) and not isinstance(m3[2]["raw"], str)


@pytest.mark.parametrize("proto", PROTOCOLS)
def test_garbage_then_corrective_turn(proto: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    with FakeVlmServer([text("Let me think about the map first..."), text("1\nok")]) as srv:
        sel = _selector(proto, srv, tmp_path, monkeypatch)
        ch = sel.choose(make_ctx())
        sel.close()
    assert (ch.index, ch.reason, ch.fallback, ch.calls) == (1, "vlm:corrected", False, 2)
    kinds = [e["event"] for e in ch.events]
    assert "invalid_reply" in kinds and "corrective_turn" in kinds
    m = srv.posts()[1].messages()  # the corrective turn is in the same chat
    assert [x["role"] for x in m] == ["user", "model", "user"]
    assert "could not be used" in m[2]["parts"][0][1]


@pytest.mark.parametrize("proto", PROTOCOLS)
@pytest.mark.parametrize("bad", ["out_of_range", "garbage", "empty"])
def test_invalid_twice_falls_back_to_nearest(proto: str, bad: str, tmp_path: Path,
                                             monkeypatch: pytest.MonkeyPatch) -> None:
    act = {"out_of_range": text("7\nfar away"), "garbage": text("no idea"), "empty": EMPTY}[bad]
    with FakeVlmServer([act, act]) as srv:
        sel = _selector(proto, srv, tmp_path, monkeypatch)
        ch = sel.choose(make_ctx(path_d=[9.0, 2.5, 4.0]))
        sel.close()
    assert ch.index == 1  # the shortest path
    assert ch.fallback and ch.reason == "fallback:invalid_reply" and ch.calls == 2
    assert [e["event"] for e in ch.events].count("invalid_reply") == 2
    assert ch.events[-1]["event"] == "fallback" and ch.events[-1]["selector"] == "nearest"


@pytest.mark.parametrize("proto", PROTOCOLS)
def test_empty_then_good_is_corrected(proto: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    with FakeVlmServer([EMPTY, text("2")]) as srv:
        sel = _selector(proto, srv, tmp_path, monkeypatch)
        ch = sel.choose(make_ctx())
        sel.close()
    assert (ch.index, ch.reason, ch.calls) == (2, "vlm:corrected", 2)


@pytest.mark.parametrize("proto", PROTOCOLS)
def test_refused_falls_back_without_retry(proto: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    with FakeVlmServer([REFUSE]) as srv:
        sel = _selector(proto, srv, tmp_path, monkeypatch)
        ch = sel.choose(make_ctx(path_d=[3.0, 1.0, 2.0]))
        sel.close()
    assert (ch.index, ch.reason, ch.fallback, ch.calls) == (1, "fallback:refused", True, 1)
    assert len(srv.posts()) == 1


@pytest.mark.parametrize("proto", PROTOCOLS)
def test_500_is_retried_with_the_same_history(proto: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    with FakeVlmServer([text("0"), status(500), text("2\nok")]) as srv:
        sel = _selector(proto, srv, tmp_path, monkeypatch)
        sel.choose(make_ctx(step=1))
        ch = sel.choose(make_ctx(step=2))
        sel.close()
    assert (ch.index, ch.reason, ch.fallback, ch.calls) == (2, "vlm", False, 2)
    ev = [e for e in ch.events if e["event"] in ("fault", "retry")]
    assert ev[0]["error"] == "server_error" and ev[1]["event"] == "retry"
    r_fail, r_retry = srv.posts()[1:]
    assert r_fail.body == r_retry.body  # the retry sends the same chat (history kept)
    assert len(r_retry.messages()) == 3


@pytest.mark.parametrize("proto", PROTOCOLS)
def test_429_honours_retry_after(proto: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    with FakeVlmServer([status(429, retry_after="0.3"), text("1")]) as srv:
        sel = _selector(proto, srv, tmp_path, monkeypatch)
        ch = sel.choose(make_ctx())
        sel.close()
    assert (ch.index, ch.calls, ch.fallback) == (1, 2, False)
    retry = next(e for e in ch.events if e["event"] == "retry")
    assert retry["delay_s"] == pytest.approx(0.3)
    assert ch.latency_s >= 0.3  # the robot waited for it


@pytest.mark.parametrize("proto", PROTOCOLS)
def test_too_slow_times_out_then_retries(proto: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    with FakeVlmServer([slow(1.5, "0"), text("2")]) as srv:
        sel = _selector(proto, srv, tmp_path, monkeypatch, timeout_s=0.4)
        ch = sel.choose(make_ctx())
        sel.close()
    assert (ch.index, ch.fallback, ch.calls) == (2, False, 2)
    fault = next(e for e in ch.events if e["event"] == "fault")
    assert fault["error"] == "timeout"
    assert [e["event"] for e in ch.events].count("retry") == 1
    timed_out, retry = srv.posts()
    assert timed_out.body == retry.body  # the same question asked again after the timeout
    assert ch.latency_s >= 0.3  # the robot's wait includes the request that timed out


@pytest.mark.parametrize("proto", PROTOCOLS)
def test_server_down_for_good_falls_back_and_episode_goes_on(
        proto: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level(logging.DEBUG)
    with FakeVlmServer(default=status(503)) as srv:
        sel = _selector(proto, srv, tmp_path, monkeypatch, max_attempts=3)
        ch = sel.choose(make_ctx(path_d=[4.0, 3.0, 1.0]))
        sel.close()
    assert (ch.index, ch.reason, ch.fallback, ch.calls) == (2, "fallback:server_error", True, 3)
    assert [e["event"] for e in ch.events].count("retry") == 2
    _assert_no_key(tmp_path, caplog, *(str(e) for e in ch.events))


@pytest.mark.parametrize("proto", PROTOCOLS)
def test_refused_key_disables_the_provider(proto: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                           caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level(logging.DEBUG)
    with FakeVlmServer(default=status(401)) as srv:
        sel = _selector(proto, srv, tmp_path, monkeypatch)
        c1 = sel.choose(make_ctx(step=1))
        c2 = sel.choose(make_ctx(step=2))
        sel.close()
    assert c1.fallback and c1.reason == "fallback:auth" and c1.calls == 1
    assert c2.fallback and c2.calls == 0 and len(srv.posts()) == 1
    _assert_no_key(tmp_path, caplog, *(str(e) for e in c1.events + c2.events))


@pytest.mark.parametrize("proto", PROTOCOLS)
def test_paper_rule_blacklists_all(proto: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    with FakeVlmServer([text("I cannot decide.")]) as srv:
        sel = _selector(proto, srv, tmp_path, monkeypatch, invalid_reply_rule="blacklist_all", corrective_turn=False)
        ch = sel.choose(make_ctx())
        sel.close()
    assert (ch.index, ch.reason, ch.calls, ch.fallback) == (-1, "blacklist_all", 1, False)


def test_paper_preset_values(monkeypatch: pytest.MonkeyPatch) -> None:
    cfg = vlm_config("openai", "http://127.0.0.1:9/v1", preset_paper=True)
    assert cfg.vlm.invalid_reply_rule == "blacklist_all" and not cfg.vlm.corrective_turn
    assert cfg.vlm.keep_images_turns == 0


def test_forced_choice_makes_no_call(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    with FakeVlmServer() as srv:
        sel = _selector("openai", srv, tmp_path, monkeypatch)
        ch = sel.choose(make_ctx(n=1))
        sel.close()
    assert (ch.index, ch.reason, ch.calls) == (0, "forced", 0) and not srv.posts()


def test_openai_compatible_server_without_key_or_model(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """vLLM/Ollama: no OPENAI_API_KEY, no model name: a placeholder key, the server's first model."""
    with FakeVlmServer([text("1")], model_id="Qwen/Qwen2.5-VL-7B-Instruct") as srv:
        cfg = vlm_config("openai", srv.url("openai"))
        sel = make_selector(cfg, np.random.default_rng(0), tmp_path)
        ch = sel.choose(make_ctx())
        sel.close()
    assert ch.index == 1
    req = srv.posts()[0]
    assert req.body["model"] == "Qwen/Qwen2.5-VL-7B-Instruct"
    assert req.headers["authorization"] == "Bearer not-needed"
    assert "max_tokens" in req.body


@pytest.mark.parametrize("proto", PROTOCOLS)
def test_missing_key_is_one_line_before_the_episode(proto: str) -> None:
    cfg = vlm_config(proto, "")
    with pytest.raises(UserError) as ei:
        make_selector(cfg, np.random.default_rng(0), None)
    msg = str(ei.value)
    assert "\n" not in msg and KEY_VARS[proto] in msg


def test_missing_sdk_is_one_line(monkeypatch: pytest.MonkeyPatch) -> None:
    import sys
    monkeypatch.setitem(sys.modules, "anthropic", None)
    monkeypatch.setenv("ANTHROPIC_API_KEY", FAKE_KEY)
    with pytest.raises(UserError, match="pip install") as ei:
        make_selector(vlm_config("anthropic", ""), np.random.default_rng(0), None)
    assert FAKE_KEY not in str(ei.value)


def test_unknown_provider_and_bad_rule() -> None:
    with pytest.raises(UserError, match="unknown VLM provider"):
        make_selector(vlm_config("nope", ""), np.random.default_rng(0), None)
    with pytest.raises(UserError, match="invalid_reply_rule"):
        make_selector(vlm_config("openai", "http://x/v1", invalid_reply_rule="??"), np.random.default_rng(0), None)


def test_record_layout_and_no_key(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                  caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level(logging.DEBUG)
    import json
    script = [status(500), text("1"), text("junk"), text("0")]
    with FakeVlmServer(script) as srv:
        sel = _selector("gemini", srv, tmp_path, monkeypatch)
        sel.choose(make_ctx(step=1))
        sel.choose(make_ctx(step=2))
        sel.close()
    ex = [json.loads(x) for x in (tmp_path / "vlm" / "exchanges.jsonl").read_text().splitlines()]
    assert [(e["step"], e["kind"], e["attempt"]) for e in ex] == [
        (1, "decision", 1), (1, "decision", 2), (2, "decision", 1), (2, "corrective", 1)]
    assert ex[0]["error"]["kind"] == "server_error" and ex[0]["delay_s"] > 0
    assert ex[1]["reply"] == "1" and ex[1]["tokens_in"] > 0
    req = json.loads((tmp_path / "vlm" / ex[2]["request"]).read_text())
    images = [p["image"] for t in req["turns"] for p in t["parts"] if "image" in p]
    assert images and all((tmp_path / "vlm" / f).is_file() for f in images)
    summary = json.loads((tmp_path / "vlm" / "summary.json").read_text())
    assert summary["calls"] == 4 and summary["fallbacks"] == 0
    _assert_no_key(tmp_path, caplog)


@pytest.mark.parametrize("proto", PROTOCOLS)
@pytest.mark.parametrize("code", [400, 500])
def test_an_error_that_echoes_the_key_is_scrubbed(proto: str, code: int, tmp_path: Path,
                                                  monkeypatch: pytest.MonkeyPatch,
                                                  caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level(logging.DEBUG)
    echo = status(code, message=f"API key {FAKE_KEY} not valid. Please pass a valid API key.")
    with FakeVlmServer(default=echo) as srv:
        sel = _selector(proto, srv, tmp_path, monkeypatch, max_attempts=2)
        ch = sel.choose(make_ctx())
        sel.close()
    assert ch.fallback
    msgs = [e.get("message", "") for e in ch.events]
    assert any("not valid" in m for m in msgs) and any("***" in m for m in msgs)
    _assert_no_key(tmp_path, caplog, *(str(e) for e in ch.events), ch.reasoning)


def _ignore(_: Request) -> None:  # keep the import used for type readers
    return None
