"""The chat as local servers need it: text-only turns as plain strings, a bounded output, a chat
that outgrew the context cut and sent again once, a token budget, the vision check, and one
registry of provider names behind the CLI help, the docs table and the test server."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from fakes.servers import EMPTY_STREAM, WIRE_PROTOCOLS, FakeVlmServer, status, text
from fakes.vlmctx import FAKE_KEY, KEY_VARS, make_ctx, vlm_config
from vlmexplore.commands.main import build_parser, main
from vlmexplore.core.ports import DecisionRecord, Pose
from vlmexplore.selectors.vlm import make_selector
from vlmexplore.vlm.prompt import builtin_prompt
from vlmexplore.vlm.providers import PROVIDERS, Provider, make_provider
from vlmexplore.vlm.vision import number_image

PROTOCOLS = list(WIRE_PROTOCOLS)
DOCS = Path(__file__).resolve().parents[1] / "docs" / "vlm.md"
OVERFLOW = ("This model's maximum context length is 4096 tokens. However, you requested 12378 tokens "
            "(12122 in the messages, 256 in the completion).")


def _selector(proto: str, srv: FakeVlmServer, tmp: Path, monkeypatch: pytest.MonkeyPatch, **kw: object):
    monkeypatch.setenv(KEY_VARS[proto], FAKE_KEY)
    return make_selector(vlm_config(proto, srv.url(proto), **kw), np.random.default_rng(0), tmp)


def _outcome(sel, step: int, choice: int) -> None:  # type: ignore[no-untyped-def]
    sel.outcome(DecisionRecord(step, Pose(0, 0, 0), 3, choice, (0.0, 0.0), "reached"))


@pytest.mark.parametrize("proto", ["openai", "anthropic"])
def test_text_only_turns_go_as_plain_strings(proto: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    with FakeVlmServer([text("Let me look first."), text("1\nok")]) as srv:
        sel = _selector(proto, srv, tmp_path, monkeypatch)
        ch = sel.choose(make_ctx())
        sel.close()
    assert ch.reason == "vlm:corrected"
    first, second = srv.posts()
    assert isinstance(first.messages()[0]["raw"], list)  # images: content parts
    raws = [m["raw"] for m in second.messages()]
    assert isinstance(raws[1], str) and isinstance(raws[2], str)  # the reply and the corrective turn
    assert "Reply again" in raws[2]


def test_a_text_only_model_can_be_sent_the_text_alone(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    with FakeVlmServer([text("2")]) as srv:
        sel = _selector("openai", srv, tmp_path, monkeypatch, send_images=False)
        ch = sel.choose(make_ctx(n=3))
        sel.close()
    assert ch.index == 2
    (msg,) = srv.posts()[0].messages()
    assert isinstance(msg["raw"], str) and msg["raw"].startswith(builtin_prompt("paper_code"))
    assert "Current occupancy map." in msg["raw"] and "Image for Frontier 2." in msg["raw"]


@pytest.mark.parametrize("proto", PROTOCOLS)
def test_the_output_cap_fits_the_answer(proto: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    with FakeVlmServer([text("0")]) as srv:
        sel = _selector(proto, srv, tmp_path, monkeypatch)
        sel.choose(make_ctx())
        sel.close()
    body = srv.posts()[0].body
    cap = {"gemini": lambda: body["generationConfig"]["maxOutputTokens"], "openai": lambda: body["max_tokens"],
           "anthropic": lambda: body["max_tokens"]}[proto]()
    # The answer's 256, and Gemini 2.5's thinking on top (it thinks inside maxOutputTokens).
    assert cap == (256 + 8192 if proto == "gemini" else 256)


@pytest.mark.parametrize("proto", PROTOCOLS)
def test_a_chat_over_the_context_is_cut_and_sent_once_more(proto: str, tmp_path: Path,
                                                           monkeypatch: pytest.MonkeyPatch) -> None:
    with FakeVlmServer([text("1\nfirst"), status(400, message=OVERFLOW), text("2\nsecond"), text("0\nthird")]) as srv:
        sel = _selector(proto, srv, tmp_path, monkeypatch, max_attempts=1)
        c1 = sel.choose(make_ctx(step=1))
        _outcome(sel, 1, c1.index)
        c2 = sel.choose(make_ctx(step=2))
        _outcome(sel, 2, c2.index)
        c3 = sel.choose(make_ctx(step=3))
        summary = sel.summary()
        sel.close()
    assert (c1.index, c2.index, c3.index) == (1, 2, 0) and not c2.fallback
    assert [len(r.messages()) for r in srv.posts()] == [1, 3, 1, 3]  # the reset chat holds the question alone
    assert "Previous decision: frontier 1" in srv.posts()[2].messages()[0]["parts"][0][1]  # its note kept
    reset = next(e for e in c2.events if e["event"] == "context_reset")
    assert reset["turns_dropped"] == 2
    assert next(e for e in c2.events if e["event"] == "fault")["error"] == "context_overflow"
    assert (summary["context_resets"], summary["requests"], summary["fallbacks"]) == (1, 4, 0)
    ex = [json.loads(x) for x in (tmp_path / "vlm" / "exchanges.jsonl").read_text().splitlines()]
    assert [e["error"]["kind"] if e["error"] else None for e in ex] == [None, "context_overflow", None, None]


def test_an_empty_stream_is_asked_again_unstreamed_to_learn_why(tmp_path: Path,
                                                                monkeypatch: pytest.MonkeyPatch) -> None:
    # llama-cpp-python answers a streamed request over its context with an empty 200 stream; the
    # same request unstreamed gets the 400 that says so, and the chat is then cut as for any overflow.
    script = [text("1\nfirst"), EMPTY_STREAM, status(400, message=OVERFLOW), text("2\nsecond")]
    with FakeVlmServer(script) as srv:
        sel = _selector("openai", srv, tmp_path, monkeypatch, max_attempts=1)
        c1 = sel.choose(make_ctx(step=1))
        _outcome(sel, 1, c1.index)
        c2 = sel.choose(make_ctx(step=2))
        summary = sel.summary()
        sel.close()
    assert (c1.index, c2.index) == (1, 2) and not c2.fallback
    assert [r.body.get("stream", False) for r in srv.posts()] == [True, True, False, True]
    assert (summary["context_resets"], summary["requests"], summary["bad_replies"]) == (1, 3, 0)


def test_a_question_over_the_context_on_its_own_falls_back_once(tmp_path: Path,
                                                                monkeypatch: pytest.MonkeyPatch) -> None:
    with FakeVlmServer(default=status(400, message=OVERFLOW)) as srv:
        sel = _selector("openai", srv, tmp_path, monkeypatch, max_attempts=4)
        ch = sel.choose(make_ctx(step=1))
        sel.close()
    assert ch.fallback and ch.reason == "fallback:context_overflow" and len(srv.posts()) == 1  # nothing to cut


def test_the_context_overflow_replays_the_same(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    live = tmp_path / "live"
    with FakeVlmServer([text("1"), status(400, message=OVERFLOW), text("2")]) as srv:
        sel = _selector("openai", srv, live, monkeypatch, max_attempts=1)
        c1 = sel.choose(make_ctx(step=1))
        _outcome(sel, 1, c1.index)
        c2 = sel.choose(make_ctx(step=2))
        sel.close()
    cfg = vlm_config("replay", replay_file=str(live))
    rep = make_selector(cfg, np.random.default_rng(0), tmp_path / "again")
    r1 = rep.choose(make_ctx(step=1))
    _outcome(rep, 1, r1.index)
    r2 = rep.choose(make_ctx(step=2))
    rep.close()
    assert (r1.index, r2.index) == (c1.index, c2.index) and r2.latency_s == c2.latency_s
    assert rep.summary()["context_resets"] == 1


def test_a_token_budget_bounds_the_chat(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    with FakeVlmServer(default=text("0\nok")) as srv:
        sel = _selector("openai", srv, tmp_path, monkeypatch, max_chat_tokens=9000, keep_images_turns=0)
        for step in range(1, 7):
            ch = sel.choose(make_ctx(step=step))
            _outcome(sel, step, ch.index)
        summary = sel.summary()
        sel.close()
    sizes = [len(r.messages()) for r in srv.posts()]
    images = [sum(1 for m in r.messages() for k, _ in m["parts"] if k == "image") for r in srv.posts()]
    assert sizes[:2] == [1, 3] and max(sizes) < 2 * 6 - 1  # turns were dropped once over the budget
    assert max(images) * 768 <= 9000 and summary["trimmed_turns"] > 0
    assert [m["role"] for m in srv.posts()[-1].messages()][0] == "user"  # still user/model/user...


def test_vlm_check_says_whether_the_model_reads_images(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                       capsys: pytest.CaptureFixture[str]) -> None:
    args = ["vlm", "check", "--vlm-provider", "openai"]
    with FakeVlmServer() as srv:
        assert main([*args, "--vlm-base-url", srv.url("openai")]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("VLM check: http://127.0.0.1") and "serves model fake-vl-model" in out[0]
    assert re.fullmatch(r"vision check: model fake-vl-model read the number \d\d in the test image: it can read images",
                        out[1])
    (asked,) = srv.vision_checks
    assert asked.body["max_tokens"] <= 32 and asked.messages()[0]["parts"][1][1] == number_image(int(out[1].split()[7]))
    with FakeVlmServer(reads_images=False) as srv:
        assert main([*args, "--vlm-base-url", srv.url("openai")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "did not read the number" in err[0] and "cannot read images" in err[0]
    with FakeVlmServer(served=("other",)) as srv:
        assert main([*args, "--vlm-base-url", srv.url("openai"), "--vlm-model", "m"]) == 2
    assert len(srv.posts()) == len(srv.vision_checks) == 0


@pytest.mark.parametrize("given", [[], ["--vlm-check", "vision"]], ids=["auto", "vision"])
def test_a_text_only_model_is_reported_before_the_run(given: list[str], tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "ep"
    run = ["explore", "--world", "tb3_sandbox", "--selector", "vlm", "--vlm-provider", "openai", *given]
    with FakeVlmServer(reads_images=False) as srv:
        rc = main([*run, "--vlm-base-url", srv.url("openai"), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "cannot read images" in err[0] and "--vlm-check models" in err[0]
    assert len(srv.vision_checks) == 1 and not srv.posts() and not out.exists()  # one cheap request, no episode
    with FakeVlmServer() as srv:
        rc = main([*run, "--vlm-base-url", srv.url("openai"), "--out", str(out), "--quiet"])
    assert rc == 0 and json.loads((out / "result.json").read_text())["termination"] == "complete"
    assert len(srv.vision_checks) == 1
    with FakeVlmServer(reads_images=False) as srv:
        rc = main([*run, "--vlm-base-url", srv.url("openai"), "--vlm-check", "models", "--out", str(out),
                   "--force", "--quiet"])
    assert rc == 0 and not srv.vision_checks


def test_one_registry_names_the_providers_everywhere(capsys: pytest.CaptureFixture[str]) -> None:
    names = list(PROVIDERS)
    table = re.findall(r"^\| `([a-z]+)`", DOCS.read_text().split("## Providers", 1)[1], flags=re.M)
    assert table[:len(names)] == names  # docs/vlm.md's table lists the registry, in its order
    with pytest.raises(SystemExit):
        build_parser().parse_args(["explore", "--help"])
    help_text = " ".join(capsys.readouterr().out.split())
    assert ", ".join(names[:-1]) + " or " + names[-1] in help_text
    assert set(WIRE_PROTOCOLS) == {e.protocol for e in PROVIDERS.values() if e.protocol}


@pytest.mark.parametrize("proto", PROTOCOLS)
def test_every_sdk_provider_keeps_the_protocol(proto: str, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(KEY_VARS[proto], FAKE_KEY)
    prov = make_provider(vlm_config(proto, "http://127.0.0.1:9").vlm)
    try:
        assert isinstance(prov, Provider) and KEY_VARS[proto] in prov.key_vars and prov.has_key
        assert FAKE_KEY in prov.secrets() and prov.check_request
    finally:
        prov.close()
