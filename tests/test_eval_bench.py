"""``vlmexplore bench``: the matrix, atomic episode folders, failures, and resuming after a kill."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from vlmexplore.commands.main import main
from vlmexplore.core.errors import UserError
from vlmexplore.eval.bench import expand_methods, expand_seeds, expand_worlds, plan_bench
from vlmexplore.eval.executors import CRASH_MESSAGE, Task, is_done, publish, run_task

TESTS = Path(__file__).resolve().parent
FAKE = "test_eval_synth:fake_runner"


def episodes(out: Path) -> dict[str, dict]:
    found = {}
    for p in sorted(out.iterdir()):
        if p.is_dir() and "__" in p.name and not p.name.startswith("."):
            found[p.name] = json.loads((p / "result.json").read_text())
    return found


def leftovers(out: Path) -> list[str]:
    return [p.name for p in out.iterdir() if p.name.startswith((".partial-", ".trash-"))]


def bench_cmd(out: Path, worlds: str, seeds: int = 2, *extra: str) -> list[str]:
    return [sys.executable, "-m", "vlmexplore.commands.main", "bench", "--worlds", worlds, "--methods", "nearest",
            "--seeds", str(seeds), "--workers", "2", "--out", str(out), "--runner", FAKE, "--no-animation", *extra]


def env() -> dict[str, str]:
    e = dict(os.environ)
    e["PYTHONPATH"] = os.pathsep.join([str(TESTS), e.get("PYTHONPATH", "")])
    return e


def test_expand_matrix(tmp_path: Path) -> None:
    (tmp_path / "a").mkdir()
    (tmp_path / "b" / "c").mkdir(parents=True)
    for name in ("a/map.yaml", "b/map.yaml", "b/house.json", "b/c/map.yaml", "notes.md"):
        (tmp_path / name).write_text("x")
    labels = [lab for lab, _ in expand_worlds(str(tmp_path))]
    assert labels == ["a", "c", "house", "b"]  # a map.yaml is named after its folder
    assert [lab for lab, _ in expand_worlds(f"{tmp_path}/a/map.yaml,{tmp_path}/b/map.yaml,office")] == [
        "a", "b", "office"]
    assert expand_methods("nearest,vlm,explore_lite,nbv,tour") == [
        ("nearest", "frontier", "nearest"), ("vlm", "frontier", "vlm"), ("explore_lite", "explore_lite", "nearest"),
        ("nbv", "nbv", "nearest"), ("tour", "tour", "nearest")]
    assert expand_seeds("3") == [0, 1, 2] and expand_seeds("4,9") == [4, 9]
    for bad in (lambda: expand_methods("nearest,bogus"), lambda: expand_seeds("0"), lambda: expand_seeds("x"),
                lambda: expand_worlds(f"{tmp_path}/missing.yaml"), lambda: expand_worlds(" , ")):
        with pytest.raises(UserError):
            bad()


def test_bad_arguments_are_one_line_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "--worlds", "office", "--methods", "bogus", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("vlmexplore: error: unknown method 'bogus'") and err.count("\n") == 1


@pytest.mark.slow
def test_failures_are_recorded_and_the_rest_go_on(tmp_path: Path) -> None:
    out = tmp_path / "out"
    proc = subprocess.run(bench_cmd(out, "good,bad,crash", 2, "-q", "--no-report"), env=env(), capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 1, proc.stderr
    eps = episodes(out)
    assert sorted(eps) == sorted(f"{w}__nearest__seed{s}" for w in ("good", "bad", "crash") for s in (0, 1))
    assert all(eps[f"good__nearest__seed{s}"]["status"] == "ok" for s in (0, 1))
    bad = eps["bad__nearest__seed0"]
    assert bad["status"] == "failed" and "cannot load world 'bad'" in bad["error"]
    assert (out / "bad__nearest__seed0" / "error.txt").read_text().startswith("Traceback")
    assert eps["crash__nearest__seed1"]["status"] == "failed" and eps["crash__nearest__seed1"]["error"] == CRASH_MESSAGE
    assert leftovers(out) == []
    assert "3 ok" not in proc.stdout and "2 ok, 4 failed" in proc.stdout
    # rerun: nothing to do; --retry-failed runs the failed ones only
    again = subprocess.run(bench_cmd(out, "good,bad,crash", 2, "-q", "--no-report"), env=env(), capture_output=True,
                           text=True, timeout=120)
    assert again.returncode == 0 and "6 already done" in again.stdout
    retry = subprocess.run(bench_cmd(out, "good,bad,crash", 2, "-q", "--no-report", "--retry-failed"), env=env(),
                           capture_output=True, text=True, timeout=120)
    assert "2 already done, 0 ok, 4 failed" in retry.stdout
    assert len(episodes(out)) == 6 and leftovers(out) == []


@pytest.mark.slow
def test_killed_bench_resumes_with_every_episode_once(tmp_path: Path) -> None:
    out = tmp_path / "out"
    worlds = "slow_a,slow_b"
    proc = subprocess.Popen(bench_cmd(out, worlds, 2, "-q", "--no-report"), env=env(), stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not (out.exists() and episodes(out)):
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)  # the bench dies mid-run, its workers with it
    proc.wait(timeout=10)
    time.sleep(1.0)  # orphaned workers notice the dead parent and exit (one may publish just before)
    first = episodes(out)
    assert 1 <= len(first) < 4
    stamps = {k: (out / k / "result.json").stat().st_mtime_ns for k in first}
    done = subprocess.run(bench_cmd(out, worlds, 2, "-q"), env=env(), capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert f"{len(first)} already done" in done.stdout
    final = episodes(out)
    assert sorted(final) == sorted(f"{w}__nearest__seed{s}" for w in ("slow_a", "slow_b") for s in (0, 1))
    assert all(r["status"] == "ok" for r in final.values())
    assert {k: (out / k / "result.json").stat().st_mtime_ns for k in first} == stamps  # not run again
    assert leftovers(out) == []
    rows = (out / "results.csv").read_text().strip().splitlines()
    assert len(rows) == 1 + 4


def test_publish_is_atomic_and_first_wins(tmp_path: Path) -> None:
    task = Task(key="w__nearest__seed0", out_root=str(tmp_path), world="w", world_label="w", method_label="nearest",
                method="frontier", selector="nearest", seed=0, runner=FAKE)
    s1 = run_task(task)
    assert s1["status"] == "ok" and s1["state"] == "published" and is_done(tmp_path / task.key)
    s2 = run_task(task)  # a second run of the same episode (an orphan) is dropped
    assert s2["state"] == "duplicate" and leftovers(tmp_path) == []
    # an episode that ended interrupted is not done
    res = json.loads((tmp_path / task.key / "result.json").read_text())
    res["termination"] = "interrupted"
    (tmp_path / task.key / "result.json").write_text(json.dumps(res))
    assert not is_done(tmp_path / task.key)
    tmp = tmp_path / ".partial-x"
    tmp.mkdir()
    (tmp / "result.json").write_text(json.dumps({"status": "ok", "termination": "complete"}))
    assert publish(tmp, task) == "published" and is_done(tmp_path / task.key) and leftovers(tmp_path) == []


def test_plan_skips_done_episodes(tmp_path: Path) -> None:
    plan = plan_bench("w1,w2", "nearest,nbv", 2, tmp_path, runner=FAKE)
    assert plan.total == 8 and len(plan.tasks) == 8
    run_task(plan.tasks[0])
    again = plan_bench("w1,w2", "nearest,nbv", 2, tmp_path, runner=FAKE)
    assert again.skipped == [plan.tasks[0].key] and len(again.tasks) == 7


@pytest.mark.slow
def test_real_episodes_killed_and_resumed(tmp_path: Path) -> None:
    """The real run_episode: 2 small worlds x 1 method x 2 seeds, short episodes, SIGKILL after the
    first episode is published, then the same command again."""
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "vlmexplore.commands.main", "bench", "--worlds", "apartment,tb3_sandbox", "--methods", "nearest",
           "--seeds", "2", "--workers", "2", "--out", str(out), "--max-distance", "6", "-q", "--no-animation"]
    proc = subprocess.Popen([*cmd, "--no-report"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None and not (out.exists() and episodes(out)):
        time.sleep(0.05)
    assert proc.poll() is None, proc.stderr.read().decode() if proc.stderr else ""
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=10)
    if proc.stderr:
        proc.stderr.close()
    time.sleep(1.0)
    first = episodes(out)
    stamps = {k: (out / k / "result.json").stat().st_mtime_ns for k in first}
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    final = episodes(out)
    assert sorted(final) == sorted(f"{w}__nearest__seed{s}" for w in ("apartment", "tb3_sandbox") for s in (0, 1))
    for key, res in final.items():
        assert res["status"] == "ok", (key, res.get("error"))
        assert res["termination"] in ("max_distance", "complete")
        assert res["distance_m"] <= 6.5
        for name in ("trajectory.csv", "coverage.csv", "decisions.jsonl", "episode.npz", "map.png", "bench.json"):
            assert (out / key / name).exists()
    assert {k: (out / k / "result.json").stat().st_mtime_ns for k in first} == stamps
    assert leftovers(out) == []
    with (out / "results.csv").open() as fh:
        rows = fh.read().strip().splitlines()
    assert len(rows) == 5 and (out / "report.html").exists() and (out / "figures" / "paths_apartment.png").exists()


@pytest.mark.slow
def test_ctrl_c_stops_the_bench_and_leaves_no_temp_folders(tmp_path: Path) -> None:
    out = tmp_path / "out"
    proc = subprocess.Popen(bench_cmd(out, "slow1,slow2,slow3", 6, "-q", "--no-report"), env=env(),
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not (out.exists() and episodes(out)):
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    rc = proc.wait(timeout=30)
    err = proc.stderr.read() if proc.stderr else ""
    if proc.stderr:
        proc.stderr.close()
    assert rc == 130 and "interrupted" in err
    assert leftovers(out) == [] and 1 <= len(episodes(out)) < 18  # it stopped before the remaining episodes
