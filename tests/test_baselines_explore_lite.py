"""explore_lite's distinctive rules on hand-made grids."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from fakes.robot import ScriptedRobot, run_recorded
from vlmexplore.core.config import ExploreLiteConfig, make_config
from vlmexplore.core.grid import OccupancyGrid
from vlmexplore.core.ports import Pose
from vlmexplore.methods.explore_lite import (
    ExploreLite,
    aim_point,
    on_blacklist,
    search_frontiers,
)
from vlmexplore.nav.costmap import Costmap
from vlmexplore.nav.gridops import reachable_goal, traversable
from vlmexplore.nav.planner import Planner, plannable_field
from vlmexplore.runner.record import EpisodeRecorder

RES = 0.05


def grid(data: np.ndarray) -> OccupancyGrid:
    return OccupancyGrid(data.astype(np.int8), RES)


def open_room_with_unknown_right() -> OccupancyGrid:
    """Free on the left (cols < 20), unknown on the right."""
    d = np.full((40, 40), -1, np.int8)
    d[:, :20] = 0
    return grid(d)


def test_frontier_cells_are_unknown_side() -> None:
    g = open_room_with_unknown_right()
    fr = search_frontiers(g, g.cell_to_world(20, 5), min_frontier_size=0.5, clearance_m=0.0, centroid_quirk=False)
    assert len(fr) == 1
    f = fr[0]
    cols = np.floor((f.points[:, 0] - g.origin[0]) / RES).astype(int)
    rows = np.floor((f.points[:, 1] - g.origin[1]) / RES).astype(int)
    # every frontier cell is UNKNOWN (the paper marks the free side instead)
    assert np.all(g.data[rows, cols] == -1)
    assert set(cols.tolist()) == {20}
    assert f.size == 40


def test_min_frontier_size_in_metres() -> None:
    d = np.full((40, 40), 100, np.int8)
    d[5:35, 5:35] = 0
    d[10:20, 34] = -1  # a 10-cell (0.5 m) gap of unknown in the right wall
    g = grid(d)
    start = g.cell_to_world(20, 20)
    assert search_frontiers(g, start, min_frontier_size=0.75, clearance_m=0.0) == []
    assert len(search_frontiers(g, start, min_frontier_size=0.5, clearance_m=0.0)) == 1


def test_unreachable_frontier_not_found() -> None:
    d = np.full((40, 60), 0, np.int8)
    d[:, 30] = 100  # a full wall
    d[:, 50:] = -1  # unknown only behind the wall
    g = grid(d)
    assert search_frontiers(g, g.cell_to_world(20, 5), min_frontier_size=0.1, clearance_m=0.0) == []
    assert len(search_frontiers(g, g.cell_to_world(20, 40), min_frontier_size=0.1, clearance_m=0.0)) == 1


def two_frontiers() -> tuple[OccupancyGrid, tuple[float, float]]:
    """A big frontier far away (60 cells, ~9 m) and a small one near (16 cells, ~2 m)."""
    d = np.full((80, 200), 100, np.int8)
    d[1:79, 1:199] = 0
    g = grid(d)
    robot = g.cell_to_world(40, 20)
    d[10:70, 199] = -1  # big, ~8.9 m east
    d[0, 14:30] = -1  # small, ~2 m south, in the boundary row
    return grid(d), robot


@pytest.mark.parametrize(
    ("potential", "quirk", "expect_big"),
    [(3.0, True, True), (3.0, False, False), (1e-3, True, True), (1.0, False, False)],
)
def test_cost_order(potential: float, quirk: bool, expect_big: bool) -> None:
    g, robot = two_frontiers()
    fr = search_frontiers(g, robot, potential_scale=potential, gain_scale=1.0, min_frontier_size=0.5,
                          clearance_m=0.0, double_resolution_quirk=quirk, centroid_quirk=False)
    assert len(fr) == 2
    assert [f.cost for f in fr] == sorted(f.cost for f in fr)
    big = max(fr, key=lambda f: f.size)
    assert (fr[0] is big) == expect_big
    # the cost formula itself
    f = fr[0]
    dist_term = f.min_distance * RES if quirk else f.min_distance
    assert f.cost == pytest.approx(potential * dist_term - f.size * RES)


def test_centroid_quirk_pulls_toward_frame_origin() -> None:
    g = open_room_with_unknown_right()
    robot = g.cell_to_world(20, 5)
    plain = search_frontiers(g, robot, min_frontier_size=0.5, clearance_m=0.0, centroid_quirk=False)[0]
    quirky = search_frontiers(g, robot, min_frontier_size=0.5, clearance_m=0.0, centroid_quirk=True,
                              frame_origin=robot)[0]
    # sum of size-1 cells over size: the centroid moves toward the frame origin (the robot start)
    assert np.hypot(quirky.centroid[0] - robot[0], quirky.centroid[1] - robot[1]) < np.hypot(
        plain.centroid[0] - robot[0], plain.centroid[1] - robot[1])


def test_inscribed_clearance_hides_frontier_next_to_wall() -> None:
    d = np.full((40, 40), 100, np.int8)
    d[5:35, 5:35] = 0
    d[5:35, 30:35] = -1
    d[20, 5:30] = 100  # a wall touching the unknown band
    g = grid(d)
    start = g.cell_to_world(10, 10)
    wide = search_frontiers(g, start, min_frontier_size=0.1, clearance_m=0.0)
    narrow = search_frontiers(g, start, min_frontier_size=0.1, clearance_m=0.18)
    assert sum(f.size for f in narrow) < sum(f.size for f in wide)


def test_blacklist_box_is_axis_aligned_five_cells() -> None:
    tol = ExploreLiteConfig().blacklist_tolerance_cells * RES
    bl = [(1.0, 1.0)]
    assert on_blacklist((1.0 + 0.24, 1.0 - 0.24), bl, tol)  # inside the box, 0.34 m away
    assert not on_blacklist((1.0 + 0.26, 1.0), bl, tol)  # just outside in x
    assert not on_blacklist((1.0, 1.0 + 0.25), bl, tol)  # |dy| == 5 cells is not < 5 cells


def test_parameters_from_config() -> None:
    cfg = make_config("default", overrides=["explore_lite.potential_scale=2.5"])
    m = ExploreLite(cfg, np.random.default_rng(0))
    assert m.p.potential_scale == 2.5
    cfg = make_config("default", overrides=["explore_lite={gain_scale: 0.5}"])
    assert ExploreLite(cfg, np.random.default_rng(0)).p.gain_scale == 0.5
    assert m.p.planner_frequency == pytest.approx(0.33)
    from vlmexplore.core.errors import UserError

    with pytest.raises(UserError):
        ExploreLite(make_config("default", overrides=["explore_lite={no_such: 1}"]), np.random.default_rng(0))


# -- defects fixed: each on a hand-made grid ------------------------------------------------------


def room_with_door(door_cells: int = 16) -> tuple[OccupancyGrid, tuple[float, float]]:
    """A known room (cols 1-38) whose right wall has a doorway of ``door_cells`` cells onto unknown."""
    d = np.full((60, 80), -1, np.int8)
    d[0:60, 0:40] = 100
    d[1:59, 1:39] = 0
    mid = 30
    d[mid - door_cells // 2 : mid + door_cells // 2, 39] = 0  # the door opening is free ...
    return grid(d), grid(d).cell_to_world(mid, 10)  # ... and the unknown room lies beyond it


def test_defaults_search_the_slam_map_so_a_doorway_frontier_counts() -> None:
    # explore.launch (min_frontier_size 0.75) reads the SLAM map; with the robot's inscribed radius
    # taken off every obstacle, a 0.8 m doorway leaves a 0.45 m frontier that the size filter drops
    g, robot = room_with_door(16)
    cfg = ExploreLiteConfig()
    assert cfg.inscribed_clearance is False
    on_map = search_frontiers(g, robot, min_frontier_size=cfg.min_frontier_size, clearance_m=0.0)
    assert len(on_map) == 1 and on_map[0].size * RES >= 0.75
    assert search_frontiers(g, robot, min_frontier_size=cfg.min_frontier_size, clearance_m=0.18) == []


def ring_map() -> tuple[OccupancyGrid, tuple[float, float]]:
    """What the initial spin leaves in an open hall: a free disc around the robot in unknown space."""
    d = np.full((100, 100), -1, np.int8)
    yy, xx = np.mgrid[0:100, 0:100]
    d[(yy - 50) ** 2 + (xx - 50) ** 2 <= 30**2] = 0
    g = grid(d)
    return g, g.cell_to_world(50, 50)


def test_centroid_of_a_ring_frontier_is_moved_onto_the_frontier() -> None:
    g, robot = ring_map()
    fr = search_frontiers(g, robot, min_frontier_size=0.75, clearance_m=0.0, centroid_quirk=False)
    assert len(fr) == 1
    f = fr[0]
    # the original's goal, the centroid, is where the robot already stands
    assert np.hypot(f.centroid[0] - robot[0], f.centroid[1] - robot[1]) < 0.1
    aim = aim_point(g, f)
    r, c = g.world_to_cell(*aim)
    assert g.data[r, c] == -1  # a frontier cell
    assert np.hypot(aim[0] - robot[0], aim[1] - robot[1]) > 1.4


def test_a_centroid_on_its_frontier_is_kept() -> None:
    g = open_room_with_unknown_right()
    f = search_frontiers(g, g.cell_to_world(20, 5), min_frontier_size=0.5, clearance_m=0.0, centroid_quirk=False)[0]
    assert aim_point(g, f) == f.centroid


@pytest.mark.parametrize("zone_cost", ["10", "1e9"])
def test_goals_come_from_the_planners_own_costmap(zone_cost: str) -> None:
    # a 0.45 m gap: wide enough for the robot's 0.18 m radius; a planner that kept 0.23 m as
    # lethal (nav.inflation_cost 1e9) would not pass it, one that only prices the margin does
    d = np.zeros((60, 100), np.int8)
    d[:, 50:52] = 100
    d[26:35, 50:52] = 0
    g = grid(d)
    cfg = make_config("default", overrides=[f"nav.inflation_cost={zone_cost}"])
    pose = Pose(*g.cell_to_world(30, 20), 0.0)
    thin = traversable(g, cfg.sim.robot_radius_m)
    assert thin[30, 51]  # the robot's own radius passes
    field = plannable_field(g, pose, cfg)
    passes = zone_cost == "10"
    assert np.isfinite(field[30, 20]) and bool(np.isfinite(field[30, 80])) is passes
    goal = reachable_goal(g, field, g.cell_to_world(30, 80))
    assert goal is not None and (goal[0] > g.cell_to_world(30, 52)[0]) is passes
    cm = Costmap.for_nav(g, cfg.sim.robot_radius_m, cfg.nav)
    assert Planner(cm).plan((pose.x, pose.y), cm.nearest_traversable(*goal, 0.1)) is not None  # the planner agrees


def test_stall_report_says_why_an_episode_ended_stuck(tmp_path: Path) -> None:
    # two frontiers in an open room; the scripted robot never reveals anything, and the runner's
    # stall rule fires after a while: the episode ends `stuck` with a `stuck` event saying why
    d = np.full((80, 200), 100, np.int8)
    d[1:79, 1:199] = 0
    d[10:70, 199] = -1
    d[0, 14:50] = -1
    g = grid(d)
    robot = ScriptedRobot(g, start=Pose(*g.cell_to_world(40, 20), 0.0))
    cfg = make_config("default", overrides=["loop.scan_turns=0"])
    rec = EpisodeRecorder(out_dir=tmp_path)
    rec.open()
    stop = lambda: "stuck" if robot.now() > 20.0 else None  # noqa: E731
    assert ExploreLite(cfg, np.random.default_rng(0)).run(robot, rec, stop) == "stuck"
    rec.close()
    lines = [json.loads(x) for x in (tmp_path / "decisions.jsonl").read_text().splitlines()]
    stuck = [x for x in lines if x.get("event") == "stuck"]
    assert len(stuck) == 1 and stuck[0]["method"] == "explore_lite"
    assert "progress timeout" in stuck[0]["reason"] or "goal" in stuck[0]["reason"]


def test_the_aim_is_kept_while_the_centroid_drifts() -> None:
    # on a ring every frontier cell is about as near the centroid: without the previous aim a drift
    # of a few centimetres could swap the aim to the far side and turn the robot round
    g, robot = ring_map()
    f = search_frontiers(g, robot, min_frontier_size=0.75, clearance_m=0.0, centroid_quirk=False)[0]
    first = aim_point(g, f)
    opposite = (2 * robot[0] - first[0], 2 * robot[1] - first[1])
    kept = aim_point(g, f, previous=opposite, keep_m=0.25)
    assert np.hypot(kept[0] - opposite[0], kept[1] - opposite[1]) <= 0.25
    assert np.hypot(kept[0] - first[0], kept[1] - first[1]) > 2.5
    # a previous aim far from every cell of this frontier is ignored
    assert aim_point(g, f, previous=robot, keep_m=0.25) == first


class FlickeringMap(ScriptedRobot):
    """A robot that makes no headway on a map whose frontier moves by a cell every second, as a
    SLAM map's edge does: the best frontier's centroid moves between one plan and the next."""

    def occupancy(self) -> OccupancyGrid:
        g = self.grid.copy()
        g.data[0:20, 20] = 0 if int(self.clock_s) % 2 else -1
        return g


def test_a_goal_that_moves_a_little_at_every_plan_is_given_up(tmp_path: Path) -> None:
    # explore.cpp's progress timeout restarts whenever the goal moves by a centimetre, so without
    # the progress watch (and its map-growth deadline) the robot pursues it until the runner's
    # stall rule ends the episode
    def run(timeout: float, stale: float = 0.0) -> tuple[str, list[dict[str, object]]]:
        g = open_room_with_unknown_right()
        robot = FlickeringMap(g, start=Pose(*g.cell_to_world(20, 5), 0.0), stalls=True)
        cfg = make_config("default", overrides=["loop.scan_turns=0", f"explore_lite.no_progress_timeout_s={timeout}",
                                                f"explore_lite.no_growth_stop_s={stale}"])
        return run_recorded(ExploreLite(cfg, np.random.default_rng(0)), robot, tmp_path / f"t{timeout:g}_{stale:g}", 900.0)

    reason, lines = run(0)
    assert reason == "stuck" and not any(x.get("reason") == "progress_timeout" for x in lines)
    reason, lines = run(60)
    assert reason == "complete"  # recorded as no_frontiers
    assert any(x.get("event") == "blacklist" and x["reason"] == "no_progress" for x in lines)
    # the map-growth deadline alone also ends it by the method's own rule, after 600 s
    reason, lines = run(0, 600)
    stops = [x for x in lines if x.get("event") == "stop"]
    assert reason == "complete" and stops and stops[0]["reason"] == "the map did not grow for 600 s"


@pytest.mark.parametrize("retries", [0, 2])
def test_goals_blacklisted_by_the_timeout_get_another_chance_once_the_map_grew(tmp_path: Path, retries: int) -> None:
    cfg = make_config("default", overrides=[f"explore_lite.timeout_retries={retries}"])
    el = ExploreLite(cfg, np.random.default_rng(0))
    rec = EpisodeRecorder(out_dir=tmp_path)
    rec.open()
    el._add_blacklist(rec, (1.0, 1.0), "progress_timeout")
    el._add_blacklist(rec, (2.0, 2.0), "aborted:no_path")
    g = open_room_with_unknown_right()
    retried = el._retry_timeouts(rec, g)
    if retries == 0:
        rec.close()
        assert not retried and el.blacklist == [(1.0, 1.0), (2.0, 2.0)]  # the original: the episode ends
        return
    assert retried
    assert el.blacklist == [(2.0, 2.0)]  # a failed drive stays blacklisted
    el._add_blacklist(rec, (1.0, 1.0), "progress_timeout")
    assert not el._retry_timeouts(rec, g)  # the map has not grown since: no second chance
    grown = OccupancyGrid(g.data.copy(), g.resolution, g.origin)
    grown.data[grown.data == -1] = 0
    assert el._retry_timeouts(rec, grown) and el.retries_left == 0
    el._add_blacklist(rec, (1.0, 1.0), "progress_timeout")
    more = OccupancyGrid(np.zeros((grown.data.shape[0] + 2, grown.data.shape[1]), np.int8), g.resolution, g.origin)
    assert not el._retry_timeouts(rec, more)  # all retries spent
    rec.close()
