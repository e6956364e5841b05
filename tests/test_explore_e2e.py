"""End-to-end: the real `vlmexplore explore` command on real maps shipped with the package."""

import csv
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from vlmexplore.commands.main import main
from vlmexplore.sim.coverage import reveal_along
from vlmexplore.worlds.catalogue import load_world

REAL_WORLDS = ["aws_small_house", "tb3_sandbox"]


def _read_csv(path: Path) -> tuple[list[str], np.ndarray]:
    with path.open() as fh:
        rows = list(csv.reader(fh))
    return rows[0], np.asarray(rows[1:], dtype=float)


def _crosses_wall(world, xy: np.ndarray) -> bool:
    """True if any straight piece between consecutive trajectory rows passes a blocked cell."""
    blocked = world.blocked
    step = world.resolution / 4
    for (x0, y0), (x1, y1) in zip(xy[:-1], xy[1:], strict=False):
        n = max(1, int(math.hypot(x1 - x0, y1 - y0) / step))
        for k in range(n + 1):
            x = x0 + (x1 - x0) * k / n
            y = y0 + (y1 - y0) * k / n
            r, c = world.world_to_cell(x, y)
            if blocked[r, c]:
                return True
    return False


@pytest.mark.parametrize("world_name", REAL_WORLDS)
def test_explore_command_on_a_real_map(tmp_path, world_name, capsys):
    out = tmp_path / "ep"
    rc = main(["explore", "--world", world_name, "--seed", "3", "--out", str(out), "--quiet"])
    assert rc == 0
    summary = capsys.readouterr().out.strip().splitlines()[-1]
    assert summary.startswith("complete") and str(out) in summary
    for name in ("result.json", "trajectory.csv", "coverage.csv", "decisions.jsonl", "map.png", "config.yaml",
                 "episode.npz"):
        assert (out / name).is_file(), name
    res = json.loads((out / "result.json").read_text())
    for key in ("world", "selector", "preset", "seed", "coverage", "distance_m", "termination", "decisions",
                "sim_time_s", "wall_time_s", "config", "version"):
        assert key in res, key
    assert res["world"] == world_name and res["selector"] == "nearest" and res["seed"] == 3
    assert res["termination"] == "complete"
    assert res["coverage"] >= 0.95
    assert res["config"]["frontier"]["min_contour_points"] == 20

    hdr, traj = _read_csv(out / "trajectory.csv")
    assert hdr == ["t", "x", "y", "yaw"]
    steps = np.hypot(*np.diff(traj[:, 1:3], axis=0).T)
    assert steps.max() <= 0.05 + 1e-3  # at least one row per 0.05 m driven
    assert abs(steps.sum() - res["distance_m"]) < 0.02 * res["distance_m"] + 0.05
    assert np.all(np.diff(traj[:, 0]) >= 0)

    world = load_world(world_name)
    assert not _crosses_wall(world, traj[:, 1:3])

    hdr, cov = _read_csv(out / "coverage.csv")
    assert hdr == ["distance_m", "coverage"]
    assert cov[0, 0] == 0.0
    assert np.all(np.diff(cov[:, 1]) >= -1e-9)  # coverage never decreases
    gaps = np.diff(cov[:, 0])
    assert gaps.max() <= 0.5 + 0.06
    assert abs(cov[-1, 1] - res["coverage"]) < 1e-3

    # Coverage recomputed from trajectory.csv with the 5 m / 360-degree rule agrees.
    npz = np.load(out / "episode.npz")
    navigable = npz["navigable"]
    revealed = reveal_along(world, traj[:, 1:4], 5.0, 360.0, navigable)
    recomputed = float((revealed & navigable).sum() / navigable.sum())
    assert abs(recomputed - res["coverage"]) < 0.01

    lines = [json.loads(line) for line in (out / "decisions.jsonl").read_text().splitlines()]
    decisions = [d for d in lines if "decision" in d and "event" not in d]
    assert len(decisions) == res["decisions"] >= 1
    for d in decisions:
        assert {"pose", "candidates", "choice", "reason", "selector"} <= set(d)
        assert 0 <= d["choice"] < len(d["candidates"]) <= 5


def test_paper_preset_and_overrides_reach_the_config(tmp_path):
    out = tmp_path / "ep"
    rc = main(["explore", "--world", "tb3_sandbox", "--preset", "paper", "--set", "frontier.max_frontiers=3",
               "--max-distance", "5", "--out", str(out), "--quiet"])
    assert rc == 0
    res = json.loads((out / "result.json").read_text())
    assert res["preset"] == "paper"
    assert res["config"]["loop"]["blacklist_mode"] == "grid"
    assert res["config"]["loop"]["final_sweep"] is False
    assert res["config"]["frontier"]["max_frontiers"] == 3
    assert res["config"]["limits"]["max_distance_m"] == 5.0
    assert res["termination"] in ("max_distance", "complete")
    assert res["distance_m"] <= 5.0 + 0.3


@pytest.mark.parametrize(
    "argv,needle",
    [
        (["--world", "no_such_world"], "no_such_world"),
        (["--world", "office", "--start", "0,0,0"], "start"),
        (["--world", "office", "--start", "abc"], "--start"),
        (["--world", "office", "--set", "frontier.nope=1"], "frontier.nope"),
        (["--world", "office", "--set", "frontier.max_frontiers=many"], "integer"),
        (["--world", "office", "--max-distance", "-3"], "max-distance"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(tmp_path, argv, needle):
    p = subprocess.run([sys.executable, "-m", "vlmexplore.commands.main", "explore", *argv, "--out", str(tmp_path / "x"),
                        "--quiet"], capture_output=True, text=True, timeout=120)
    assert p.returncode == 2
    err = p.stderr.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in p.stderr
    assert needle in err[0]


def test_ctrl_c_writes_partial_results(tmp_path):
    out = tmp_path / "ep"
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen([sys.executable, "-m", "vlmexplore.commands.main", "explore", "--world", "large_building",
                             "--out", str(out), "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=env)
    deadline = time.time() + 60
    while time.time() < deadline and not (out / "decisions.jsonl.partial").exists():  # named at the end
        time.sleep(0.1)
    time.sleep(1.5)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    res = json.loads((out / "result.json").read_text())
    assert res["termination"] == "interrupted"
    assert res["distance_m"] > 0
    assert (out / "trajectory.csv").read_text().startswith("t,x,y,yaw")
