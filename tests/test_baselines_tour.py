"""tour (FUEL-style): the open ATSP order, cluster splitting, viewpoints, re-planning while driving and
the robot's path lengths on hand-made instances."""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from fakes.robot import ScriptedRobot
from vlmexplore.core.config import TourConfig, make_config
from vlmexplore.core.grid import OccupancyGrid
from vlmexplore.core.ports import NavMonitor, NavResult, Pose
from vlmexplore.methods.tour import (
    Cluster,
    CoarseGrid,
    Tour,
    frontier_clusters,
    sample_viewpoints,
    split_cluster,
    unknown_side,
    visible_mask,
)
from vlmexplore.nav.gridops import blocked_mask, frontier_cells_free_side, known_window, reachable_field
from vlmexplore.nav.planner import unit_lengths, unit_reach
from vlmexplore.nav.tsp import solve_open_tour
from vlmexplore.runner.record import EpisodeRecorder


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


# --------------------------------------------------------------------------- re-planning, lengths


@dataclass
class DrivingRobot(ScriptedRobot):
    """A scripted robot that drives to each goal in straight 5 cm steps, calling the monitor after
    every step, and applies each of ``changes`` (odometer metres, map edit) once it has driven that far."""

    step_m: float = 0.05
    changes: list[tuple[float, Callable[[OccupancyGrid], None]]] = field(default_factory=list)

    def navigate(self, x: float, y: float, yaw: float | None = None, monitor: NavMonitor | None = None) -> NavResult:
        self.calls.append(("navigate", (x, y)))
        start = self.driven_m
        while (d := self._pose.dist(x, y)) > 1e-9:
            step = min(self.step_m, d)
            p = self._pose
            self._pose = Pose(p.x + (x - p.x) * step / d, p.y + (y - p.y) * step / d, p.yaw)
            self.driven_m += step
            self.clock_s += step / self.speed_mps
            for at, edit in list(self.changes):
                if self.driven_m >= at:
                    edit(self.grid)
                    self.changes.remove((at, edit))
            if monitor is not None and monitor():
                return NavResult(False, "cancelled", distance_m=self.driven_m - start)
        if yaw is not None:
            self._turn_to(yaw)
        return NavResult(True, "reached", distance_m=self.driven_m - start)


def corridor_world() -> OccupancyGrid:
    """10 x 6 m at 5 cm: known free for x < 5 m, unknown beyond; one straight frontier at x = 5 m."""
    d = np.full((120, 200), -1, np.int8)
    d[:, :100] = 0
    d[0, :] = d[-1, :] = d[:, 0] = d[:, -1] = 100
    return OccupancyGrid(d, 0.05)


def reveal_columns(c1: int) -> Callable[[OccupancyGrid], None]:
    """The frontier recedes: columns 100 .. c1 - 1 become free."""
    def edit(g: OccupancyGrid) -> None:
        g.data[1:-1, 100:c1] = 0
    return edit


def run_until_second_decision(robot: DrivingRobot, overrides: list[str], tmp_path: Path) -> list[tuple[str, float]]:
    """Run tour until it has made its second decision; each decision's reason and odometer."""
    cfg = make_config("default", overrides=["tour.initial_scan=false", *overrides])
    rec = EpisodeRecorder(out_dir=tmp_path)
    rec.open()
    made: list[tuple[str, float]] = []
    write = rec.decision

    def decision(entry: dict[str, Any]) -> None:
        made.append((str(entry["reason"]), robot.odometer()))
        write(entry)

    rec.decision = decision  # type: ignore[method-assign]
    stop = lambda: "test_done" if len(made) >= 2 or robot.now() > 120 else None  # noqa: E731
    assert Tour(cfg, np.random.default_rng(0)).run(robot, rec, stop) == "test_done"
    rec.close()
    return made


OLD_REPLANS = ["tour.replan_view_cells=0", "tour.replan_min_m=0"]
VIEW_RULE = ["tour.replan_view_cells=10", "tour.replan_view_radius_m=1.0", "tour.view_unknown_side=true"]


def test_old_rule_replans_as_soon_as_the_target_cluster_is_seen(tmp_path: Path) -> None:
    g = corridor_world()
    robot = DrivingRobot(g, start=Pose(0.5, 3.0, 0.0), changes=[(0.3, reveal_columns(112))])
    made = run_until_second_decision(robot, OLD_REPLANS, tmp_path)
    assert made[0][0] == "initial"
    reason, odometer = made[1]
    assert reason == "target_changed" and odometer < 1.0  # at the first check after the change


def test_a_viewpoint_that_still_sees_the_receded_frontier_is_kept(tmp_path: Path) -> None:
    # the frontier recedes by 0.6 m: the target viewpoint still sees it near the old cluster
    g = corridor_world()
    robot = DrivingRobot(g, start=Pose(0.5, 3.0, 0.0), changes=[(0.3, reveal_columns(112))])
    made = run_until_second_decision(robot, VIEW_RULE, tmp_path)
    assert [r for r, _ in made] == ["initial", "arrived"]


def test_a_frontier_that_receded_out_of_reach_of_the_target_replans(tmp_path: Path) -> None:
    # the frontier recedes by 2 m: nothing near the old cluster is left for its viewpoint
    g = corridor_world()
    robot = DrivingRobot(g, start=Pose(0.5, 3.0, 0.0), changes=[(0.3, reveal_columns(140))])
    made = run_until_second_decision(robot, VIEW_RULE, tmp_path)
    reason, odometer = made[1]
    assert reason == "target_changed" and odometer < 1.0


def test_a_blocked_viewpoint_replans_at_once(tmp_path: Path) -> None:
    g = corridor_world()
    robot = DrivingRobot(g, start=Pose(0.5, 3.0, 0.0))
    goal: list[tuple[float, float]] = []

    def block_the_goal(grid: OccupancyGrid) -> None:
        r, c = grid.world_to_cell(*goal[0])
        grid.data[r, c] = 100

    robot.changes.append((0.3, block_the_goal))
    cfg = make_config("default", overrides=["tour.initial_scan=false"])
    first = Tour(cfg, np.random.default_rng(0)).plan(g.copy(), robot.pose())
    vp = first.clusters[first.order[0]].viewpoint
    assert vp is not None
    goal.append(vp)
    made = run_until_second_decision(robot, [*VIEW_RULE, "tour.replan_min_m=50"], tmp_path)
    reason, odometer = made[1]
    assert reason == "target_changed" and odometer < 1.0


@pytest.mark.parametrize("min_m", [1.5, 2.0])
def test_replans_wait_for_the_distance_driven_since_the_last_plan(min_m: float, tmp_path: Path) -> None:
    g = corridor_world()
    robot = DrivingRobot(g, start=Pose(0.5, 3.0, 0.0), changes=[(0.3, reveal_columns(140))])
    made = run_until_second_decision(robot, [*OLD_REPLANS, f"tour.replan_min_m={min_m}"], tmp_path)
    reason, odometer = made[1]
    assert reason == "target_changed"
    assert min_m - 1e-6 <= odometer <= min_m + 0.6  # the first check (every 0.5 m here) past min_m


def test_a_viewpoint_sees_a_frontier_cell_only_through_to_its_unknown_side() -> None:
    # a frontier along row 50 (unknown above it) continues a wall to the left: looking along the
    # wall, a source sees the frontier cells but not the unknown cells behind them
    d = np.zeros((100, 100), np.int8)
    d[51:, 40:61] = -1
    d[51, 10:40] = 100
    g = OccupancyGrid(d, 0.05)
    cells = np.array([[50, c] for c in range(40, 61)])
    assert frontier_cells_free_side(g, 4)[cells[:, 0], cells[:, 1]].all()
    behind = unknown_side(g, cells)
    assert np.array_equal(behind, cells + np.array([2, 0]))  # two cells into the unknown side
    along = (50, 5)
    assert visible_mask(g.occupied, along, cells, 80).all()
    assert not visible_mask(g.occupied, along, behind, 80).any()
    facing = (30, 50)
    assert visible_mask(g.occupied, facing, behind, 80).all()


def test_a_chosen_viewpoint_sees_into_the_unknown_side() -> None:
    d = np.zeros((100, 100), np.int8)
    d[0, :] = d[-1, :] = d[:, 0] = d[:, -1] = 100
    d[51:99, 40:61] = -1  # a room seen only through its open side, row 50
    d[51:99, 39] = d[51:99, 61] = 100
    d[51, 1:40] = 100
    g = OccupancyGrid(d, 0.05)
    p = TourConfig(view_unknown_side=True)
    cl = max(frontier_clusters(g, None, 2.0, 0.4), key=lambda c: len(c.cells))
    assert (cl.cells[:, 0] == 50).all()
    pose = Pose(*g.cell_to_world(30, 50), 0.0)
    _, dist = reachable_field(g, pose, 0.18)
    sample_viewpoints(g, cl, dist, blocked_mask(g, 0.18), p, math.radians(90))
    assert cl.view_rc is not None
    seen = visible_mask(g.occupied, cl.view_rc, unknown_side(g, cl.cells), p.view_range_m / 0.05)
    assert int(seen.sum()) >= min(p.min_visible_cells, len(cl.cells) // 2)


def test_robot_lengths_on_the_coarse_grid_stay_near_the_exact_ones() -> None:
    # a room with a wall across most of it: the lengths go round the wall's end
    d = np.zeros((100, 160), np.int8)
    d[0, :] = d[-1, :] = d[:, 0] = d[:, -1] = 100
    d[1:70, 80:83] = 100
    d[85:99, 120:123] = 100
    g = OccupancyGrid(d, 0.05)
    pose = Pose(*g.cell_to_world(20, 20), 0.0)
    ok, _ = reachable_field(g, pose, 0.18, lengths=False)
    reach = unit_reach(ok, (20, 20), known_window(g))
    targets = [(20, 140), (50, 60), (90, 150), (95, 40), (20, 21)]
    exact = unit_lengths(ok, (20, 20), targets, 0.05, reach, known_window(g))
    got = {}
    cell = TourConfig().path_cell_m
    for cell_m in (0.0, cell):
        cfg = make_config("default", overrides=[f"tour.robot_path_cell_m={cell_m}"])
        tour = Tour(cfg, np.random.default_rng(0))
        coarse = CoarseGrid(ok, targets, 0.05, cfg.tour.path_cell_m, known_window(g))
        got[cell_m] = tour.robot_lengths(ok, (20, 20), targets, 0.05, reach, known_window(g), coarse)
    assert got[0.0] == exact
    for e, c in zip(exact, got[cell], strict=True):
        assert math.isfinite(e) and math.isfinite(c)
        assert abs(c - e) <= 2 * cell * math.sqrt(2) + 1e-9  # within a coarse cell at either end
    assert exact[0] > 0.05 * (140 - 20) + 1.5  # it goes round the wall


def test_a_one_cell_wall_parts_the_coarse_grid_at_the_default_cell_size() -> None:
    # a coarse cell is open when any of its cells is: a wall inflated by the robot radius must
    # still leave a closed coarse cell between the two sides, wherever it falls on the coarse grid
    def parted(wall_col: int, cell_m: float) -> bool:
        d = np.zeros((60, 100), np.int8)
        d[:, wall_col] = 100
        g = OccupancyGrid(d, 0.05)
        ok, _ = reachable_field(g, Pose(*g.cell_to_world(30, 5), 0.0), 0.18, lengths=False)
        coarse = CoarseGrid(ok, [], 0.05, cell_m, None)
        return bool(coarse.lengths((30, 5), [(30, 95)])[0] == math.inf)

    assert all(parted(col, TourConfig().path_cell_m) for col in range(40, 52))
    assert not all(parted(col, 0.3) for col in range(40, 52))  # coarser cells join the two sides
