"""The compiled kernels (numba) give bit for bit what their NumPy twins give: scans, the mapper's
log-odds and map, the revealed mask and its count, renders, the new-area estimate, the segment
test, and a whole episode's records."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from vlmexplore.core.config import Config
from vlmexplore.core.frontiers import visible_unknown_area
from vlmexplore.core.grid import OCCUPIED, OccupancyGrid
from vlmexplore.core.ports import Pose
from vlmexplore.nav.costmap import Costmap
from vlmexplore.nav.navigator import _segment_traversable
from vlmexplore.sim import kernels
from vlmexplore.sim.robot import SimRobot
from vlmexplore.util import jit
from vlmexplore.worlds.catalogue import load_world
from vlmexplore.worlds.start import choose_start

pytestmark = pytest.mark.skipif(not jit.enabled(), reason="numba is not installed or VLMEXPLORE_JIT=0")


def _robot(world_name: str, cfg: Config, seed: int = 0) -> tuple[SimRobot, list[tuple[float, float, float]]]:
    world = load_world(world_name)
    rng = np.random.default_rng(seed)
    robot = SimRobot(world, cfg, rng, Pose(*(world.start or choose_start(world))))
    free = np.argwhere(robot.navigable_mask())
    pick = free[np.random.default_rng(seed + 1).integers(0, len(free), 60)]
    poses = [(*world.cell_to_world(int(r), int(c)), float(a))
             for (r, c), a in zip(pick, np.random.default_rng(seed + 2).uniform(-math.pi, math.pi, 60), strict=True)]
    return robot, poses


def _sense_all(robot: SimRobot, poses: list[tuple[float, float, float]]) -> list[object]:
    out: list[object] = []
    for x, y, yaw in poses:
        robot._pose = Pose(x, y, yaw)
        scan = robot.depth.cast(x, y, yaw, robot.rng)
        changed = robot.mapper.update(scan)
        robot.coverage_tracker.update(x, y, yaw)
        out.append((scan.ranges.copy(), scan.hit_idx.copy(), scan.miss_idx.copy(), changed,
                    robot.coverage_tracker.nav_revealed))
    out.append((robot.mapper.log_odds(), robot.mapper.data_view.copy(), robot.revealed_mask(), robot.mapper.version))
    return out


def _same(a: object, b: object) -> bool:
    if isinstance(a, np.ndarray):
        return isinstance(b, np.ndarray) and a.dtype == b.dtype and np.array_equal(a, b, equal_nan=True)
    if isinstance(a, (tuple, list)):
        return isinstance(b, (tuple, list)) and len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    return a == b


@pytest.mark.parametrize("world_name,noise,fov", [("tb3_sandbox", 0.0, 360.0), ("aws_small_house", 0.02, 90.0),
                                                  ("office", 0.0, 90.0), ("warehouse", 0.01, 360.0)])
def test_sensing_kernels_match_numpy(world_name: str, noise: float, fov: float) -> None:
    cfg = Config()
    cfg.sim.range_noise_std_m = noise
    cfg.sim.coverage_fov_deg = fov
    robot, poses = _robot(world_name, cfg)
    fast = _sense_all(robot, poses)
    with jit.numpy_only():
        robot_np, poses_np = _robot(world_name, cfg)
        ref = _sense_all(robot_np, poses_np)
    assert poses == poses_np
    assert _same(fast, ref)
    # The scans did reach walls and map something (the comparison is not between empty results).
    assert any(len(step[1]) for step in fast[:-1])  # type: ignore[index,arg-type]
    assert fast[-1][2].sum() > 0  # type: ignore[index]
    # without noise the scan ran as one kernel that calls the others (compiled, not the NumPy code)
    assert not jit.enabled() or kernels.cast_beams.compiled() is not None


def test_renders_match_numpy() -> None:
    robot, poses = _robot("aws_small_house", Config())
    fast = [robot.render(*p) for p in poses[:6]]
    with jit.numpy_only():
        ref = [robot.render(*p) for p in poses[:6]]
    for a, b in zip(fast, ref, strict=True):
        assert np.array_equal(a, b)


def _explored(seed: int) -> tuple[OccupancyGrid, np.ndarray]:
    robot, poses = _robot("aws_small_house", Config(), seed)
    for x, y, yaw in poses[:8]:
        robot._pose = Pose(x, y, yaw)
        robot.sense()
    grid = robot.occupancy()
    return grid, np.asarray(grid.data == OCCUPIED)


def test_new_area_estimate_matches_numpy() -> None:
    grid, walls = _explored(3)
    rng = np.random.default_rng(0)
    goals = [grid.cell_to_world(int(r), int(c)) for r, c in np.argwhere(grid.data == 0)[rng.integers(0, 10**9, 40) % int((grid.data == 0).sum())]]
    fast = [visible_unknown_area(grid, walls, g, 5.0) for g in goals]
    with jit.numpy_only():
        ref = [visible_unknown_area(grid, walls, g, 5.0) for g in goals]
    assert fast == ref
    assert max(fast) > 1.0 and min(fast) < max(fast)


def test_segment_test_matches_numpy() -> None:
    grid, _ = _explored(4)
    cm = Costmap.build(grid, 0.18)
    rng = np.random.default_rng(1)
    x0, y0 = grid.origin[0], grid.origin[1]
    w, h = grid.width * grid.resolution, grid.height * grid.resolution
    segs = [tuple(float(v) for v in (x0 + rng.uniform(-0.5, w + 0.5), y0 + rng.uniform(-0.5, h + 0.5),
                                     x0 + rng.uniform(0, w), y0 + rng.uniform(0, h))) for _ in range(400)]
    free = [grid.cell_to_world(int(r), int(c)) for r, c in np.argwhere(cm.traversable)[::97][:200]]
    segs += [(a[0], a[1], b[0], b[1]) for a, b in zip(free, free[1:] + free[:1], strict=True)]
    segs += [(a[0], a[1], a[0] + 0.2, a[1] - 0.1) for a in free]
    fast = [_segment_traversable(cm, *s) for s in segs]
    with jit.numpy_only():
        ref = [_segment_traversable(cm, *s) for s in segs]
    assert fast == ref
    assert any(fast) and not all(fast)


def test_episode_records_match_numpy(tmp_path: Path) -> None:
    from vlmexplore.commands.main import main

    def run(out: Path) -> None:
        assert main(["explore", "--world", "tb3_sandbox", "--seed", "3", "--out", str(out), "--force", "--quiet",
                     "--set", "sim.range_noise_std_m=0.01"]) in (0, None)

    run(tmp_path / "fast")
    with jit.numpy_only():
        run(tmp_path / "numpy")
    for name in ("trajectory.csv", "coverage.csv", "decisions.jsonl"):
        assert (tmp_path / "fast" / name).read_bytes() == (tmp_path / "numpy" / name).read_bytes(), name


def test_warm_up_loads_the_signatures_an_episode_calls(tmp_path: Path) -> None:
    """The warm-up's arguments have the types the drive passes: after a whole episode every warmed
    kernel still has the one signature the warm-up loaded (run in a fresh interpreter)."""
    import subprocess
    import sys

    code = (
        "from vlmexplore.commands.main import main\n"
        "from vlmexplore.util import jit\n"
        "from vlmexplore.runner.episode import warm_kernels\n"
        "warm_kernels()\n"
        "warmed = {k.__name__: len(k.compiled().signatures) for k in jit._REGISTRY if k.warm}\n"
        f"main(['explore', '--world', 'aws_small_house', '--seed', '1', '--out', r'{tmp_path / 'ep'}', '--force', '--quiet'])\n"
        "after = {k.__name__: len(k.compiled().signatures) for k in jit._REGISTRY if k.warm}\n"
        "print(warmed, after)\n"
        "assert warmed and all(v == 1 for v in warmed.values()), warmed\n"
        "assert after == warmed, (warmed, after)\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=False)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "_unknown_in_sight" in proc.stdout and "_segment_on" in proc.stdout


def test_rrt_segment_walk_matches_numpy() -> None:
    from vlmexplore.methods.nbv import segment_check

    grid, _ = _explored(5)
    rng = np.random.default_rng(2)
    x0, y0 = grid.origin[0], grid.origin[1]
    w, h = grid.width * grid.resolution, grid.height * grid.resolution
    free = np.argwhere(grid.data == 0)
    cells = free[rng.integers(0, len(free), 2000)]
    near = np.column_stack([x0 + (cells[:, 1] + 0.5) * grid.resolution, y0 + (cells[:, 0] + 0.5) * grid.resolution])
    near = np.vstack([near, np.column_stack([x0 + rng.uniform(0, w, 300), y0 + rng.uniform(0, h, 300)])])
    new = near + rng.normal(0.0, 1.5, near.shape)
    new[:20] = near[:20]  # zero-length segments
    fast = segment_check(grid, near, new)
    with jit.numpy_only():
        ref = segment_check(grid, near, new)
    assert _same(fast, ref)
    assert set(fast[0].tolist()) == {-1, 0, 1}


def test_rrt_information_gain_matches_numpy() -> None:
    from vlmexplore.methods.nbv import information_gain

    grid, _ = _explored(5)
    rng = np.random.default_rng(4)
    x0, y0 = grid.origin[0], grid.origin[1]
    w, h = grid.width * grid.resolution, grid.height * grid.resolution
    pts = np.column_stack([x0 + rng.uniform(-1.0, w + 1.0, 2000), y0 + rng.uniform(-1.0, h + 1.0, 2000)])
    for radius in (0.5, 1.0):
        fast = information_gain(grid, pts, radius)
        with jit.numpy_only():
            ref = information_gain(grid, pts, radius)
        assert fast.tobytes() == ref.tobytes()
        assert (fast > 0).any() and (fast == 0).any()


def test_rrt_detectors_match_numpy() -> None:
    from vlmexplore.methods.nbv import RrtDetector

    data = np.zeros((200, 200), np.int8)  # 10 m square, free, its right quarter unknown, pillars
    data[:, 150:] = -1
    data[40:60, 40:60] = data[120:140, 90:110] = OCCUPIED
    grid = OccupancyGrid(data, 0.05)
    root = (2.0, 5.0)
    bounds = (grid.origin[0], grid.origin[0] + grid.width * grid.resolution,
              grid.origin[1], grid.origin[1] + grid.height * grid.resolution)

    def detect() -> tuple[bytes, bytes]:
        rng = np.random.default_rng(5)
        glob, loc = RrtDetector(root, 15.0, local=False), RrtDetector(root, 1.0, local=True)
        found = [d.run(grid, rng, 3000, bounds, root) for d in (glob, loc)]
        return np.vstack(found).tobytes(), glob.nodes.tobytes()

    fast = detect()
    with jit.numpy_only():
        ref = detect()
    assert fast == ref and len(fast[1]) > 300 * 16  # enough nodes for k-d trees and a fresh tail
