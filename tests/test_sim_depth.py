"""Depth camera / laser scan on analytic rooms."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fakes.worlds import RES, room
from vlmexplore.core.config import SimConfig
from vlmexplore.sim.depth import DepthScanner, pinhole_beam_angles
from vlmexplore.sim.geometry import Geometry
from vlmexplore.worlds.world import WALL, World


def expected_range(x: float, y: float, a: float, xmin: float, xmax: float, ymin: float, ymax: float) -> float:
    """Distance from (x, y) inside the box to its boundary along direction a."""
    c, s = math.cos(a), math.sin(a)
    ts = []
    if c > 1e-12:
        ts.append((xmax - x) / c)
    if c < -1e-12:
        ts.append((xmin - x) / c)
    if s > 1e-12:
        ts.append((ymax - y) / s)
    if s < -1e-12:
        ts.append((ymin - y) / s)
    return min(ts)


def test_pinhole_angles_follow_atan_and_are_not_uniform() -> None:
    ang = pinhole_beam_angles(160, math.radians(90))
    assert ang.shape == (160,)
    assert np.all(np.diff(ang) > 0)
    assert ang[-1] < math.radians(45) and ang[-1] == pytest.approx(math.atan((80 - 0.5) / 80.0))
    steps = np.diff(ang)
    assert steps.max() / steps.min() > 1.5  # denser at the edges of the image, as a pinhole


@pytest.mark.parametrize("pose", [(2.0, 1.5, 0.0), (3.3, 2.2, 2.1), (1.1, 3.0, -0.7), (5.0, 0.9, math.pi)])
def test_ranges_match_the_room_walls_beam_by_beam(pose: tuple[float, float, float]) -> None:
    world = room(6.0, 4.0)
    cfg = SimConfig()
    scan = DepthScanner(Geometry.build(world, cfg.robot_radius_m), cfg).cast(*pose)
    x, y, _ = pose
    for a, r in zip(scan.angles, scan.ranges, strict=True):
        exp = expected_range(x, y, a, RES, 6.0 - RES, RES, 4.0 - RES)
        assert abs(r - exp) <= RES, (a, r, exp)


def test_beyond_depth_range_gives_no_return_but_clears() -> None:
    world = room(30.0, 4.0)
    cfg = SimConfig(depth_range_m=10.0)
    sc = DepthScanner(Geometry.build(world, cfg.robot_radius_m), cfg)
    scan = sc.cast(2.0, 2.0, 0.0)  # facing a wall 27.95 m away
    mid = np.argmin(np.abs(scan.angles))
    assert math.isinf(scan.ranges[mid])
    assert scan.miss_idx.size > 0
    # Side beams still hit the long walls within range.
    assert np.isfinite(scan.ranges[0]) and np.isfinite(scan.ranges[-1])


def test_depth_is_clipped_on_z_not_on_euclidean_range() -> None:
    world = room(30.0, 30.0)
    cfg = SimConfig(depth_range_m=5.0)
    sc = DepthScanner(Geometry.build(world, cfg.robot_radius_m), cfg)
    # Facing the +x wall at 4.0 m: every beam's z-depth is 4.0 m < 5 m, side ranges exceed 5 m.
    x = 30.0 - RES - 4.0
    scan = sc.cast(x, 15.0, 0.0)
    assert np.all(np.isfinite(scan.ranges))
    assert scan.ranges.max() > 5.0
    np.testing.assert_allclose(scan.ranges * np.cos(scan.angles), 4.0, atol=RES)


def test_noise_is_reproducible_from_the_seed() -> None:
    world = room(6.0, 4.0)
    cfg = SimConfig(range_noise_std_m=0.03)
    sc = DepthScanner(Geometry.build(world, cfg.robot_radius_m), cfg)
    a = sc.cast(2.0, 2.0, 0.3, np.random.default_rng(7)).ranges
    b = sc.cast(2.0, 2.0, 0.3, np.random.default_rng(7)).ranges
    c = sc.cast(2.0, 2.0, 0.3, np.random.default_rng(8)).ranges
    clean = sc.cast(2.0, 2.0, 0.3, None).ranges
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert 0.01 < np.std(a - clean) < 0.06


def test_one_cell_diagonal_wall_is_opaque() -> None:
    n = 120
    cells = np.zeros((n, n), dtype=np.uint8)
    cells[0, :] = cells[-1, :] = cells[:, 0] = cells[:, -1] = WALL
    idx = np.arange(10, n - 10)
    cells[idx, idx[::-1]] = WALL  # an 8-connected anti-diagonal wall, corners touching
    world = World("diag", cells, RES, (0.0, 0.0, 0.0))
    cfg = SimConfig()
    sc = DepthScanner(Geometry.build(world, cfg.robot_radius_m), cfg)
    scan = sc.cast(1.5, 1.5, math.pi / 4)  # looking straight at the diagonal
    # The wall runs along x + y = 6.0 m; every beam must stop there, not at the far walls.
    proj = np.cos(scan.angles) + np.sin(scan.angles)
    assert np.all(scan.ranges <= (6.0 - 3.0) / proj + RES)  # never beyond the staircase
    assert np.all(scan.ranges >= (6.0 - 2 * RES - 3.0) / proj - RES)
