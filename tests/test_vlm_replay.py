"""Record and replay: a recorded episode's exchanges give the same choices, with no network."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fakes.servers import EMPTY, FakeVlmServer, slow, status, text
from fakes.vlmctx import FAKE_KEY, KEY_VARS, make_ctx, vlm_config
from vlmexplore.core.errors import UserError
from vlmexplore.core.ports import Choice, DecisionRecord, Pose
from vlmexplore.selectors.vlm import make_selector


def _episode(sel, n_decisions: int = 6) -> list[Choice]:
    out = []
    for step in range(1, n_decisions + 1):
        ctx = make_ctx(step=step, n=2 + step % 3, path_d=[3.0, 1.0, 2.0, 4.0][: 2 + step % 3])
        ch = sel.choose(ctx)
        out.append(ch)
        outcome = "reached" if step % 2 else "no_path"
        sel.outcome(DecisionRecord(step, ctx.pose, len(ctx.frontiers), ch.index, (0.0, 0.0), outcome))
    sel.close()
    return out


SCRIPT = [text("1\nleft"), status(500), text("0"), text("garbage"), text("2"), status(429, "0.05"),
          slow(0.6, "1"), text("1"), EMPTY, EMPTY, text("0\nok")]


@pytest.mark.parametrize("proto", ["gemini", "openai", "anthropic"])
def test_replay_gives_the_same_choices(proto: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    rec = tmp_path / "rec"
    monkeypatch.setenv(KEY_VARS[proto], FAKE_KEY)
    with FakeVlmServer(list(SCRIPT)) as srv:
        live = _episode(make_selector(vlm_config(proto, srv.url(proto), timeout_s=0.4), np.random.default_rng(0), rec))
    assert any(c.fallback for c in live) or any(c.reason == "vlm:corrected" for c in live)
    monkeypatch.delenv(KEY_VARS[proto])
    cfg = vlm_config("replay", "", replay_file=str(rec), timeout_s=0.4)
    again = _episode(make_selector(cfg, np.random.default_rng(0), tmp_path / "re"))
    key = [(c.index, c.reason, c.fallback, c.calls, round(c.latency_s, 6), c.tokens_in, c.tokens_out)
           for c in live]
    assert key == [(c.index, c.reason, c.fallback, c.calls, round(c.latency_s, 6), c.tokens_in, c.tokens_out)
                   for c in again]
    assert [[e["event"] for e in c.events] for c in live] == [[e["event"] for e in c.events] for c in again]
    # The replay's own record is the same exchange sequence.
    a = (rec / "vlm" / "exchanges.jsonl").read_text().splitlines()
    b = (tmp_path / "re" / "vlm" / "exchanges.jsonl").read_text().splitlines()
    assert len(a) == len(b)


def test_replay_diverges_clearly(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("OPENAI_API_KEY", FAKE_KEY)
    with FakeVlmServer([text("1")]) as srv:
        sel = make_selector(vlm_config("openai", srv.url("openai")), np.random.default_rng(0), tmp_path)
        sel.choose(make_ctx(n=3))
        sel.close()
    sel = make_selector(vlm_config("replay", replay_file=str(tmp_path)), np.random.default_rng(0), None)
    with pytest.raises(UserError, match="differs from the record"):
        sel.choose(make_ctx(n=4))
    sel = make_selector(vlm_config("replay", replay_file=str(tmp_path / "vlm" / "exchanges.jsonl")),
                        np.random.default_rng(0), None)
    assert sel.choose(make_ctx(n=3)).index == 1
    with pytest.raises(UserError, match="more VLM requests"):
        sel.choose(make_ctx(step=2, n=3))


def test_replay_setup_errors(tmp_path: Path) -> None:
    with pytest.raises(UserError, match="replay_file"):
        make_selector(vlm_config("replay"), np.random.default_rng(0), None)
    with pytest.raises(UserError, match="no VLM record"):
        make_selector(vlm_config("replay", replay_file=str(tmp_path / "nothing")), np.random.default_rng(0), None)


def test_outcome_notes_follow_the_decisions(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("OPENAI_API_KEY", FAKE_KEY)
    with FakeVlmServer([text("1"), status(400), text("0")]) as srv:
        sel = make_selector(vlm_config("openai", srv.url("openai")), np.random.default_rng(0), None)
        c1 = sel.choose(make_ctx(step=1))
        sel.outcome(DecisionRecord(1, Pose(0, 0, 0), 3, c1.index, (0, 0), "no_path"))
        c2 = sel.choose(make_ctx(step=2, path_d=[2.0, 1.0, 3.0]))  # 400: fallback, the note waits
        assert c2.fallback and c2.reason == "fallback:client_error"
        sel.outcome(DecisionRecord(2, Pose(0, 0, 0), 3, c2.index, (0, 0), "reached"))
        sel.choose(make_ctx(step=3))
        sel.close()
    last = srv.posts()[-1].messages()
    assert [m["role"] for m in last] == ["user", "model", "user"]  # the failed turn was taken out
    note = last[-1]["parts"][0][1]
    assert "frontier 1 was not reached (no_path)" in note
    assert "nearest rule" in note and "reached" in note
