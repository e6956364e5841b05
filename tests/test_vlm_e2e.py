"""End-to-end: `vlmexplore explore --selector vlm` against a scripted fake server, then replayed; the
summary line counts the model's decisions and the fallbacks; --vlm-on-error stop ends the episode."""

from __future__ import annotations

import json
import logging
from pathlib import Path

import pytest
import yaml

from fakes.servers import Act, FakeVlmServer, Request, status, text
from fakes.vlmctx import FAKE_KEY
from vlmexplore.commands.main import main


def _script() -> tuple[list[int], object]:
    seen = [0]

    def act(req: Request) -> Act:
        seen[0] += 1
        k = seen[0]
        if k == 1:
            return status(500)
        if k == 3:
            return text("Hmm, hard to say.")
        n = req.n_images_last_turn() - 1  # frontier images (the map is one of them)
        return text(f"{max(0, n - 1)}\nThe last but one looks like it leads somewhere.")

    return seen, act


# Frontiers count as near when any of their points is within 3 m: more decision points, so the
# scripted faults (500, garbage, corrective turn) all get a decision to happen in.
DECIDE_MORE = "frontier.distance_to=nearest_point"


def test_explore_with_a_fake_vlm_then_replay(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                             capsys: pytest.CaptureFixture[str],
                                             caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level(logging.DEBUG)
    monkeypatch.setenv("OPENAI_API_KEY", FAKE_KEY)
    live, again = tmp_path / "live", tmp_path / "replay"
    seen, act = _script()
    with FakeVlmServer(act) as srv:  # type: ignore[arg-type]
        rc = main(["explore", "--world", "apartment", "--seed", "1", "--selector", "vlm",
                   "--vlm-provider", "openai", "--vlm-base-url", srv.url("openai"),
                   "--set", "vlm.retry_delay_s=0.01", "--set", DECIDE_MORE, "--out", str(live), "--quiet"])
    assert rc == 0
    res = json.loads((live / "result.json").read_text())
    assert res["termination"] == "complete"
    assert res["vlm_calls"] == len(srv.posts()) >= 4
    assert res["vlm_tokens_in"] > 0 and res["vlm_wait_s"] > 0
    lines = [json.loads(x) for x in (live / "decisions.jsonl").read_text().splitlines()]
    vlm_dec = [d for d in lines if d.get("selector") == "vlm"]
    events = [e["event"] for d in vlm_dec for e in d.get("events", [])]
    assert "fault" in events and "retry" in events and "corrective_turn" in events
    # The second VLM decision's request carried the first decision's turn.
    later = [r for r in srv.posts() if len(r.messages()) > 1]
    assert later and later[0].messages()[1]["role"] == "model"
    vlm = res["vlm"]
    assert vlm["answered"] + vlm["fallbacks"] + vlm["unreadable"] == len(vlm_dec) and vlm["answered"] > 0
    # Every count matches the record: one exchanges.jsonl line per request; the script's one 500
    # (retried) and one garbage reply (corrected).
    exchanges = [json.loads(x) for x in (live / "vlm" / "exchanges.jsonl").read_text().splitlines()]
    assert len(exchanges) == vlm["requests"] == res["vlm_calls"] == len(srv.posts())
    assert vlm["failed_requests"] == sum(e["error"] is not None for e in exchanges) == 1
    assert (vlm["retries"], vlm["corrected"], vlm["invalid_replies"], vlm["fallbacks"]) == (1, 1, 1, 0)
    assert (res["vlm_retries"], res["vlm_corrections"], res["vlm_invalid_replies"]) == (1, 1, 1)
    assert all(e["model"] == "fake-vl-model" for e in exchanges)  # the server's model, failed requests too
    run_config = yaml.safe_load((live / "config.yaml").read_text())
    assert run_config["config"]["vlm"]["model"] == "fake-vl-model"  # a rerun from it asks the same model
    printed = capsys.readouterr().out
    n = vlm["requests"]
    assert f"; VLM: {vlm['answered']} decisions (1 corrected), 0 fallbacks; {n} requests, 1 invalid reply, 1 retry" \
        in printed
    live_warnings = [r for r in caplog.records if r.levelno >= logging.WARNING and r.name.startswith("vlmexplore")]
    assert any("failed" in r.getMessage() for r in live_warnings)  # the scripted 500
    caplog.clear()

    monkeypatch.delenv("OPENAI_API_KEY")
    rc = main(["explore", "--world", "apartment", "--seed", "1", "--selector", "vlm",
               "--vlm-replay", str(live), "--set", "vlm.retry_delay_s=0.01", "--set", DECIDE_MORE, "--out", str(again),
               "--quiet"])
    assert rc == 0
    assert (live / "trajectory.csv").read_text() == (again / "trajectory.csv").read_text()
    res2 = json.loads((again / "result.json").read_text())
    for k in ("vlm_calls", "vlm_wait_s", "vlm_tokens_in", "vlm_tokens_out", "vlm_fallbacks", "sim_time_s"):
        assert res2[k] == res[k], k
    # The replay says it is one, and does not repeat the recorded faults as its own warnings.
    assert f"; VLM (replay of {live}): {vlm['answered']} decisions" in capsys.readouterr().out
    assert not [r for r in caplog.records if r.levelno >= logging.WARNING and r.name.startswith("vlmexplore.vlm")]
    assert not [r for r in caplog.records if r.levelno >= logging.WARNING and "fell back" in r.getMessage()]
    assert any(r.getMessage().startswith("replayed: ") for r in caplog.records)

    for f in tmp_path.rglob("*"):
        if f.is_file():
            assert FAKE_KEY.encode() not in f.read_bytes(), f
    assert all(FAKE_KEY not in r.getMessage() for r in caplog.records)
    assert FAKE_KEY not in capsys.readouterr().out


def test_on_error_stop_ends_the_episode_with_vlm_error(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setenv("OPENAI_API_KEY", FAKE_KEY)
    out = tmp_path / "stop"

    def act(req: Request) -> Act:
        return text("0") if len(req.messages()) == 1 else status(503)  # the second decision fails for good

    with FakeVlmServer(act) as srv:
        rc = main(["explore", "--world", "tb3_sandbox", "--selector", "vlm", "--vlm-provider", "openai",
                   "--vlm-base-url", srv.url("openai"), "--vlm-on-error", "stop", "--set", "vlm.retry_delay_s=0.01",
                   "--out", str(out), "--quiet"])
    assert rc == 1
    res = json.loads((out / "result.json").read_text())
    assert res["termination"] == "vlm_error" and "server_error" in res["error"]
    assert res["vlm"]["answered"] == 1 and res["vlm"]["fallbacks"] == 0
    printed = capsys.readouterr()
    assert printed.out.startswith("vlm_error: ") and "the VLM failed" in printed.err
