"""Hostile servers and inputs: a trickling reply is cut at the request's total deadline, a decision
has a total deadline too, and a key never reaches a file: not from a reply that echoes the
request's headers, not from a key inside the base URL."""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np
import pytest

from fakes.servers import ECHO_HEADERS, FakeVlmServer, Request, text, trickle
from fakes.vlmctx import FAKE_KEY, KEY_VARS, make_ctx, vlm_config
from vlmexplore.commands.main import main
from vlmexplore.selectors.vlm import make_selector
from vlmexplore.util.redact import KEY_ENV_VARS, redact, url_secrets

PROTOCOLS = ["gemini", "openai", "anthropic"]


def _selector(proto: str, srv: FakeVlmServer, tmp: Path, monkeypatch: pytest.MonkeyPatch, **kw: object):
    monkeypatch.setenv(KEY_VARS[proto], FAKE_KEY)
    return make_selector(vlm_config(proto, srv.url(proto), **kw), np.random.default_rng(0), tmp)


@pytest.mark.parametrize("proto", PROTOCOLS)
def test_a_trickling_reply_ends_at_the_request_deadline(proto: str, tmp_path: Path,
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    # One byte every 50 ms never trips a per-read timeout; the whole reply would take ~20 s and
    # then be a valid answer ("1"). The total deadline of 1 s must end the request first.
    with FakeVlmServer([trickle(0.05, "1")]) as srv:
        sel = _selector(proto, srv, tmp_path, monkeypatch, timeout_s=1.0, max_attempts=1)
        ch = sel.choose(make_ctx(path_d=[3.0, 9.0, 2.0]))
        sel.close()
    assert ch.fallback and ch.reason == "fallback:timeout" and ch.index == 2
    assert next(e for e in ch.events if e["event"] == "fault")["error"] == "timeout"


def test_a_decision_has_a_total_deadline(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # Every attempt trickles; with 1 s per request and 1.5 s per decision only two attempts fit.
    with FakeVlmServer(default=trickle(0.05, "1")) as srv:
        sel = _selector("openai", srv, tmp_path, monkeypatch, timeout_s=1.0, decision_timeout_s=1.5,
                        max_attempts=10)
        ch = sel.choose(make_ctx())
        sel.close()
    assert ch.fallback and ch.calls == 2 and len(srv.posts()) == 2
    assert any(e["event"] == "give_up" and e["reason"] == "decision_timeout" for e in ch.events)


@pytest.mark.parametrize("proto", PROTOCOLS)
def test_a_reply_that_echoes_the_headers_keeps_no_key(proto: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                      caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level(logging.DEBUG)
    with FakeVlmServer([ECHO_HEADERS, ECHO_HEADERS]) as srv:
        sel = _selector(proto, srv, tmp_path, monkeypatch)
        c1 = sel.choose(make_ctx(step=1))
        c2 = sel.choose(make_ctx(step=2))
        sel.close()
    echoed = json.dumps(srv.posts()[0].headers)
    assert FAKE_KEY in echoed  # the server did echo the key...
    assert c1.index == 0 and "***" in c1.reasoning and FAKE_KEY not in c1.reasoning  # ...and it was scrubbed
    assert FAKE_KEY not in json.dumps(srv.posts()[1].body)  # not even sent back in the chat's history
    for f in tmp_path.rglob("*"):
        if f.is_file():
            assert FAKE_KEY.encode() not in f.read_bytes(), f
    assert all(FAKE_KEY not in r.getMessage() for r in caplog.records)
    assert FAKE_KEY not in json.dumps(c2.events)


def test_redact_masks_keys_and_url_credentials() -> None:
    data = {"overrides": ["vlm.base_url=http://bob:pa55word99@h:8/v1?api_key=K3Y-123456&x=1"],
            "nested": [("Bearer sk-test-SECRET-123",)], "n": 3}
    out = redact(data, [FAKE_KEY])
    assert out == {"overrides": ["vlm.base_url=http://***@h:8/v1?api_key=***&x=1"], "nested": [("Bearer ***",)],
                   "n": 3}
    assert url_secrets("https://u:pa55word99@h/?token=abcdef123&v=2") == ["pa55word99", "dTpwYTU1d29yZDk5", "abcdef123"]
    assert redact("a key of 3 chars, abc, is no secret", ["abc"]) == "a key of 3 chars, abc, is no secret"


def test_every_provider_key_variable_is_redacted() -> None:
    from vlmexplore.vlm.providers import anthropic_api, gemini, openai_api

    for mod in (gemini, openai_api, anthropic_api):
        assert set(mod.KEY_VARS) <= set(KEY_ENV_VARS)


def _echo(req: Request):  # noqa: ANN202 - an Act
    return ECHO_HEADERS if len(req.messages()) == 1 else text("0")


@pytest.mark.parametrize("form", ["query", "userinfo"])
def test_no_output_file_holds_a_key(form: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                    capsys: pytest.CaptureFixture[str]) -> None:
    url_secret = "URLSECRET-98765"
    monkeypatch.setenv("OPENAI_API_KEY", FAKE_KEY)
    out = tmp_path / "run"
    with FakeVlmServer(_echo) as srv:  # type: ignore[arg-type]
        base = srv.url("openai")
        url = (f"{base}?api_key={url_secret}" if form == "query"
               else base.replace("http://", f"http://user:{url_secret}@"))
        rc = main(["explore", "--world", "tb3_sandbox", "--selector", "vlm", "--vlm-provider", "openai",
                   "--vlm-base-url", url, "--out", str(out), "--quiet"])
    assert rc == 0 and srv.posts()
    if form == "query":
        assert all(r.path.endswith(f"?api_key={url_secret}") for r in srv.requests)  # the key did go out
    lines = [json.loads(x) for x in (out / "decisions.jsonl").read_text().splitlines()]
    assert any("***" in str(d.get("reasoning", "")) for d in lines)  # the echoed headers, scrubbed
    assert "***" in (out / "config.yaml").read_text()
    for f in out.rglob("*"):
        if f.is_file():
            data = f.read_bytes()
            assert FAKE_KEY.encode() not in data and url_secret.encode() not in data, f
    printed = capsys.readouterr()
    assert url_secret not in printed.out + printed.err and FAKE_KEY not in printed.out + printed.err
