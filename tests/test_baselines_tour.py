"""tour (FUEL-style): the open ATSP order, cluster splitting and viewpoints on hand-made instances."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from vlmexplore.core.config import TourConfig
from vlmexplore.core.grid import OccupancyGrid
from vlmexplore.core.ports import Pose
from vlmexplore.methods.tour import (
    Cluster,
    frontier_clusters,
    sample_viewpoints,
    split_cluster,
)
from vlmexplore.nav.gridops import blocked_mask, reachable_field
from vlmexplore.nav.tsp import solve_open_tour


def euclid(points: list[tuple[float, float]]) -> np.ndarray:
    p = np.asarray(points, float)
    return np.hypot(p[:, None, 0] - p[None, :, 0], p[:, None, 1] - p[None, :, 1])


@pytest.mark.parametrize("solver", ["elkai", "greedy"])
def test_points_on_a_line_in_order(solver: str) -> None:
    xs = [0.0, 5.0, 1.0, 4.0, 2.0, 3.0, 7.0, 6.0, 9.0, 8.0, 10.0]
    pts = [(x, 0.0) for x in xs]
    order = solve_open_tour(euclid(pts), solver=solver)
    assert order[0] == 0
    assert [xs[i] for i in order] == sorted(xs)


@pytest.mark.parametrize("solver", ["elkai", "greedy"])
def test_square_visits_corners_in_turn(solver: str) -> None:
    # robot at a corner of a 3 x 3 lattice of a square's boundary: the tour walks around it
    ring = [(0, 0), (1, 0), (2, 0), (3, 0), (3, 1), (3, 2), (3, 3), (2, 3), (1, 3), (0, 3), (0, 2), (0, 1)]
    rng = np.random.default_rng(3)
    perm = [0, *rng.permutation(np.arange(1, len(ring))).tolist()]
    pts = [ring[i] for i in perm]
    order = solve_open_tour(euclid(pts), solver=solver)
    visited = [perm[i] for i in order]
    # an open tour around the ring: either direction, each step to a neighbour
    assert visited in (list(range(12)), [0, *range(11, 0, -1)])


def test_open_tour_is_optimal_on_small_asymmetric_instances() -> None:
    rng = np.random.default_rng(1)
    for _ in range(5):
        c = rng.uniform(1, 10, (7, 7))
        order = solve_open_tour(c)
        best = min(sum(c[a, b] for a, b in zip((0, *p), p, strict=False)) for p in itertools.permutations(range(1, 7)))
        got = sum(c[a, b] for a, b in zip(order, order[1:], strict=False))
        assert got == pytest.approx(best)


def test_elkai_and_greedy_agree_on_a_grid_of_points() -> None:
    pts = [(0.0, 0.0)] + [(float(x), float(y)) for x in range(4) for y in range(4) if (x, y) != (0, 0)]
    c = euclid(pts)
    for solver in ("elkai", "greedy"):
        order = solve_open_tour(c, solver=solver)
        assert sorted(order) == list(range(len(pts)))
        length = sum(c[a, b] for a, b in zip(order, order[1:], strict=False))
        assert length == pytest.approx(15.0, abs=0.5)  # a boustrophedon of 16 unit-spaced points


def test_split_large_clusters() -> None:
    cells = np.array([[0, c] for c in range(100)])  # a 5 m line at 0.05 m
    parts = split_cluster(cells, max_radius_cells=20)
    assert len(parts) >= 3
    assert sum(len(p) for p in parts) == 100
    for p in parts:
        m = p.mean(axis=0)
        assert np.max(np.hypot(*(p - m).T)) <= 20


def test_frontier_clusters_and_viewpoint_sees_them() -> None:
    res = 0.05
    d = np.full((100, 100), 100, np.int8)
    d[1:99, 1:99] = 0
    d[1:99, 70:99] = -1  # unknown on the right
    g = OccupancyGrid(d, res)
    clusters = frontier_clusters(g, None, 2.0, 0.4)
    assert len(clusters) >= 2  # a 4.9 m frontier split at ~2 m
    pose = Pose(*g.cell_to_world(50, 30), 0.0)
    _, dist = reachable_field(g, pose, 0.18)
    blocked = blocked_mask(g, 0.18)
    cl: Cluster = clusters[0]
    sample_viewpoints(g, cl, dist, blocked, TourConfig(), math.radians(90))
    assert cl.viewpoint is not None and cl.view_rc is not None
    r, c = cl.view_rc
    assert g.data[r, c] == 0 and not blocked[r, c]
    ring = math.hypot(cl.viewpoint[0] - cl.mean_xy[0], cl.viewpoint[1] - cl.mean_xy[1])
    assert TourConfig().ring_min_m - 0.1 <= ring <= TourConfig().ring_max_m + 0.1
    # it faces the cluster
    bearing = math.atan2(cl.mean_xy[1] - cl.viewpoint[1], cl.mean_xy[0] - cl.viewpoint[0])
    assert abs((cl.yaw - bearing + math.pi) % (2 * math.pi) - math.pi) < math.radians(30)
    assert cl.visible >= 10
