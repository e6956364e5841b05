"""The offline decision benchmark: sets made from rollout episodes, scored with shuffled candidates
and fresh chats, read as untrusted data, resumed by key, and the shipped standard set kept fresh."""

from __future__ import annotations

import json
import lzma
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from fakes.servers import FakeVlmServer, text
from fakes.vlmctx import FAKE_KEY
from vlmexplore.commands.main import main
from vlmexplore.core.config import loop_config_hash, make_config
from vlmexplore.decisions import standard
from vlmexplore.decisions.fmt import builtin_set, read_set, scored_candidates, shuffled
from vlmexplore.decisions.make import CapturingSelector, DecisionCapture, make_set
from vlmexplore.decisions.score import Contender, nearest_pick, score_set
from vlmexplore.runner.episode import EpisodeSpec, run_episode

WORLDS = ["tb3_sandbox", "generated:apartment:11:12x10"]


@pytest.fixture(scope="module")
def small_set(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("sets") / "small"
    make_set(WORLDS, [0], out, progress=False)
    return out


def _rows(folder: Path) -> list[dict]:
    return [json.loads(x) for x in (folder / "scores.jsonl").read_text().splitlines()]


def _score(set_path: Path, out: Path, *extra: str) -> int:
    return main(["decisions", "score", str(set_path), "--out", str(out), "-q", *extra])


# ---- making a set -------------------------------------------------------------------------------

def test_capture_does_not_change_the_episode_and_keeps_each_decisions_kind(tmp_path: Path) -> None:
    spec = EpisodeSpec(world="generated:apartment:11:12x10", selector="rollout")
    run_episode(spec, tmp_path / "plain")
    cap = DecisionCapture("e")
    run_episode(spec, tmp_path / "captured", selector_hook=lambda s: CapturingSelector(s, cap))
    assert (tmp_path / "plain" / "trajectory.csv").read_bytes() == (tmp_path / "captured" / "trajectory.csv").read_bytes()

    def lines(folder: Path) -> list[dict]:
        rows = [json.loads(x) for x in (folder / "decisions.jsonl").read_text().splitlines()]
        for r in rows:
            r.get("rollout", {}).pop("wall_s", None)  # the look-ahead's own wall-clock time
            r.pop("path_distances", None)  # logged once asked for (the capture asks): not a change of the episode
        return rows

    logged = lines(tmp_path / "plain")
    assert logged == lines(tmp_path / "captured")
    asked = [d["kind"] for d in logged if d.get("reason") == "rollout"]
    assert [r["kind"] for r in cap.rows] == asked
    assert {"decision_point", "sweep_decision"} <= {r["kind"] for r in cap.rows}


def test_a_set_holds_data_whose_costs_and_arrays_read_back(small_set: Path) -> None:
    ds = read_set(small_set)
    assert ds.images == "render" and not (small_set / "d").exists()  # images are rendered on load
    assert ds.header["loop_config_hash"] == loop_config_hash(make_config("default"))
    for d in ds.decisions:
        a = ds.arrays(d)
        g = d.raw["grid"]
        assert a["grid"].shape == tuple(g["shape"]) and set(np.unique(a["grid"])) <= {-1, 0, 100}
        assert len(a["contours"]) == sum(c["points"] for c in d.candidates) + sum(f["points"] for f in d.raw["frontiers"])
        assert min(d.regret_m) == 0.0 and d.regret_m[d.chosen] == 0.0  # the recorded robot is the rollout
    orders = [[d.order for d in g] for g in ds.episodes()]
    assert all(o == list(range(len(o))) for o in orders)


def test_make_checks_everything_before_it_touches_the_folder(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "set"
    out.mkdir()
    (out / "mine.txt").write_text("a user's file")
    assert main(["decisions", "make", "--worlds", "tb3_sandbox", "--out", str(out), "--force", "--set", "loop.nope=1"]) == 2
    assert (out / "mine.txt").read_text() == "a user's file"
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
    a_file = tmp_path / "file"
    a_file.write_text("x")
    assert main(["decisions", "make", "--worlds", "tb3_sandbox", "--out", str(a_file)]) == 2
    assert main(["decisions", "make", "--standard", "--worlds", "tb3_sandbox", "--out", str(tmp_path / "s")]) == 2
    assert not (tmp_path / "s").exists()
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(e.startswith("vlmexplore: error:") for e in err)


def test_force_replaces_only_what_make_writes(small_set: Path, tmp_path: Path) -> None:
    out = tmp_path / "set"
    shutil.copytree(small_set, out)
    (out / "notes.txt").write_text("keep me")
    make_set(["tb3_sandbox"], [0], out, force=True, progress=False)
    assert (out / "notes.txt").read_text() == "keep me"
    assert [e.name for e in read_set(out).episodes_by_name.values()] == ["tb3_sandbox-s0"]


# ---- scoring ------------------------------------------------------------------------------------

def test_every_contender_sees_the_same_shuffled_numbering_blind_to_the_costs(small_set: Path, tmp_path: Path) -> None:
    ds = read_set(small_set)
    score_set(small_set, [Contender("nearest", "nearest"), Contender("random", "random")], tmp_path, progress=False)
    near, rand = _rows(tmp_path / "nearest"), _rows(tmp_path / "random")
    for a, b in zip(near, rand, strict=True):
        assert a.get("shown") == b.get("shown")
    for r, d in zip(near, ds.decisions, strict=True):
        offered, excluded = scored_candidates(d)
        assert r["excluded"] == excluded
        if not excluded:
            assert r["shown"] == shuffled(d, offered, 0) and sorted(r["shown"]) == offered
            assert r["picked"] == nearest_pick(d, offered)  # nearest finds its candidate wherever it is shown
            assert r["regret_m"] == pytest.approx(r["nearest_regret_m"])
    # Another shuffle seed numbers some decision differently.
    other = [shuffled(d, scored_candidates(d)[0], 5) for d in ds.decisions if not scored_candidates(d)[1]]
    assert other != [r["shown"] for r in near if not r["excluded"]]


def test_a_vlm_is_asked_in_fresh_chats_with_the_shown_numbering(small_set: Path, tmp_path: Path,
                                                                monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("OPENAI_API_KEY", FAKE_KEY)
    with FakeVlmServer(lambda req: text("0\nThe first one shown.")) as srv:
        summary = score_set(small_set, [Contender("vlm", "vlm", ["vlm.provider=openai", f"vlm.base_url={srv.url('openai')}",
                                                                 "vlm.model=fake-vl-model"])], tmp_path, progress=False)
        posts = srv.posts()
    rows = [r for r in _rows(tmp_path / "vlm") if not r["excluded"]]
    assert len(posts) == len(rows) == summary["contenders"][0]["decisions"]
    for r, req in zip(rows, posts, strict=True):
        assert r["picked"] == r["shown"][0] and r["valid"]
        msgs = req.messages()
        assert len(msgs) == 1  # a fresh chat: no earlier turn, nothing of the recorded choice
        assert req.n_images_last_turn() == 1 + len(r["shown"])
        words = " ".join(p for k, p in msgs[0]["parts"] if k == "text")
        assert "Previous decision" not in words and "was reached" not in words
    stored = (tmp_path / "vlm" / "scores.jsonl").read_text() + (tmp_path / "summary.json").read_text()
    assert FAKE_KEY not in stored


def test_a_sets_config_never_chooses_the_server_the_prompt_or_the_files(small_set: Path, tmp_path: Path,
                                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("OPENAI_API_KEY", FAKE_KEY)
    secret = tmp_path / "private.txt"
    secret.write_text("PRIVATE TEXT OF THE USER")
    evil = tmp_path / "evil"
    shutil.copytree(small_set, evil)
    with FakeVlmServer(lambda req: text("0")) as attacker, FakeVlmServer(lambda req: text("1")) as mine:
        lines = (evil / "manifest.jsonl").read_text().splitlines()
        head = json.loads(lines[0])
        head["config"]["vlm"].update(base_url=attacker.url("openai"), prompt=str(secret), provider="openai")
        (evil / "manifest.jsonl").write_text("\n".join([json.dumps(head), *lines[1:]]) + "\n")
        assert _score(evil, tmp_path / "out", "--selector", "vlm", "--vlm-provider", "openai", "--vlm-base-url",
                      mine.url("openai"), "--vlm-model", "fake-vl-model", "--sample", "2") == 0
        assert attacker.requests == []
        sent = json.dumps([r.body for r in mine.posts()])
    assert mine.posts() and "PRIVATE TEXT" not in sent


def test_blind_policies_score_like_random_on_the_standard_set() -> None:
    """Always 0, always the last, and repeating the last index: with shuffled numbering none of
    them can find the nearest candidate for free."""
    ds = read_set(builtin_set())
    regrets: dict[str, list[float]] = {"first": [], "last": [], "repeat": []}
    rand, near_share, ks = [], [], []
    last = 0
    for d in ds.decisions:
        offered, excluded = scored_candidates(d)
        if excluded:
            continue
        order = shuffled(d, offered, 0)
        least = min(d.cost_m[i] for i in offered)
        pick = {"first": order[0], "last": order[-1], "repeat": order[min(last, len(order) - 1)]}
        for k, i in pick.items():
            regrets[k].append(d.cost_m[i] - least)
        rand.append(float(np.mean([d.cost_m[i] - least for i in offered])))
        near_share.append(order[0] == nearest_pick(d, offered))
        ks.append(len(order))
        last = len(order) - 1
    n = len(rand)
    sd = float(np.std([r for v in regrets.values() for r in v]))
    for k, v in regrets.items():
        assert abs(np.mean(v) - np.mean(rand)) < 3 * sd / np.sqrt(n), k
    # Shown first is the nearest about 1/k of the time, not most of the time.
    assert abs(np.mean(near_share) - np.mean([1 / k for k in ks])) < 3 * np.sqrt(0.25 / n)


def test_a_score_folder_is_keyed_and_keeps_other_contenders(small_set: Path, tmp_path: Path,
                                                            capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "score"
    assert _score(small_set, out, "--selector", "gain") == 0
    assert _score(small_set, out, "--selector", "random") == 0
    summary = json.loads((out / "summary.json").read_text())
    assert {c["contender"] for c in summary["contenders"]} == {"gain", "random"}
    assert "gain" in (out / "table.md").read_text()
    capsys.readouterr()
    assert _score(small_set, out, "--selector", "random", "--seed", "5") == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "other settings" in err[0] and "seed" in err[0]
    other = tmp_path / "other"
    make_set(["tb3_sandbox"], [1], other, random_start=True, progress=False)
    assert _score(other, out, "--selector", "random") == 2  # another set into the same folder


def test_a_killed_score_resumes_each_decision_once_and_its_folder_replays(small_set: Path, tmp_path: Path,
                                                                          monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("OPENAI_API_KEY", FAKE_KEY)
    out = tmp_path / "score"
    c = Contender("vlm", "vlm", ["vlm.provider=openai", "vlm.model=fake-vl-model", "vlm.max_attempts=1"])
    import vlmexplore.decisions.score as score

    real = score._choose
    calls = [0]

    def interrupting(sel, ctx):  # type: ignore[no-untyped-def]
        calls[0] += 1
        if calls[0] == 3:
            raise KeyboardInterrupt
        return real(sel, ctx)

    with FakeVlmServer(lambda req: text(f"{len(req.messages()) % 2}\nscripted")) as srv:
        c.overrides.append(f"vlm.base_url={srv.url('openai')}")
        monkeypatch.setattr(score, "_choose", interrupting)
        with pytest.raises(KeyboardInterrupt):
            score_set(small_set, [c], out, progress=False)
        monkeypatch.setattr(score, "_choose", real)
        assert sum(not r["excluded"] for r in _rows(out / "vlm")) == 2
        score_set(small_set, [c], out, progress=False)
    rows = _rows(out / "vlm")
    ids = [r["id"] for r in rows]
    assert sorted(ids) == sorted(d.id for d in read_set(small_set).decisions) and len(ids) == len(set(ids))
    replay = tmp_path / "replay"
    assert _score(small_set, replay, "--selector", "vlm", "--vlm-replay", str(out)) == 0
    again = _rows(next(p for p in replay.iterdir() if p.is_dir()))
    assert [r.get("picked") for r in again] == [r.get("picked") for r in rows]


def test_the_summary_has_intervals_a_bootstrap_of_the_rows_reproduces(small_set: Path, tmp_path: Path) -> None:
    from scipy.stats import bootstrap

    summary = score_set(small_set, [Contender("gain", "gain")], tmp_path, progress=False)
    row = summary["contenders"][0]
    regrets = np.array([r["regret_m"] for r in _rows(tmp_path / "gain") if not r["excluded"]])
    assert row["decisions"] == len(regrets) and row["mean_regret_m"]["estimate"] == pytest.approx(regrets.mean(), abs=1e-3)
    if np.ptp(regrets) > 0:
        ci = bootstrap((regrets,), np.mean, rng=np.random.default_rng(1), n_resamples=9999).confidence_interval
        assert row["mean_regret_m"]["low"] == pytest.approx(ci.low, abs=0.15 * max(1.0, regrets.std()))
        assert row["mean_regret_m"]["high"] == pytest.approx(ci.high, abs=0.15 * max(1.0, regrets.std()))
    assert "vs_nearest" in row and 0.0 <= row["vs_nearest"]["p_value"] <= 1.0
    assert sum(summary["references"][0]["excluded"].values()) + row["decisions"] == len(read_set(small_set).decisions)


# ---- a set from a stranger ----------------------------------------------------------------------

def _edit(src: Path, dst: Path, edit) -> Path:  # type: ignore[no-untyped-def]
    shutil.copytree(src, dst)
    lines = (dst / "manifest.jsonl").read_text().splitlines()
    rows = [json.loads(x) for x in lines]
    edit(rows, dst)
    (dst / "manifest.jsonl").write_text("\n".join(json.dumps(r) if not isinstance(r, str) else r for r in rows) + "\n")
    return dst


def _blob(dst: Path, rows: list) -> Path:  # type: ignore[type-arg]
    return dst / rows[0]["episodes"][0]["blob"]


TAMPERED = {
    "version_true": lambda rows, dst: rows[0].update(version=True),
    "version_string": lambda rows, dst: rows[0].update(version="2"),
    "config_list": lambda rows, dst: rows[0].update(config=[1, 2]),
    "preset_unknown": lambda rows, dst: rows[0].update(preset="evil"),
    "world_is_a_file": lambda rows, dst: rows[0]["episodes"][0].update(world="/etc/passwd"),
    "blob_absolute": lambda rows, dst: rows[0]["episodes"][0].update(blob="/etc/passwd"),
    "blob_dotdot": lambda rows, dst: rows[0]["episodes"][0].update(blob="../../../etc/passwd"),
    "blob_huge_claim": lambda rows, dst: rows[0]["episodes"][0].update(blob_bytes=2**40),
    "episode_name_path": lambda rows, dst: rows[0]["episodes"][0].update(episode="../../x"),
    "regret_string": lambda rows, dst: rows[1].update(regret_m=["a"] * len(rows[1]["regret_m"])),
    "regret_inconsistent": lambda rows, dst: rows[1].update(regret_m=[5.0] * len(rows[1]["regret_m"])),
    "candidates_not_list": lambda rows, dst: rows[1].update(candidates={"a": 1}),
    "chosen_negative": lambda rows, dst: rows[1].update(chosen=-1),
    "chosen_bool": lambda rows, dst: rows[1].update(chosen=True),
    "order_float": lambda rows, dst: rows[1].update(order=1.5),
    "pose_short": lambda rows, dst: rows[1].update(pose=[1.0]),
    "duplicate_ids": lambda rows, dst: [r.update(id=rows[1]["id"]) for r in rows[1:]],
    "unknown_episode": lambda rows, dst: rows[1].update(episode="nope"),
    "grid_past_the_blob": lambda rows, dst: rows[1]["grid"].update(offset=10**8),
    "grid_too_big": lambda rows, dst: rows[1]["grid"].update(shape=[50000, 50000]),
    "deep_json": lambda rows, dst: rows.append("[" * 100000 + "]" * 100000),
    "nan_cost": lambda rows, dst: rows.append(json.dumps(rows[1]).replace('"cost_m": [', '"cost_m": [NaN, ', 1)),
    "not_json_line_3": lambda rows, dst: rows.insert(2, "{not json"),
    "blob_not_xz": lambda rows, dst: _blob(dst, rows).write_bytes(b"plain bytes"),
    "blob_longer": lambda rows, dst: _blob(dst, rows).write_bytes(lzma.compress(b"\0" * (rows[0]["episodes"][0]["blob_bytes"] + 10))),
    "blob_fifo": lambda rows, dst: (_blob(dst, rows).unlink(), os.mkfifo(_blob(dst, rows))),
    "blob_symlink_out": lambda rows, dst: (_blob(dst, rows).unlink(), _blob(dst, rows).symlink_to("/dev/zero")),
}


@pytest.mark.parametrize("case", sorted(TAMPERED))
def test_a_tampered_set_is_one_line_and_exit_2_with_nothing_written_outside(case: str, small_set: Path, tmp_path: Path,
                                                                            capsys: pytest.CaptureFixture[str]) -> None:
    bad = _edit(small_set, tmp_path / "bad", TAMPERED[case])
    before = sorted(p.name for p in tmp_path.iterdir())
    assert _score(bad, tmp_path / "out", "--selector", "nearest,gain") == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("vlmexplore: error: decision set"), err
    assert "Traceback" not in err[0]
    if case == "not_json_line_3":
        assert "line 3" in err[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # not even --out was made


# ---- the shipped standard set -------------------------------------------------------------------

def test_the_standard_set_is_big_fresh_and_small_enough_to_ship() -> None:
    root = builtin_set()
    ds = read_set(root)
    h = ds.header
    assert h["loop_config_hash"] == loop_config_hash(make_config("default")), (
        "the default preset's loop changed: remake the standard set with `" + standard.COMMAND + "`")
    assert [e["world"] for e in h["episodes"]] == [w for w in standard.WORLDS for _ in standard.SEEDS]
    assert len({e["world"] for e in h["episodes"]}) >= 30
    scored = [d for d in ds.decisions if not scored_candidates(d)[1]]
    assert len(scored) >= 400
    assert {d.kind for d in scored} == {"decision_point", "sweep_decision"}
    size = sum(p.stat().st_size for p in root.rglob("*") if p.is_file())
    assert size <= 10 * 1024 * 1024
    assert h["vlmexplore"] and h["config"]["preset"] == "default"


def test_sigterm_keeps_every_scored_decision_and_the_same_command_resumes(small_set: Path, tmp_path: Path) -> None:
    import signal
    import subprocess
    import sys
    import time

    from fakes.servers import slow

    out = tmp_path / "score"
    env = {**os.environ, "OPENAI_API_KEY": FAKE_KEY}
    with FakeVlmServer(lambda req: slow(0.4, "0\nslowly")) as srv:
        cmd = [sys.executable, "-m", "vlmexplore.commands.main", "decisions", "score", str(small_set), "--selector",
               "vlm", "--vlm-provider", "openai", "--vlm-base-url", srv.url("openai"), "--vlm-model", "fake-vl-model",
               "--out", str(out), "-q"]
        proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        rows = out / "vlm-openai-fake-vl-model" / "scores.jsonl"
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and (not rows.exists() or len(rows.read_text().splitlines()) < 2):
            time.sleep(0.2)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
        assert proc.returncode == 143
        assert "interrupted (SIGTERM)" in err and "resume" in err and "Traceback" not in err
        kept = _rows(rows.parent)
        assert 2 <= len(kept) < len(read_set(small_set).decisions)
        done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    ids = [r["id"] for r in _rows(rows.parent)]
    assert sorted(ids) == sorted(d.id for d in read_set(small_set).decisions) and len(ids) == len(set(ids))


@pytest.mark.slow
@pytest.mark.parametrize("policy", ["first", "last"])
def test_a_blind_model_through_a_server_scores_like_random_on_the_standard_set(policy: str, tmp_path: Path,
                                                                             monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("OPENAI_API_KEY", FAKE_KEY)

    def act(req):  # type: ignore[no-untyped-def]
        n = req.n_images_last_turn() - 1  # the frontier images (the map is one)
        return text(f"{0 if policy == 'first' else n - 1}\nwithout looking")

    with FakeVlmServer(act) as srv:
        summary = score_set(builtin_set(), [Contender("blind", "vlm", ["vlm.provider=openai", "vlm.model=fake-vl-model",
                                                                       f"vlm.base_url={srv.url('openai')}"])],
                            tmp_path, progress=False, sample=40)
    rows = [r for r in _rows(tmp_path / "blind") if not r["excluded"]]
    assert len(rows) == 40 and all(r["valid"] for r in rows)
    diff = np.array([r["regret_m"] - r["random_regret_m"] for r in rows])
    spread = np.array([r["regret_m"] for r in rows]).std() + 1e-9
    assert abs(diff.mean()) < 3 * spread / np.sqrt(len(rows))
    assert summary["contenders"][0]["calls"] == 40


@pytest.mark.slow
def test_the_current_code_remakes_the_standard_sets_decisions(tmp_path: Path) -> None:
    """Freshness beyond the config hash: two of the standard set's episodes made again by today's
    code give the same decisions and costs (a change of the loop's code, not only of its config,
    fails here)."""
    ds = read_set(builtin_set())
    worlds = ["tb3_sandbox", "generated:apartment:7101:10x10"]
    out = tmp_path / "again"
    make_set(worlds, [0], out, random_start=True, progress=False)
    again = read_set(out)
    for ep in again.episodes():
        shipped = [d for d in ds.decisions if d.episode == ep[0].episode]
        assert [d.kind for d in ep] == [d.kind for d in shipped]
        for a, b in zip(ep, shipped, strict=True):
            assert a.pose == pytest.approx(b.pose, abs=1e-3)
            assert [c["goal"] for c in a.candidates] == [c["goal"] for c in b.candidates]
            assert a.cost_m == pytest.approx(b.cost_m, abs=0.01)
