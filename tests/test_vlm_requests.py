"""What a server sends back, hostile or broken, through the real SDKs: a redirect to another host
gets no key, a reply has a size cap (a stream too), HTML and JSON of the wrong types are bad
replies that are counted, control characters never reach a terminal, token counts are believed
only when believable, and every count matches the record."""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np
import pytest

from fakes.servers import (
    GZIP,
    HTML,
    WIRE_PROTOCOLS,
    WRONG_TYPES,
    FakeVlmServer,
    drip,
    endless,
    huge,
    redirect,
    status,
    text,
    tokens,
)
from fakes.vlmctx import FAKE_KEY, KEY_VARS, make_ctx, vlm_config
from vlmexplore.commands.main import main
from vlmexplore.selectors.vlm import make_selector

PROTOCOLS = list(WIRE_PROTOCOLS)
CONTROL = "\x1b[2J\x1b]0;pwned\x07evil\rline\x9b31m\x07"


def _selector(proto: str, srv: FakeVlmServer, tmp: Path, monkeypatch: pytest.MonkeyPatch, **kw: object):
    monkeypatch.setenv(KEY_VARS[proto], FAKE_KEY)
    return make_selector(vlm_config(proto, srv.url(proto), **kw), np.random.default_rng(0), tmp)


def _exchanges(tmp: Path) -> list[dict]:
    return [json.loads(x) for x in (tmp / "vlm" / "exchanges.jsonl").read_text().splitlines()]


def _no_control(text: str) -> None:
    assert not any(c in text for c in "\x1b\x07\r\x9b"), repr(text)


@pytest.mark.parametrize("code", [301, 307])
@pytest.mark.parametrize("proto", PROTOCOLS)
def test_a_redirect_to_another_host_gets_no_key(proto: str, code: int, tmp_path: Path,
                                                monkeypatch: pytest.MonkeyPatch,
                                                caplog: pytest.LogCaptureFixture) -> None:
    with FakeVlmServer(host="127.0.0.2") as other:
        target = other.url(proto) + "/stolen"
        with FakeVlmServer(default=redirect(target, code)) as srv:
            sel = _selector(proto, srv, tmp_path, monkeypatch, check="off")
            ch = sel.choose(make_ctx(path_d=[4.0, 2.0, 9.0]))
            sel.close()
    assert other.requests == []  # not one request, so no key, reached the other host
    assert ch.fallback and ch.reason == "fallback:redirected" and ch.index == 1
    fault = next(e for e in ch.events if e["event"] == "fault")
    assert "redirected to another host" in fault["message"] and "127.0.0.2" in fault["message"]
    assert len(srv.posts()) == 1  # not retried: it would redirect again
    warned = [r.getMessage() for r in caplog.records if r.levelno >= logging.WARNING]
    assert any("redirected to another host" in m for m in warned) and all("\n" not in m for m in warned)


def test_the_check_says_in_one_line_that_it_did_not_follow_a_redirect(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setenv("GEMINI_API_KEY", FAKE_KEY)
    with FakeVlmServer(host="127.0.0.2") as other, \
            FakeVlmServer(models_act=redirect(other.url("gemini") + "/v1/models/x", 301)) as srv:
        rc = main(["explore", "--world", "tb3_sandbox", "--selector", "vlm", "--vlm-provider", "gemini",
                   "--vlm-base-url", srv.url("gemini"), "--out", str(tmp_path / "ep"), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and other.requests == []
    assert len(err.strip().splitlines()) == 1 and "redirected to another host" in err and FAKE_KEY not in err
    assert not (tmp_path / "ep").exists()


def test_a_redirect_on_the_same_host_is_followed(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    with FakeVlmServer(default=text("1\nok")) as srv:
        srv.script = [redirect(srv.url("openai") + "/chat/completions", 307)]
        sel = _selector("openai", srv, tmp_path, monkeypatch, check="off")
        ch = sel.choose(make_ctx())
        sel.close()
    assert (ch.index, ch.reason) == (1, "vlm") and len(srv.posts()) == 2


@pytest.mark.parametrize("act", [HTML, WRONG_TYPES], ids=["html", "wrong_types"])
@pytest.mark.parametrize("proto", PROTOCOLS)
def test_html_or_json_of_the_wrong_types_is_a_bad_reply_counted(proto: str, act: object, tmp_path: Path,
                                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    with FakeVlmServer(default=act) as srv:  # type: ignore[arg-type]
        sel = _selector(proto, srv, tmp_path, monkeypatch, max_attempts=2)
        ch = sel.choose(make_ctx(path_d=[4.0, 2.0, 9.0]))
        summary = sel.summary()
        sel.close()
    assert ch.fallback and ch.reason == "fallback:bad_reply" and ch.index == 1 and ch.calls == 2
    ex = _exchanges(tmp_path)
    assert len(ex) == len(srv.posts()) == summary["requests"] == 2
    assert [e["error"]["kind"] for e in ex] == ["bad_reply", "bad_reply"]
    assert (summary["bad_replies"], summary["invalid_replies"], summary["retries"], summary["fallbacks"]) == (2, 2, 1, 1)


def test_a_200_with_html_is_counted_in_result_json_and_the_summary_line(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setenv("OPENAI_API_KEY", FAKE_KEY)
    out = tmp_path / "ep"
    with FakeVlmServer(default=HTML) as srv:
        rc = main(["explore", "--world", "apartment", "--seed", "1", "--selector", "vlm", "--vlm-provider", "openai",
                   "--vlm-base-url", srv.url("openai"), "--set", "vlm.retry_delay_s=0.01",
                   "--set", "vlm.max_attempts=2", "--set", "frontier.distance_to=nearest_point",
                   "--out", str(out), "--quiet"])
    assert rc == 0
    res = json.loads((out / "result.json").read_text())
    ex = _exchanges(out)
    n = len(srv.posts())
    assert n > 0 and res["vlm_calls"] == len(ex) == n and res["vlm"]["bad_replies"] == n
    assert res["vlm_fallbacks"] == res["vlm"]["decisions"] > 0 and res["vlm_invalid_replies"] == n
    line = capsys.readouterr().out
    assert f"0 decisions, {res['vlm_fallbacks']} fallback" in line and f"{n} requests, {n} invalid replies" in line


@pytest.mark.parametrize("proto", PROTOCOLS)
def test_a_reply_over_the_size_cap_is_dropped_unread(proto: str, tmp_path: Path,
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    with FakeVlmServer([huge(300_000), text("2\nsmall")]) as srv:
        sel = _selector(proto, srv, tmp_path, monkeypatch, max_reply_bytes=100_000)
        ch = sel.choose(make_ctx())
        sel.close()
    assert (ch.index, ch.reason, ch.calls) == (2, "vlm", 2)  # the oversized reply was a bad reply, retried
    first = _exchanges(tmp_path)[0]
    assert first["error"]["kind"] == "bad_reply" and "max_reply_bytes" in first["error"]["message"]
    assert first["reply"] is None
    assert max(f.stat().st_size for f in tmp_path.rglob("*.json*")) < 100_000  # no copy of the body anywhere


def test_a_compressed_reply_is_refused_so_the_cap_bounds_what_is_decoded(tmp_path: Path,
                                                                          monkeypatch: pytest.MonkeyPatch) -> None:
    with FakeVlmServer([GZIP]) as srv:
        sel = _selector("anthropic", srv, tmp_path, monkeypatch, max_attempts=1)
        ch = sel.choose(make_ctx())
        sel.close()
    assert srv.posts()[0].headers["accept-encoding"] == "identity"
    assert ch.fallback and ch.reason == "fallback:bad_reply"
    assert "compressed (gzip)" in next(e for e in ch.events if e["event"] == "fault")["message"]


def test_an_endless_stream_ends_at_the_size_cap(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    with FakeVlmServer([endless()]) as srv:
        sel = _selector("openai", srv, tmp_path, monkeypatch, max_attempts=1, timeout_s=30.0)
        ch = sel.choose(make_ctx())
        sel.close()
    assert ch.fallback and ch.reason == "fallback:bad_reply"
    assert "max_reply_bytes" in next(e for e in ch.events if e["event"] == "fault")["message"]
    assert srv.endless_sent and srv.endless_sent[0] < 20_000_000  # the client left; the server stopped sending


def test_a_streamed_request_cut_at_its_deadline_closes_the_stream(tmp_path: Path,
                                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    # A model that generates one word every 0.1 s, for 40 words: the request's 1 s deadline ends it,
    # and the stream's connection is closed then, so the server learns it may stop generating.
    with FakeVlmServer([drip(0.1, "1 " + "word " * 40)]) as srv:
        sel = _selector("openai", srv, tmp_path, monkeypatch, max_attempts=1, timeout_s=1.0)
        ch = sel.choose(make_ctx())
        sel.close()
        srv.settled(lambda: srv.trickled)
    assert srv.posts()[0].body["stream"] is True
    assert ch.fallback and ch.reason == "fallback:timeout"
    sent, total = srv.trickled[0]
    assert 0 < sent < total


def test_a_stream_cut_after_its_first_line_keeps_the_answer(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # The number came at once, the reasoning one word every 0.1 s: the deadline cuts the reasoning only.
    with FakeVlmServer([drip(0.1, "2\n" + "because " * 40)]) as srv:
        sel = _selector("openai", srv, tmp_path, monkeypatch, max_attempts=1, timeout_s=1.0)
        ch = sel.choose(make_ctx())
        sel.close()
        srv.settled(lambda: srv.trickled)
    assert (ch.index, ch.reason, ch.calls) == (2, "vlm", 1) and ch.reasoning.startswith("because")
    (e,) = _exchanges(tmp_path)
    assert e["finish"] == "deadline" and e["error"] is None and e["reply"].startswith("2\nbecause")
    sent, total = srv.trickled[0]
    assert 0 < sent < total  # and the stream was closed there


@pytest.mark.parametrize("proto", PROTOCOLS)
def test_server_text_reaches_no_terminal_with_control_characters(proto: str, tmp_path: Path,
                                                                  monkeypatch: pytest.MonkeyPatch,
                                                                  caplog: pytest.LogCaptureFixture) -> None:
    with FakeVlmServer(default=status(500, message=CONTROL)) as srv:
        sel = _selector(proto, srv, tmp_path, monkeypatch, max_attempts=1)
        ch = sel.choose(make_ctx())
        sel.close()
    fault = next(e for e in ch.events if e["event"] == "fault")
    assert "evil" in fault["message"]
    _no_control(fault["message"])
    for r in caplog.records:
        _no_control(r.getMessage())


def test_model_ids_listed_by_the_server_are_shown_without_control_characters(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    with FakeVlmServer(served=("good-model", "bad" + CONTROL + "-model")) as srv:
        rc = main(["explore", "--world", "tb3_sandbox", "--selector", "vlm", "--vlm-provider", "openai",
                   "--vlm-base-url", srv.url("openai"), "--vlm-model", "nope", "--out", str(tmp_path / "ep"),
                   "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and "good-model" in err and "badevilline" in err.replace(" ", "")
    _no_control(err)


@pytest.mark.parametrize("proto", PROTOCOLS)
def test_unbelievable_token_counts_count_as_none(proto: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    with FakeVlmServer([tokens(10**30, -10**30, "1"), tokens(-5, 10**30, "2")]) as srv:
        sel = _selector(proto, srv, tmp_path, monkeypatch)
        c1, c2 = sel.choose(make_ctx(step=1)), sel.choose(make_ctx(step=2))
        summary = sel.summary()
        sel.close()
    assert (c1.index, c2.index) == (1, 2)
    assert (c1.tokens_in, c1.tokens_out, c2.tokens_in, c2.tokens_out) == (0, 0, 0, 0)
    assert summary["tokens_in"] == summary["tokens_out"] == 0
    assert all(e["tokens_in"] == e["tokens_out"] == 0 for e in _exchanges(tmp_path))


@pytest.mark.parametrize("code", [404, 501])
def test_a_server_that_cannot_list_models_is_used_with_one_warning(
        code: int, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str],
        caplog: pytest.LogCaptureFixture) -> None:
    out = tmp_path / "ep"
    with FakeVlmServer(default=text("0"), models_act=status(code)) as srv:
        rc = main(["explore", "--world", "tb3_sandbox", "--selector", "vlm", "--vlm-provider", "openai",
                   "--vlm-base-url", srv.url("openai"), "--vlm-model", "local", "--out", str(out), "--quiet"])
        assert main(["explore", "--world", "tb3_sandbox", "--selector", "vlm", "--vlm-provider", "openai",
                     "--vlm-base-url", srv.url("openai"), "--out", str(tmp_path / "no-model"), "--quiet"]) == 2
    assert rc == 0 and json.loads((out / "result.json").read_text())["termination"] == "complete"
    warned = [r.getMessage() for r in caplog.records if "cannot list its models" in r.getMessage()]
    assert len(warned) == 1 and "GET /v1/models: " in warned[0] and f"error {code}" in warned[0]
    err = capsys.readouterr().err
    assert "cannot list its models" in err and "--vlm-model" in err and len(err.strip().splitlines()) == 1


def test_the_check_can_be_skipped_and_its_error_names_the_request(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    with FakeVlmServer(default=text("0"), models_act=status(500, message="models are down")) as srv:
        rc = main(["explore", "--world", "tb3_sandbox", "--selector", "vlm", "--vlm-provider", "openai",
                   "--vlm-base-url", srv.url("openai"), "--vlm-model", "m", "--out", str(tmp_path / "a"), "--quiet"])
        err = capsys.readouterr().err
        assert rc == 2 and "GET /v1/models failed (server_error 500)" in err and "models are down" in err
        assert "--vlm-check off" in err
        gets = len(srv.requests)
        rc = main(["explore", "--world", "tb3_sandbox", "--selector", "vlm", "--vlm-provider", "openai",
                   "--vlm-base-url", srv.url("openai"), "--vlm-model", "m", "--vlm-check", "off",
                   "--out", str(tmp_path / "b"), "--quiet"])
    assert rc == 0 and all(r.method == "POST" for r in srv.requests[gets:])
