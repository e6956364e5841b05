"""A VLM run checks its provider before the episode: an unreachable server, a wrong model name or
a rejected key is one line naming what to fix, exit 2, before the robot moves."""

from __future__ import annotations

import socket
from pathlib import Path

import numpy as np
import pytest

from fakes.servers import FakeVlmServer, status, text
from fakes.vlmctx import FAKE_KEY, KEY_VARS, make_ctx, vlm_config
from vlmexplore.commands.main import main
from vlmexplore.core.errors import UserError
from vlmexplore.selectors.vlm import make_selector
from vlmexplore.vlm import preflight

PROTOCOLS = ["gemini", "openai", "anthropic"]


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])  # nothing listens there once the socket is closed


def _check(proto: str, url: str, monkeypatch: pytest.MonkeyPatch, key: bool = True, **kw: object) -> str:
    if key:
        monkeypatch.setenv(KEY_VARS[proto], FAKE_KEY)
    with pytest.raises(UserError) as ei:
        preflight.check(vlm_config(proto, url, **kw).vlm)
    msg = str(ei.value)
    assert "\n" not in msg and FAKE_KEY not in msg
    return msg


@pytest.mark.parametrize("proto", PROTOCOLS)
def test_a_good_provider_passes_with_one_get(proto: str, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(KEY_VARS[proto], FAKE_KEY)
    with FakeVlmServer() as srv:
        preflight.check(vlm_config(proto, srv.url(proto), model="fake-vl-model").vlm)
    assert [r.method for r in srv.requests] == ["GET"] and not srv.posts()


@pytest.mark.parametrize("proto", PROTOCOLS)
def test_unreachable_server_names_the_base_url_flag(proto: str, monkeypatch: pytest.MonkeyPatch) -> None:
    msg = _check(proto, f"http://127.0.0.1:{_closed_port()}" + ("/v1" if proto == "openai" else ""), monkeypatch)
    assert "cannot reach" in msg and "--vlm-base-url" in msg


@pytest.mark.parametrize("proto", PROTOCOLS)
def test_wrong_model_names_the_model_flag(proto: str, monkeypatch: pytest.MonkeyPatch) -> None:
    with FakeVlmServer(served=("qwen-vl", "llava")) as srv:
        msg = _check(proto, srv.url(proto), monkeypatch, model="no-such-model")
    assert "'no-such-model'" in msg and "--vlm-model" in msg
    if proto == "openai":
        assert "it lists: qwen-vl, llava" in msg


@pytest.mark.parametrize("proto", PROTOCOLS)
def test_rejected_key_names_the_variable(proto: str, monkeypatch: pytest.MonkeyPatch) -> None:
    echo = f"API key {FAKE_KEY} not valid"
    with FakeVlmServer(models_act=status(401, message=echo)) as srv:
        msg = _check(proto, srv.url(proto), monkeypatch)
    assert "refused the API key" in msg and KEY_VARS[proto] in msg and "***" in msg


def test_gemini_bad_key_answered_with_400(monkeypatch: pytest.MonkeyPatch) -> None:
    with FakeVlmServer(models_act=status(400, message="API key not valid. Please pass a valid API key.")) as srv:
        msg = _check("gemini", srv.url("gemini"), monkeypatch)
    assert "refused the API key" in msg and "GEMINI_API_KEY" in msg


def test_local_server_that_wants_a_key(monkeypatch: pytest.MonkeyPatch) -> None:
    with FakeVlmServer(models_act=status(401)) as srv:
        msg = _check("openai", srv.url("openai"), monkeypatch, key=False)
    assert "wants an API key: set OPENAI_API_KEY" in msg


def test_a_rate_limited_check_passes(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("OPENAI_API_KEY", FAKE_KEY)
    with FakeVlmServer(models_act=status(429)) as srv:
        assert preflight.check(vlm_config("openai", srv.url("openai"), model="m").vlm) == []


@pytest.mark.parametrize("url", ["ftp://127.0.0.1/v1", "file:///etc/passwd", "notaurl", "http://", "http://h:port/"])
def test_a_base_url_that_is_not_http_is_one_line(url: str, monkeypatch: pytest.MonkeyPatch) -> None:
    msg = _check("openai", url, monkeypatch)
    assert msg.startswith("--vlm-base-url must be an http:// or https:// URL")


def test_the_selector_checks_before_its_first_decision(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("OPENAI_API_KEY", FAKE_KEY)
    with FakeVlmServer([text("1")], served=("m1",)) as srv:
        with pytest.raises(UserError, match="--vlm-model"):
            make_selector(vlm_config("openai", srv.url("openai"), model="m2"), np.random.default_rng(0), tmp_path)
        assert not srv.posts()
        sel = make_selector(vlm_config("openai", srv.url("openai"), model="m1"), np.random.default_rng(0), tmp_path)
        assert sel.choose(make_ctx()).index == 1
        sel.close()


@pytest.mark.parametrize("case", ["unreachable", "model", "key", "scheme"])
def test_explore_stops_before_the_robot_moves(case: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setenv("OPENAI_API_KEY", FAKE_KEY)
    out = tmp_path / "run"
    with FakeVlmServer(served=("m1",), models_act=status(401) if case == "key" else None) as srv:
        url = {"unreachable": f"http://127.0.0.1:{_closed_port()}/v1", "scheme": "ftp://127.0.0.1/v1"}.get(
            case, srv.url("openai"))
        rc = main(["explore", "--world", "tb3_sandbox", "--selector", "vlm", "--vlm-provider", "openai",
                   "--vlm-base-url", url, "--vlm-model", "m2" if case == "model" else "m1", "--out", str(out),
                   "--quiet"])
        assert not srv.posts()
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1
    flag = {"unreachable": "--vlm-base-url", "model": "--vlm-model", "key": "OPENAI_API_KEY",
            "scheme": "--vlm-base-url"}[case]
    assert flag in err and FAKE_KEY not in err
    assert not (out / "trajectory.csv").exists() and not (out / "result.json").exists()
