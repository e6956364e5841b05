"""The ``paper`` preset is the paper's code: its prompt, strict parser, no temperature, full-size
images, and safe_send's failure handling (3 attempts 5 s apart, each retry a new chat, any error
retried, an empty reply retried, the exception left at the end stops the run)."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from fakes.servers import EMPTY, REFUSE, Act, FakeVlmServer, Request, status, text
from fakes.vlmctx import FAKE_KEY, KEY_VARS, make_ctx, vlm_config
from vlmexplore.commands.main import main
from vlmexplore.core.config import make_config
from vlmexplore.core.errors import EpisodeStop
from vlmexplore.selectors.vlm import VlmSelector, make_selector
from vlmexplore.vlm.chat import VlmError
from vlmexplore.vlm.prompt import builtin_prompt
from vlmexplore.vlm.providers import make_provider

PROTOCOLS = ["gemini", "openai", "anthropic"]


def _decode(png: bytes) -> np.ndarray:
    return cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)


def _paper_selector(proto: str, srv: FakeVlmServer, tmp: Path, monkeypatch: pytest.MonkeyPatch,
                    waits: list[float] | None = None, **kw: object) -> VlmSelector:
    monkeypatch.setenv(KEY_VARS[proto], FAKE_KEY)
    cfg = make_config("paper")
    cfg.vlm.provider, cfg.vlm.base_url, cfg.vlm.timeout_s = proto, srv.url(proto), 5.0
    for k, v in kw.items():
        setattr(cfg.vlm, k, v)
    sleep = waits.append if waits is not None else None
    return VlmSelector(cfg, np.random.default_rng(0), tmp, provider=make_provider(cfg.vlm), sleep=sleep)


def test_the_paper_preset_values() -> None:
    v = make_config("paper").vlm
    assert (v.prompt, v.parser, v.temperature, v.frontier_image_px) == ("paper_code", "strict", None, 0)
    assert (v.max_attempts, v.retry_delay_s, v.retry_backoff) == (3, 5.0, 1.0)
    assert (v.retry_new_chat, v.retry_errors, v.empty_reply, v.on_error) == (True, "all", "retry", "stop")
    d = make_config("default").vlm
    assert (d.parser, d.retry_new_chat, d.on_error, d.temperature) == ("forgiving", False, "fallback", 0.0)


@pytest.mark.parametrize("proto", PROTOCOLS)
def test_paper_request_has_the_codes_prompt_full_images_and_no_temperature(
        proto: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    big = [np.full((480, 640, 3), 40 * i, np.uint8) for i in range(3)]
    ctx = make_ctx(n=3)
    ctx.capture = lambda i: big[i]
    with FakeVlmServer([text("1\nThe corridor.")]) as srv:
        sel = _paper_selector(proto, srv, tmp_path, monkeypatch)
        ch = sel.choose(ctx)
        sel.close()
    assert (ch.index, ch.reason) == (1, "vlm")
    (req,) = srv.posts()
    parts = req.messages()[0]["parts"]
    assert parts[0][1] == builtin_prompt("paper_code") and "depth-first" in parts[0][1]
    for i in range(3):
        assert _decode(parts[3 + 2 * i][1]).shape == (480, 640, 3)
    gen = req.body.get("generationConfig", {}) if proto == "gemini" else req.body
    assert "temperature" not in gen


def test_default_sends_temperature_zero(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("OPENAI_API_KEY", FAKE_KEY)
    with FakeVlmServer([text("0")]) as srv:
        sel = make_selector(vlm_config("openai", srv.url("openai")), np.random.default_rng(0), tmp_path)
        sel.choose(make_ctx())
        sel.close()
    assert srv.posts()[0].body["temperature"] == 0.0


@pytest.mark.parametrize("proto", PROTOCOLS)
def test_paper_retry_opens_a_new_chat_after_5_s(proto: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    waits: list[float] = []
    with FakeVlmServer([text("0"), status(500), text("2\nok")]) as srv:
        sel = _paper_selector(proto, srv, tmp_path, monkeypatch, waits)
        sel.choose(make_ctx(step=1))
        ch = sel.choose(make_ctx(step=2))
        sel.close()
    assert (ch.index, ch.reason, ch.calls) == (2, "vlm", 2)
    assert waits == [5.0] and ch.latency_s >= 5.0  # waited 5 s; the robot's clock counts it
    failed, retried = srv.posts()[1:]
    assert [m["role"] for m in failed.messages()] == ["user", "model", "user"]
    assert [m["role"] for m in retried.messages()] == ["user"]  # the history is lost
    assert retried.messages()[0] == failed.messages()[-1]
    assert "new_chat" in [e["event"] for e in ch.events]


@pytest.mark.parametrize("proto", PROTOCOLS)
def test_paper_empty_reply_is_retried_not_blacklisted(proto: str, tmp_path: Path,
                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    with FakeVlmServer([EMPTY, text("1")]) as srv:
        sel = _paper_selector(proto, srv, tmp_path, monkeypatch, [])
        ch = sel.choose(make_ctx())
        sel.close()
    assert (ch.index, ch.reason, ch.calls) == (1, "vlm", 2)
    assert [e["event"] for e in ch.events][:2] == ["fault", "retry"]


@pytest.mark.parametrize("proto", PROTOCOLS)
def test_paper_refusal_is_retried_then_ends_the_episode(proto: str, tmp_path: Path,
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    waits: list[float] = []
    with FakeVlmServer(default=REFUSE) as srv:
        sel = _paper_selector(proto, srv, tmp_path, monkeypatch, waits)
        with pytest.raises(VlmError) as ei:
            sel.choose(make_ctx())
        sel.close()
    assert isinstance(ei.value, EpisodeStop) and ei.value.termination == "vlm_error"
    assert "refused" in str(ei.value) and FAKE_KEY not in str(ei.value)
    assert len(srv.posts()) == 3 and waits == [5.0, 5.0]


def test_paper_unreadable_reply_blacklists_all(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    with FakeVlmServer([text("**1**\nthe strict parser reads no number here")]) as srv:
        sel = _paper_selector("openai", srv, tmp_path, monkeypatch, [])
        ch = sel.choose(make_ctx())
        sel.close()
    assert (ch.index, ch.reason, ch.calls) == (-1, "blacklist_all", 1)
    assert sel.summary()["unreadable"] == 1 and sel.summary()["answered"] == 0


def test_on_error_stop_and_fallback_in_default(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("OPENAI_API_KEY", FAKE_KEY)
    with FakeVlmServer(default=status(503)) as srv:
        sel = make_selector(vlm_config("openai", srv.url("openai"), on_error="stop"), np.random.default_rng(0), None)
        with pytest.raises(VlmError, match="server_error"):
            sel.choose(make_ctx())
        sel.close()
        sel = make_selector(vlm_config("openai", srv.url("openai")), np.random.default_rng(0), None)
        assert sel.choose(make_ctx()).fallback
        sel.close()


def _paper_script() -> tuple[list[Request], object]:
    seen: list[Request] = []

    def act(req: Request) -> Act:
        seen.append(req)
        if len(seen) == 2:
            return status(500)
        return text("0\nThe first frontier.")

    return seen, act


def test_paper_preset_episode_against_a_fake_server(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    waits: list[float] = []
    monkeypatch.setattr("vlmexplore.vlm.session.wall_sleep", waits.append)
    monkeypatch.setenv("OPENAI_API_KEY", FAKE_KEY)
    out = tmp_path / "paper"
    seen, act = _paper_script()
    with FakeVlmServer(act) as srv:  # type: ignore[arg-type]
        rc = main(["explore", "--world", "tb3_sandbox", "--seed", "0", "--preset", "paper", "--selector", "vlm",
                   "--vlm-provider", "openai", "--vlm-base-url", srv.url("openai"), "--out", str(out), "--quiet"])
    assert rc == 0
    posts = srv.posts()
    assert len(posts) >= 3
    for req in posts:
        assert "temperature" not in req.body
        parts = req.messages()[-1]["parts"]
        assert "depth-first" in parts[0][1]
        frontier_images = [v for k, v in parts[2:] if k == "image"]
        assert frontier_images and all(_decode(png).shape[:2] == (480, 640) for png in frontier_images)
    # The second request failed (500); its retry, 5 s later, is a new chat with no history.
    assert len(posts[1].messages()) == 3 and len(posts[2].messages()) == 1
    assert waits == [5.0]
    lines = [json.loads(x) for x in (out / "decisions.jsonl").read_text().splitlines()]
    events = [e["event"] for d in lines for e in d.get("events", [])]
    assert "new_chat" in events
    assert FAKE_KEY not in capsys.readouterr().out


def test_every_paper_departure_has_a_row_in_parameters_md() -> None:
    from vlmexplore.core.config import PAPER_OVERRIDES

    doc = (Path(__file__).resolve().parents[1] / "docs" / "PARAMETERS.md").read_text()
    table = doc.split("## `default` versus `paper`", 1)[1].split("\n## ", 1)[0]
    rows = {line.split("|")[1].strip().strip("`") for line in table.splitlines() if line.startswith("| `")}
    assert set(PAPER_OVERRIDES) <= rows, sorted(set(PAPER_OVERRIDES) - rows)
    assert rows <= set(PAPER_OVERRIDES), sorted(rows - set(PAPER_OVERRIDES))  # no row for a parameter that does not differ
