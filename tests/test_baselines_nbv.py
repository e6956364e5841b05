"""nbv (rrt_exploration OpenCV + assigner) rules on hand-made grids."""

from __future__ import annotations

import numpy as np
import pytest

from vlmexplore.core.grid import OccupancyGrid
from vlmexplore.methods.nbv import discount, filter_points, mean_shift, opencv_frontier_points, revenues
from vlmexplore.nav.gridops import unknown_area_at

RES = 0.05


def test_opencv_detector_points_on_free_unknown_edge_away_from_walls() -> None:
    d = np.full((60, 60), 100, np.int8)
    d[1:59, 1:59] = 0
    d[1:59, 40:59] = -1  # unknown on the right part
    g = OccupancyGrid(d, RES)
    pts = opencv_frontier_points(g)
    assert len(pts) >= 1
    cols = (pts[:, 0] - g.origin[0]) / RES
    rows = (pts[:, 1] - g.origin[1]) / RES
    # on the free/unknown edge (column 40), not on the obstacle edges
    assert np.all(np.abs(cols - 40) <= 2)
    assert np.all((rows > 3) & (rows < 57))


def test_opencv_detector_no_frontier_when_all_known() -> None:
    d = np.full((30, 30), 100, np.int8)
    d[1:29, 1:29] = 0
    assert len(opencv_frontier_points(OccupancyGrid(d, RES))) == 0


def test_mean_shift_merges_within_bandwidth() -> None:
    rng = np.random.default_rng(0)
    a = rng.normal((0.0, 0.0), 0.03, (20, 2))
    b = rng.normal((2.0, 0.0), 0.03, (10, 2))
    centres = mean_shift(np.vstack([a, b]), 0.3)
    assert len(centres) == 2
    assert np.allclose(sorted(centres[:, 0]), [0.0, 2.0], atol=0.05)


def test_filter_drops_points_without_gain() -> None:
    d = np.zeros((60, 60), np.int8)
    d[:, 50:] = -1
    g = OccupancyGrid(d, RES)
    pts = np.array([[2.5, 1.5], [0.5, 1.5]])  # at the unknown edge; deep in known free space
    kept = filter_points(g, pts, bandwidth=0.3, info_radius=1.0, min_gain_m2=0.2)
    assert len(kept) == 1 and kept[0, 0] == pytest.approx(2.5)


def test_information_gain_is_unknown_area() -> None:
    d = np.zeros((100, 100), np.int8)
    d[:, 50:] = -1
    g = OccupancyGrid(d, RES)
    ig = unknown_area_at(g, np.array([[2.5, 2.5]]), 1.0)[0]
    assert ig == pytest.approx(np.pi / 2, rel=0.08)  # half a disc of radius 1 m


def test_hysteresis_changes_the_choice() -> None:
    robot = (0.0, 0.0)
    centres = np.array([[2.5, 0.0], [6.0, 0.0]])  # within / beyond hysteresis_radius 3 m
    gains = np.array([1.0, 1.5])
    with_h = revenues(robot, centres, gains, info_multiplier=3.0, hysteresis_radius=3.0, hysteresis_gain=2.0)
    # near: 3*1*2 - 2.5 = 3.5 ; far: 3*1.5 - 6 = -1.5
    assert with_h.tolist() == pytest.approx([3.5, -1.5])
    assert int(np.argmax(with_h)) == 0
    # move the far one closer but outside the radius: without the boost the far one wins
    centres2 = np.array([[2.9, 0.0], [3.2, 0.0]])
    gains2 = np.array([1.0, 1.6])
    assert int(np.argmax(revenues(robot, centres2, gains2, hysteresis_gain=1.0))) == 1
    assert int(np.argmax(revenues(robot, centres2, gains2, hysteresis_gain=2.0))) == 0


def test_busy_robot_boosts_points_near_its_assigned_goal() -> None:
    robot = (0.0, 0.0)
    centres = np.array([[5.0, 0.0], [0.0, 5.0]])
    gains = np.array([1.0, 1.0])
    r = revenues(robot, centres, gains, assigned=(5.2, 0.0), raw_gains=np.array([1.5, 1.0]))
    assert r[0] == pytest.approx(3.0 * 1.5 * 2.0 - 5.0)
    assert r[1] == pytest.approx(3.0 * 1.0 - 5.0)


def test_discount_removes_shared_unknown() -> None:
    d = np.full((100, 100), -1, np.int8)
    g = OccupancyGrid(d, RES)
    centres = np.array([[2.5, 2.5], [4.9, 4.9]])
    gains = unknown_area_at(g, centres, 1.0)
    out = discount(g, (2.5, 2.5), centres, gains, 1.0)
    assert out[0] == pytest.approx(0.0, abs=1e-9)
    assert out[1] == pytest.approx(gains[1])


def test_curved_frontier_centroid_falls_off_and_snap_puts_it_back() -> None:
    # free disc of radius 1.5 m in unknown space: one circular frontier contour
    d = np.full((100, 100), -1, np.int8)
    yy, xx = np.mgrid[0:100, 0:100]
    d[(yy - 50) ** 2 + (xx - 50) ** 2 <= 30**2] = 0
    g = OccupancyGrid(d, RES)
    plain = opencv_frontier_points(g)
    snapped = opencv_frontier_points(g, snap=True)
    gain_plain = unknown_area_at(g, plain, 0.5)
    gain_snap = unknown_area_at(g, snapped, 0.5)
    # the original's moment centroid sits near the disc centre: no unknown around it, the filter drops it
    assert np.all(gain_plain < 0.2)
    assert np.all(gain_snap >= 0.2)
