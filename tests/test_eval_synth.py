"""Synthetic episode folders (a hand-made world, path and coverage log) for the eval tests.

Other eval test files import ``write_episode`` and the fake runners from here (pytest puts
tests/ on sys.path; spawned bench workers inherit it).
"""

from __future__ import annotations

import csv
import json
import math
import os
import time
from pathlib import Path
from typing import Any

import numpy as np

RES = 0.05


def small_world(width_m: float = 8.0, height_m: float = 6.0) -> np.ndarray:
    """uint8 cells: 0 free, 1 wall, 2 out of bounds; a room with an inner wall and a doorway."""
    h, w = round(height_m / RES), round(width_m / RES)
    cells = np.full((h, w), 2, dtype=np.uint8)
    cells[4:-4, 4:-4] = 1
    cells[6:-6, 6:-6] = 0
    mid = w // 2
    cells[6:-6, mid - 1 : mid + 1] = 1
    cells[h // 2 - 10 : h // 2 + 10, mid - 1 : mid + 1] = 0  # doorway of 1 m
    return cells


def hand_path() -> np.ndarray:
    """A path through the left room, the doorway, the right room and back to the doorway."""
    corners = np.array([[1.0, 1.0], [1.0, 5.0], [3.0, 5.0], [3.0, 3.0], [6.5, 3.0], [6.5, 5.0], [6.5, 3.0], [4.5, 3.0]])
    pts = [corners[0]]
    for a, b in zip(corners[:-1], corners[1:], strict=True):
        n = max(1, int(math.ceil(np.hypot(*(b - a)) / 0.02)))
        for k in range(1, n + 1):
            pts.append(a + (b - a) * k / n)
    return np.asarray(pts)


def reveal(cells: np.ndarray, xy: np.ndarray, radius: float = 5.0) -> np.ndarray:
    """Privileged-style coverage without line of sight (good enough for a known episode)."""
    h, w = cells.shape
    yy, xx = np.mgrid[0:h, 0:w]
    cx, cy = (xx + 0.5) * RES, (yy + 0.5) * RES
    out = np.zeros((h, w), dtype=bool)
    for x, y in xy:
        out |= (cx - x) ** 2 + (cy - y) ** 2 <= radius**2
    return out


def write_episode(
    folder: Path,
    world: str = "synth",
    method: str = "frontier",
    selector: str = "nearest",
    seed: int = 0,
    radius: float = 2.0,
    path: np.ndarray | None = None,
    status: str = "ok",
    speed: float = 0.25,
    wall_time_s: float = 2.0,
) -> dict[str, Any]:
    """Write a complete episode folder; returns its result dict. Coverage uses ``radius`` so
    that the curve grows along the path (not everything is seen from the start)."""
    folder.mkdir(parents=True, exist_ok=True)
    cells = small_world()
    xy = hand_path() if path is None else np.asarray(path, dtype=float)
    seg = np.hypot(*np.diff(xy, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    t = s / speed + 3.0 * (s > 0)  # a 3 s scan at the start
    t[0] = 0.0
    yaw = np.concatenate([[0.0], np.arctan2(np.diff(xy[:, 1]), np.diff(xy[:, 0]))])
    with (folder / "trajectory.csv").open("w", newline="") as fh:
        wr = csv.writer(fh)
        wr.writerow(["t", "x", "y", "yaw"])
        for row in zip(t, xy[:, 0], xy[:, 1], yaw, strict=True):
            wr.writerow([f"{v:.4f}" for v in row])
    navigable = cells == 0
    rows = []
    rev = np.zeros(cells.shape, dtype=bool)
    done = 0
    sub = np.nonzero(np.concatenate([[True], np.diff(np.floor(s / 0.1)) > 0]))[0]  # a pose per 0.1 m
    for d in np.arange(0.0, s[-1] + 1e-9, 0.5):
        k = max(1, int(np.searchsorted(s, d, side="right")))
        new = sub[(sub >= done) & (sub < k)]
        if len(new):
            rev |= reveal(cells, xy[new], radius)
        done = k
        rows.append((d, float((rev & navigable).sum() / navigable.sum())))
    revealed = rev | reveal(cells, xy[sub[sub >= done]], radius) if (sub >= done).any() else rev
    final_cov = float((revealed & navigable).sum() / navigable.sum())
    with (folder / "coverage.csv").open("w", newline="") as fh:
        wr = csv.writer(fh)
        wr.writerow(["distance_m", "coverage"])
        for d, c in rows:
            wr.writerow([f"{d:.3f}", f"{c:.6f}"])
    occ = np.full(cells.shape, -1, dtype=np.int8)
    occ[revealed & navigable] = 0
    occ[revealed & (cells == 1)] = 100
    np.savez_compressed(
        folder / "episode.npz",
        world_cells=cells,
        revealed=revealed,
        navigable=navigable,
        occupancy=occ,
        resolution=np.float64(RES),
        origin=np.zeros(3),
    )
    scans = [xy[0].tolist(), [3.0, 5.0], [6.5, 5.0]]
    with (folder / "decisions.jsonl").open("w") as fh:
        for n, (x, y) in enumerate(scans[1:], start=1):
            k = int(np.argmin(np.hypot(xy[:, 0] - x, xy[:, 1] - y)))
            fh.write(json.dumps({"decision": n, "t": float(t[k]), "pose": [x, y, 0.0],
                                 "candidates": [{"index": 0, "goal": [x, y], "size": 30, "distance_m": 1.0},
                                                {"index": 1, "goal": [x + 1, y], "size": 25, "distance_m": 2.0}],
                                 "choice": 0, "reason": "nearest", "selector": selector, "events": []}) + "\n")
        fh.write(json.dumps({"event": "backtrack", "t": float(t[-1])}) + "\n")
    result = {
        "world": world, "world_source": "synthetic", "method": method, "selector": selector,
        "preset": "default", "seed": seed, "start": [float(xy[0, 0]), float(xy[0, 1]), 0.0],
        "coverage": final_cov, "distance_m": float(s[-1]), "termination": "complete",
        "decisions": len(scans) - 1, "sim_time_s": float(t[-1]), "wall_time_s": wall_time_s,
        "realtime_factor": float(t[-1]) / wall_time_s, "vlm_calls": 0, "vlm_wait_s": 0.0,
        "vlm_tokens_in": 0, "vlm_tokens_out": 0, "vlm_fallbacks": 0, "scan_points": scans,
        "config": {"sim": {"coverage_radius_m": radius, "coverage_fov_deg": 360.0}},
        "version": "test", "status": status, "error": None if status == "ok" else "synthetic failure",
    }
    (folder / "result.json").write_text(json.dumps(result))
    return result


def fake_runner(spec: Any, out_dir: Path, progress: bool = False) -> dict[str, Any]:
    """A stand-in for vlmexplore.runner.episode.run_episode: seed-dependent synthetic episodes.

    World names containing "bad" raise; "crash" kills the worker process; "slow" sleeps."""
    if "crash" in spec.world:
        os._exit(3)
    if "bad" in spec.world:
        raise RuntimeError(f"cannot load world {spec.world!r}")
    if "slow" in spec.world:
        time.sleep(1.0)
    rng = np.random.default_rng(spec.seed)
    path = hand_path() + rng.normal(0.0, 0.01, size=(len(hand_path()), 2))
    path = np.clip(path, 0.5, 7.5)
    method = spec.method
    return write_episode(Path(out_dir), world=spec.world, method=method, selector=spec.selector,
                         seed=spec.seed, path=path, radius=1.5 + 0.3 * spec.seed)


def test_synthetic_episode_is_consistent(tmp_path: Path) -> None:
    res = write_episode(tmp_path / "ep")
    assert 0.0 < res["coverage"] <= 1.0
    rows = np.loadtxt(tmp_path / "ep" / "coverage.csv", delimiter=",", skiprows=1)
    assert rows[0, 0] == 0.0 and np.all(np.diff(rows[:, 1]) >= 0)
