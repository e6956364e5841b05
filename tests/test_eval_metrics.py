"""Metrics of an episode folder, on a known (hand-made) episode."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from test_eval_synth import write_episode
from vlmexplore.eval.metrics import (
    EpisodeError,
    distance_to_coverage,
    episode_metrics,
    episode_revisits,
    find_episodes,
    load_episode,
    time_at_distance,
)


def known_episode(folder: Path) -> None:
    """10 m east at 0.5 m/s with a 10 s turn in place at x = 5, then 4 m back west.
    Coverage grows linearly to 1.0 at 10 m of driving and stays there."""
    folder.mkdir(parents=True)
    rows = []
    t = 0.0
    for i in range(201):  # x = 0 .. 10 by 0.05
        x = 0.05 * i
        rows.append((t, x, 0.0, 0.0))
        if i == 100:
            for k in range(1, 11):
                rows.append((t + k, x, 0.0, 0.628 * k))  # turning in place
            t += 10.0
        t += 0.1
    for i in range(1, 81):  # back 4 m
        rows.append((t, 10.0 - 0.05 * i, 0.0, math.pi))
        t += 0.1
    (folder / "trajectory.csv").write_text("t,x,y,yaw\n" + "".join(f"{a:.3f},{b:.3f},{c:.3f},{d:.3f}\n" for a, b, c, d in rows))
    cov = "".join(f"{0.5 * k:.1f},{min(1.0, 0.05 * k):.4f}\n" for k in range(29))
    (folder / "coverage.csv").write_text("distance_m,coverage\n" + cov)
    lines = [
        {"decision": 1, "t": 1.0, "pose": [0.5, 0, 0], "candidates": [], "choice": 0, "reason": "vlm", "selector": "vlm", "events": []},
        {"event": "backtrack", "t": 3.0},
        {"event": "nav", "decision": 1, "success": True, "reason": "reached", "t": 4.0},
        {"decision": 2, "t": 5.0, "pose": [2.5, 0, 0], "candidates": [], "choice": 1, "reason": "vlm", "selector": "vlm", "events": []},
    ]
    (folder / "decisions.jsonl").write_text("".join(json.dumps(x) + "\n" for x in lines) + '{"decision": 3, "t"')  # torn line
    result = {
        "world": "line", "method": "frontier", "selector": "vlm", "preset": "paper", "seed": 4, "coverage": 1.0,
        "distance_m": 14.0, "termination": "complete", "decisions": 2, "sim_time_s": t, "wall_time_s": 0.5,
        "realtime_factor": t / 0.5, "vlm_calls": 3, "vlm_wait_s": 7.5, "vlm_tokens_in": 1200, "vlm_tokens_out": 90,
        "vlm_fallbacks": 1, "scan_points": [[0, 0]], "status": "ok", "error": None,
    }
    (folder / "result.json").write_text(json.dumps(result))


def test_known_episode(tmp_path: Path) -> None:
    known_episode(tmp_path / "ep")
    ep = load_episode(tmp_path / "ep")
    assert len(ep.decisions) == 2 and len(ep.events) == 2
    m = episode_metrics(ep)
    assert (m["world"], m["method"], m["seed"], m["preset"]) == ("line", "vlm", 4, "paper")
    assert m["coverage"] == 1.0 and m["distance_m"] == 14.0 and m["termination"] == "complete"
    assert m["trajectory_distance_m"] == pytest.approx(14.0, abs=1e-6)
    assert m["d90_m"] == pytest.approx(9.0) and m["d95_m"] == pytest.approx(9.5) and m["d99_m"] == pytest.approx(9.9)
    # 0.1 s per 0.05 m, plus the 10 s turn in place at 5 m
    assert m["t90_s"] == pytest.approx(18.0 + 10.0, abs=1e-3)
    assert m["t99_s"] == pytest.approx(19.8 + 10.0, abs=1e-3)
    assert m["decisions"] == 2 and m["vlm_calls"] == 3 and m["vlm_tokens_in"] == 1200 and m["vlm_wait_s"] == 7.5
    assert m["realtime_factor"] == pytest.approx(m["sim_time_s"] / 0.5)
    # the 4 m return is counted once; the turn in place adds nothing
    hist = episode_revisits(ep)
    assert len(hist) == 2 and hist[1] in (39, 40)
    assert m["revisit_max"] == 1


def test_time_at_distance_takes_first_moment() -> None:
    traj = np.array([[0, 0, 0, 0], [1, 1, 0, 0], [5, 1, 0, 1.0], [6, 2, 0, 0]], dtype=float)
    assert time_at_distance(traj, 1.0) == 1.0  # reached at t=1, not after the turn
    assert time_at_distance(traj, 1.5) == pytest.approx(5.5)
    assert math.isnan(time_at_distance(traj, math.nan))
    assert time_at_distance(traj, 99.0) == 6.0


def test_distance_to_coverage_interpolates_and_misses() -> None:
    cov = np.array([[0.0, 0.2], [0.5, 0.8], [1.0, 0.95]])
    assert distance_to_coverage(cov, 0.9) == pytest.approx(0.5 + 0.5 * (0.1 / 0.15))
    assert distance_to_coverage(cov, 0.1) == 0.0
    assert math.isnan(distance_to_coverage(cov, 0.99))
    assert math.isnan(distance_to_coverage(np.zeros((0, 2)), 0.9))


def test_failed_episode_with_only_result(tmp_path: Path) -> None:
    folder = tmp_path / "bad"
    folder.mkdir()
    (folder / "result.json").write_text(json.dumps({"world": "w", "method": "nbv", "status": "failed", "error": "boom"}))
    m = episode_metrics(load_episode(folder))
    assert m["status"] == "failed" and m["error"] == "boom" and m["method"] == "nbv"
    assert math.isnan(m["d90_m"]) and math.isnan(m["coverage"])


def test_synthetic_episode_metrics_agree_with_its_files(tmp_path: Path) -> None:
    res = write_episode(tmp_path / "a" / "ep1", seed=2)
    m = episode_metrics(load_episode(tmp_path / "a" / "ep1"))
    assert m["coverage"] == pytest.approx(res["coverage"]) and m["seed"] == 2
    assert m["trajectory_distance_m"] == pytest.approx(res["distance_m"], rel=1e-3)
    assert m["revisit_max"] >= 1  # the hand path drives back to the doorway


def test_find_episodes_skips_temp_folders(tmp_path: Path) -> None:
    for name in ("x/ep1", "ep2", ".partial-ep3-1-ab", "x/.trash-ep4"):
        (tmp_path / name).mkdir(parents=True)
        (tmp_path / name / "result.json").write_text("{}")
    assert [p.relative_to(tmp_path).as_posix() for p in find_episodes(tmp_path)] == ["ep2", "x/ep1"]
    with pytest.raises(EpisodeError):
        load_episode(tmp_path / "nothing")
    (tmp_path / "ep2" / "result.json").write_text("{not json")
    with pytest.raises(EpisodeError):
        load_episode(tmp_path / "ep2")
