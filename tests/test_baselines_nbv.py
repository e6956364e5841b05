"""nbv (rrt_exploration OpenCV + assigner) rules on hand-made grids."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from fakes.robot import ScriptedRobot, run_recorded
from vlmexplore.core.config import make_config
from vlmexplore.core.grid import OccupancyGrid
from vlmexplore.core.ports import NavResult, Pose
from vlmexplore.methods.nbv import (
    Nbv,
    RrtDetector,
    discount,
    filter_points,
    mean_shift,
    opencv_frontier_points,
    revenues,
    segment_check,
)
from vlmexplore.nav.gridops import unknown_area_at
from vlmexplore.runner.record import EpisodeRecorder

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


# -- the RRT detectors, the kept points and the idle wait ------------------------------------------


def ring() -> OccupancyGrid:
    """A free disc of radius 1.5 m in unknown space: what the initial spin leaves in an open hall."""
    d = np.full((100, 100), -1, np.int8)
    yy, xx = np.mgrid[0:100, 0:100]
    d[(yy - 50) ** 2 + (xx - 50) ** 2 <= 30**2] = 0
    return OccupancyGrid(d, RES)


def test_segment_check_is_obstacle_free_of_the_original() -> None:
    d = np.full((40, 60), -1, np.int8)
    d[:, :30] = 0
    d[10, 0:20] = 100  # a wall across the lower left
    g = OccupancyGrid(d, RES)
    near = np.array([[0.5, 1.0], [0.5, 1.0], [0.5, 0.2], [0.5, 1.0]])
    new = np.array([[1.0, 1.0], [2.5, 1.0], [0.5, 1.0], [-1.0, 1.0]])
    status, end = segment_check(g, near, new)
    assert status.tolist() == [1, -1, 0, 0]  # free; reaches unknown; crosses the wall; leaves the map
    assert end[0].tolist() == [1.0, 1.0]
    assert end[1][0] == pytest.approx(1.5, abs=1e-9) and end[1][1] == pytest.approx(1.0)  # the first unknown step


def test_rrt_detectors_find_what_the_opencv_centroid_misses() -> None:
    g = ring()
    centre = g.cell_to_world(50, 50)
    # the OpenCV detector alone: one centroid at the disc centre, which the filter drops
    assert len(filter_points(g, opencv_frontier_points(g))) == 0
    rng = np.random.default_rng(0)
    bounds = (0.0, 5.0, 0.0, 5.0)
    for det in (RrtDetector(centre, 15.0, local=False), RrtDetector(centre, 1.0, local=True)):
        pts = det.run(g, rng, 300, bounds, centre)
        assert len(pts) > 0
        r = np.hypot(pts[:, 0] - centre[0], pts[:, 1] - centre[1])
        assert np.all((r > 1.4) & (r < 1.65))  # on the disc's edge, the first unknown cell of a segment
        assert len(filter_points(g, pts)) > 0  # and they have unknown around them


def test_local_tree_restarts_at_the_robot_and_global_tree_grows() -> None:
    g = ring()
    centre = g.cell_to_world(50, 50)
    robot = (centre[0] + 0.5, centre[1])
    local = RrtDetector(centre, 1.0, local=True)
    glob = RrtDetector(centre, 15.0, local=False)
    rng = np.random.default_rng(1)
    assert len(local.run(g, rng, 500, (0.0, 5.0, 0.0, 5.0), robot)) > 0
    assert np.allclose(local.nodes[0], robot)  # restarted at the robot after its last detection
    glob.run(g, rng, 500, (0.0, 5.0, 0.0, 5.0), robot)
    assert np.allclose(glob.nodes[0], centre) and len(glob.nodes) > 1  # never reset


def test_rrt_detectors_are_seeded() -> None:
    g = ring()
    centre = g.cell_to_world(50, 50)
    runs = [RrtDetector(centre, 15.0, local=False).run(g, np.random.default_rng(7), 200, (0.0, 5.0, 0.0, 5.0), centre)
            for _ in range(2)]
    assert np.array_equal(runs[0], runs[1])


def run_nbv(tmp_path: Path, overrides: list[str], grid: OccupancyGrid, until: float = 200.0) -> tuple[str, ScriptedRobot, list[dict[str, Any]]]:
    robot = ScriptedRobot(grid, start=Pose(*grid.cell_to_world(50, 50), 0.0))
    cfg = make_config("default", overrides=["loop.scan_turns=0", *overrides])
    rec = EpisodeRecorder(out_dir=tmp_path)
    rec.open()
    stop = lambda: "max_time" if robot.now() > until else None  # noqa: E731
    reason = Nbv(cfg, np.random.default_rng(0)).run(robot, rec, stop)
    rec.close()
    lines = [json.loads(x) for x in (tmp_path / "decisions.jsonl").read_text().splitlines()]
    return reason, robot, lines


def test_nbv_does_not_stop_at_its_first_scan(tmp_path: Path) -> None:
    # OpenCV alone stops at once on the ring: no point passes the filter
    reason, robot, lines = run_nbv(tmp_path / "opencv", ["nbv.rrt_detectors=false"], ring())
    assert reason == "complete" and robot.navigations() == []
    assert any(x.get("event") == "stop" for x in lines)
    # with the RRT detectors beside it (the default), the robot drives to the disc's edge
    reason, robot, lines = run_nbv(tmp_path / "rrt", [], ring())
    assert robot.navigations()
    x, y = robot.navigations()[0]
    c = ring().cell_to_world(50, 50)
    assert np.hypot(x - c[0], y - c[1]) > 1.0


def test_filter_keeps_its_points_between_rounds() -> None:
    g = ring()
    c = g.cell_to_world(50, 50)
    edge = np.array([[c[0] + 1.5, c[1]]])  # a point an earlier round detected on the edge
    for keep, expect in ((True, 1), (False, 0)):
        cfg = make_config("default", overrides=["nbv.rrt_detectors=false", f"nbv.keep_points={str(keep).lower()}"])
        m = Nbv(cfg, np.random.default_rng(0))
        m.points = edge.copy()
        rnd = m._round(g, Pose(c[0], c[1], 0.0), busy=False, now=0.0)
        assert len(rnd.centres) == expect


def test_nbv_idles_before_it_stops(tmp_path: Path) -> None:
    d = np.full((100, 100), 100, np.int8)
    d[1:99, 1:99] = 0  # everything known: nothing to detect
    reason, robot, lines = run_nbv(tmp_path, ["nbv.idle_timeout_s=12"], OccupancyGrid(d, RES))
    assert reason == "complete" and robot.navigations() == []
    assert 12.0 <= robot.now() < 14.0  # the detectors sampled for idle_timeout_s before the stop
    stop = [x for x in lines if x.get("event") == "stop"]
    assert stop and stop[0]["idle_s"] >= 12.0


def test_a_robot_that_makes_no_headway_gives_its_targets_up_and_stops_by_its_own_rule(tmp_path: Path) -> None:
    # the follower never gets anywhere and the reassign rounds keep the same winner: without the
    # progress watch nbv drives to its first target until the runner's stall rule ends it `stuck`
    def run(timeout: float) -> tuple[str, list[dict[str, Any]]]:
        g = ring()
        robot = ScriptedRobot(g, start=Pose(*g.cell_to_world(50, 50), 0.0), stalls=True)
        cfg = make_config("default", overrides=["loop.scan_turns=0", f"nbv.no_progress_timeout_s={timeout}",
                                                "nbv.no_growth_stop_s=0"])
        return run_recorded(Nbv(cfg, np.random.default_rng(0)), robot, tmp_path / f"t{timeout:g}", 2000.0)

    assert run(0)[0] == "stuck"
    reason, lines = run(60)
    assert reason == "complete"  # recorded as no_frontiers
    given_up = [x for x in lines if x.get("event") == "blacklist" and x["reason"] == "no_progress"]
    stops = [x for x in lines if x.get("event") == "stop"]
    assert given_up and stops and stops[0]["given_up"] == len(given_up)


class TurnedRound(ScriptedRobot):
    """A follower that heads for each goal at ``speed_mps`` but is turned back to its start
    whenever it comes within 0.7 m of it: it nears goal after goal and reaches none."""

    def navigate(self, x: float, y: float, yaw: float | None = None, monitor: Any = None) -> Any:
        self.calls.append(("navigate", (x, y)))
        while monitor is None or not monitor():
            self.clock_s += self.stall_step_s
            d = self._pose.dist(x, y)
            if d < 0.7:
                self._pose = self.start
                continue
            step = min(d, self.speed_mps * self.stall_step_s)
            self._pose = Pose(self._pose.x + (x - self._pose.x) * step / d, self._pose.y + (y - self._pose.y) * step / d, 0.0)
            self.driven_m += step
        return NavResult(False, "cancelled")


def test_a_robot_that_nears_goal_after_goal_without_the_map_growing_stops_by_its_own_rule(tmp_path: Path) -> None:
    # nearing a goal is progress for the progress watch, and the detectors keep offering new
    # points along the ring: without the map-growth deadline the robot drives on until the
    # runner's stall rule ends it `stuck`, although its own map says it learns nothing
    def run(stale: float) -> tuple[str, TurnedRound, list[dict[str, Any]]]:
        g = ring()
        robot = TurnedRound(g, start=Pose(*g.cell_to_world(50, 50), 0.0))
        cfg = make_config("default", overrides=["loop.scan_turns=0", f"nbv.no_growth_stop_s={stale}"])
        # the stop rule answers `stuck` after limits.stall_s (900 s) without the map growing
        reason, lines = run_recorded(Nbv(cfg, np.random.default_rng(0)), robot, tmp_path / f"s{stale:g}", 900.0)
        return reason, robot, lines

    assert run(0)[0] == "stuck"
    reason, robot, lines = run(600)
    assert reason == "complete"  # recorded as no_frontiers
    stops = [x for x in lines if x.get("event") == "stop"]
    assert stops and stops[0]["reason"] == "the map did not grow for 600 s" and stops[0]["stale_s"] >= 600.0
    assert 600.0 <= robot.now() < 620.0 and robot.driven_m > 100.0


def test_the_detector_image_is_getfrontiers() -> None:
    from vlmexplore.methods.nbv import grid_to_image

    d = np.random.default_rng(1).choice(np.array([-1, 0, 100, 50], np.int8), size=(40, 30))
    img = grid_to_image(OccupancyGrid(d, RES))
    assert img.dtype == np.uint8 and img.shape == d.shape
    assert (img == np.where(d == 100, 0, np.where(d == 0, 255, 205))).all()
