"""``explore_lite`` (hrnr/m-explore): greedy frontier exploration, the paper's "Greedy" baseline.

Follows ``explore/src/frontier_search.cpp`` and ``explore/src/explore.cpp`` (ROS 1, with the
values of its shipped ``explore.launch``); docs/baselines.md lists each rule and each departure.

Frontier search (:func:`search_frontiers`):
- FREE cells are the free cells of the robot's map: explore.launch reads the SLAM map
  (``costmap_topic: map``). With ``inscribed_clearance`` the cells within the robot's inscribed
  radius of an obstacle are neither FREE nor NO_INFORMATION, as on a move_base costmap
  (explore_costmap.launch);
- BFS from the robot cell (or the nearest FREE cell when it is not FREE) over 4-neighbours with the
  "descending" rule; from a FREE start that is the 4-connected FREE component;
- a frontier cell is an UNKNOWN cell with a 4-neighbour FREE cell (the unknown side of the
  boundary, unlike the paper's free side); frontiers grow over 8-neighbours;
- ``size`` counts cells, ``min_distance`` is Euclidean from the robot cell, the centroid is the
  mean point; kept when ``size * resolution >= min_frontier_size``;
- ``cost = potential_scale * min_distance * res - gain_scale * size * res``, ascending.

Two code quirks are kept by default and can be switched off: the doubled resolution factor
(``min_distance`` is metres already) and the centroid that divides the sum of all cells but the
first by the full size (pulling it toward the map frame's origin, which in a SLAM run is where the
robot started).

Orchestration (:class:`ExploreLite`): ``makePlan`` at ``planner_frequency`` through the navigate
monitor (a new best goal cancels the current one and is sent), the goal is the best
non-blacklisted centroid, the ±5-cell blacklist box, the progress timeout, ABORTED -> blacklist,
and the stop when no frontier is left or all are blacklisted.

Departures, named options: a progress watch (``no_progress_timeout_s``,
:class:`~vlmexplore.methods.base.ProgressWatch`) blacklists the goals pursued for that long while
the map did not grow and the robot came no nearer to any of them: explore.cpp's progress timeout
restarts whenever the goal changes, so a robot that swaps between two frontiers, each turning it
round before it gets there, never blacklists either; and when the map has not grown for
``no_growth_stop_s`` however the robot drove, it stops (its goals given up); when every frontier
is blacklisted, the goals only the progress timeout blacklisted get another chance
(``timeout_retries``, once the map has grown since the last retry). The robot is sent to the frontier cell nearest the centroid when the
centroid is off its frontier (:func:`aim_point`), and to the known free cell nearest that point
which the planner can reach (:func:`~vlmexplore.nav.planner.plannable_field`). When the runner's
stall rule ends an episode, a ``stuck`` event says what the method was doing
(:class:`~vlmexplore.methods.base.StallReport`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from vlmexplore.core.config import Config
from vlmexplore.core.grid import OccupancyGrid
from vlmexplore.core.ports import Frontier, NavResult, Pose, Robot
from vlmexplore.methods.base import PeriodicReplan, ProgressWatch, StallReport, initial_spin, record_blacklist
from vlmexplore.nav.gridops import inflate, nearest_true, reachable_goal
from vlmexplore.nav.planner import plannable_field
from vlmexplore.runner.events import BaselineDecision, Stopped
from vlmexplore.runner.record import EpisodeRecorder, StopCheck
from vlmexplore.runner.terminations import COMPLETE, STUCK

_SAME_GOAL_M = 0.01  # explore.cpp operator== on points


@dataclass
class LiteFrontier:
    """One explore_lite frontier (frontier_exploration::Frontier)."""

    size: int
    min_distance: float  # metres, Euclidean from the robot cell to the nearest frontier cell
    centroid: tuple[float, float]
    middle: tuple[float, float]
    initial: tuple[float, float]
    points: np.ndarray = field(repr=False)  # (N, 2) world xy of the cells
    cost: float = 0.0


_K4 = np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], np.uint8)


def search_frontiers(
    grid: OccupancyGrid,
    robot_xy: tuple[float, float],
    *,
    potential_scale: float = 3.0,
    gain_scale: float = 1.0,
    min_frontier_size: float = 0.75,
    clearance_m: float = 0.0,
    double_resolution_quirk: bool = True,
    centroid_quirk: bool = True,
    frame_origin: tuple[float, float] = (0.0, 0.0),
) -> list[LiteFrontier]:
    """``FrontierSearch::searchFrom`` on ``grid``: the frontiers reachable from ``robot_xy``, cheapest first."""
    res = grid.resolution
    near_obstacle = inflate(grid.occupied, clearance_m / res) if clearance_m > 0 else grid.occupied
    free = grid.free & ~near_obstacle
    unknown = grid.unknown & ~near_obstacle
    if not free.any():
        return []
    r, c = grid.world_to_cell(*robot_xy)
    if not grid.in_bounds(r, c):
        return []  # "Robot out of costmap bounds"
    pos = (r, c)
    start = pos if free[r, c] else nearest_true(free, (float(r), float(c)))
    if start is None:
        return []
    _, comp = cv2.connectedComponents(free.astype(np.uint8), connectivity=4)
    reach = comp == comp[start]
    # frontier cells: unknown with a 4-neighbour FREE cell (any FREE cell, as isNewFrontierCell)
    fcell = unknown & cv2.dilate(free.astype(np.uint8), _K4, borderType=cv2.BORDER_CONSTANT, borderValue=0).astype(bool)
    contact = fcell & cv2.dilate(reach.astype(np.uint8), _K4, borderType=cv2.BORDER_CONSTANT, borderValue=0).astype(bool)
    if not contact.any():
        return []
    n, lab = cv2.connectedComponents(fcell.astype(np.uint8), connectivity=8)
    ref = grid.cell_to_world(*pos)
    out: list[LiteFrontier] = []
    # every label's cells in row-major order (as np.argwhere(lab == k)), grouped once
    fr, fc = np.nonzero(lab)
    order = np.argsort(lab[fr, fc], kind="stable")
    by_label = np.stack([fr[order], fc[order]], axis=1)
    bounds = np.searchsorted(lab[fr, fc][order], np.arange(n + 1))
    for k in np.unique(lab[contact]):
        if k == 0:
            continue
        cells = by_label[bounds[k] : bounds[k + 1]]
        size = len(cells)
        if size * res < min_frontier_size:
            continue
        xy = grid.cells_to_world(cells)
        # the initial cell: the BFS reaches this frontier first through its contact cell nearest the start
        cmask = contact[cells[:, 0], cells[:, 1]]
        cidx = np.flatnonzero(cmask)
        d_start = (cells[cidx, 0] - start[0]) ** 2 + (cells[cidx, 1] - start[1]) ** 2
        i0 = int(cidx[int(np.argmin(d_start))])
        rest = np.ones(size, bool)
        rest[i0] = False
        if centroid_quirk:
            ox, oy = frame_origin
            s = (xy[rest] - np.array([ox, oy])).sum(axis=0) / size
            centroid = (float(ox + s[0]), float(oy + s[1]))
        else:
            m = xy.mean(axis=0)
            centroid = (float(m[0]), float(m[1]))
        if rest.any():
            d = np.hypot(xy[rest, 0] - ref[0], xy[rest, 1] - ref[1])
            j = int(np.argmin(d))
            min_distance = float(d[j])
            middle = (float(xy[rest][j, 0]), float(xy[rest][j, 1]))
        else:
            min_distance = math.inf
            middle = (float(xy[i0, 0]), float(xy[i0, 1]))
        dist_term = min_distance * res if double_resolution_quirk else min_distance
        cost = potential_scale * dist_term - gain_scale * size * res
        out.append(
            LiteFrontier(
                size=size,
                min_distance=min_distance,
                centroid=centroid,
                middle=middle,
                initial=(float(xy[i0, 0]), float(xy[i0, 1])),
                points=xy,
                cost=float(cost),
            )
        )
    out.sort(key=lambda f: f.cost)
    return out


def on_blacklist(point: tuple[float, float], blacklist: list[tuple[float, float]], tolerance_m: float) -> bool:
    """``Explore::goalOnBlacklist``: |dx| and |dy| both below the tolerance (an axis-aligned box)."""
    return any(abs(point[0] - b[0]) < tolerance_m and abs(point[1] - b[1]) < tolerance_m for b in blacklist)


def aim_point(grid: OccupancyGrid, f: LiteFrontier, previous: tuple[float, float] | None = None,
              keep_m: float = 0.25) -> tuple[float, float]:
    """Where to send the robot for frontier ``f``: its centroid when the centroid is one of its
    cells, else the frontier cell nearest the centroid.

    The centroid of a curved frontier lies off it: in known free space on the concave side (the
    ring the initial spin leaves around the robot puts it at the robot itself), or behind an
    obstacle. A robot sent there sees nothing new, and explore_lite blacklists the frontier after
    its progress timeout; the frontier cell nearest the centroid is where the frontier is.

    ``previous`` (the point the robot is being sent to) is kept, as the frontier cell nearest it,
    while the frontier still has a cell within ``keep_m`` of it: a centroid that moves by a few
    centimetres as the map grows would otherwise swap between two cells about as near it, on
    opposite sides of a curved frontier, and turn the robot round at every planner tick."""
    r, c = grid.world_to_cell(*f.centroid)
    cells = np.floor((f.points - np.array(grid.origin[:2])) / grid.resolution).astype(np.int64)
    if np.any((cells[:, 1] == r) & (cells[:, 0] == c)):
        return f.centroid
    if previous is not None:
        d2 = (f.points[:, 0] - previous[0]) ** 2 + (f.points[:, 1] - previous[1]) ** 2
        j = int(np.argmin(d2))
        if d2[j] <= keep_m * keep_m:
            return float(f.points[j, 0]), float(f.points[j, 1])
    d2 = (f.points[:, 0] - f.centroid[0]) ** 2 + (f.points[:, 1] - f.centroid[1]) ** 2
    j = int(np.argmin(d2))
    return float(f.points[j, 0]), float(f.points[j, 1])


@dataclass
class _Plan:
    kind: str  # "done", "same", "new"
    target: tuple[float, float] | None = None
    frontier: LiteFrontier | None = None
    frontiers: list[LiteFrontier] = field(default_factory=list)
    index: int = -1
    stale: bool = False  # "done" because the map has not grown for no_growth_stop_s


class ExploreLite:
    """The explore_lite node driving a :class:`~vlmexplore.core.ports.Robot`."""

    name = "explore_lite"

    def __init__(self, cfg: Config, rng: np.random.Generator, out_dir: Path | None = None) -> None:
        self.cfg = cfg
        self.p = cfg.explore_lite
        self.blacklist: list[tuple[float, float]] = []
        self.blacklist_why: list[str] = []
        self.retries_left = self.p.timeout_retries
        self.known_at_retry = -1
        self.prev_goal: tuple[float, float] | None = None
        self.prev_distance = 0.0
        self.last_progress = 0.0
        self.frame_origin = (0.0, 0.0)
        self.switches = 0
        self.plans = 0
        self.stall = StallReport(self.name, cfg.limits.stall_s)
        self.watch = ProgressWatch(self.p.no_progress_timeout_s, stale_s=self.p.no_growth_stop_s)
        self.state = "starting"
        self.aim: tuple[float, float] | None = None

    def run(self, robot: Robot, rec: EpisodeRecorder, stop: StopCheck) -> str:
        reason = self._run(robot, rec, stop)
        if reason == STUCK:
            self.stall.write(rec, robot.now(), self.state)
        return reason

    # -- makePlan -------------------------------------------------------------------------
    def _search(self, robot: Robot) -> tuple[OccupancyGrid, Pose, list[LiteFrontier]]:
        grid = robot.occupancy()
        pose = robot.pose()
        fr = search_frontiers(
            grid,
            (pose.x, pose.y),
            potential_scale=self.p.potential_scale,
            gain_scale=self.p.gain_scale,
            min_frontier_size=self.p.min_frontier_size,
            clearance_m=self.cfg.sim.robot_radius_m if self.p.inscribed_clearance else 0.0,
            double_resolution_quirk=self.p.double_resolution_quirk,
            centroid_quirk=self.p.centroid_quirk,
            frame_origin=self.frame_origin,
        )
        return grid, pose, fr

    def make_plan(self, robot: Robot, rec: EpisodeRecorder) -> _Plan:
        self.plans += 1
        if self.watch.stale(robot.now(), robot.occupancy()):
            return _Plan("done", stale=True)
        for _ in range(10000):  # makePlan() recursion after a progress-timeout blacklisting
            grid, pose, frontiers = self._search(robot)
            if not frontiers:
                return _Plan("done")
            tol = self.p.blacklist_tolerance_cells * grid.resolution
            idx = next((i for i, f in enumerate(frontiers) if not on_blacklist(f.centroid, self.blacklist, tol)), -1)
            if idx < 0:
                if self._retry_timeouts(rec, grid):
                    continue
                return _Plan("done", frontiers=frontiers)
            f = frontiers[idx]
            target = f.centroid
            same = self.prev_goal is not None and math.hypot(target[0] - self.prev_goal[0], target[1] - self.prev_goal[1]) < _SAME_GOAL_M
            self.prev_goal = target
            now = robot.now()
            if not same or self.prev_distance > f.min_distance:
                self.last_progress = now
                self.prev_distance = f.min_distance
            if now - self.last_progress > self.p.progress_timeout:
                self._add_blacklist(rec, target, "progress_timeout")
                continue
            dropped = self.watch.update(now, grid, pose, target)
            if dropped:
                for p in dropped:
                    self._add_blacklist(rec, p, "no_progress")
                continue
            if same:
                return _Plan("same", target, f, frontiers, idx)
            return _Plan("new", target, f, frontiers, idx)
        return _Plan("done")

    def _add_blacklist(self, rec: EpisodeRecorder, point: tuple[float, float], why: str) -> None:
        self.blacklist.append(point)
        self.blacklist_why.append(why)
        record_blacklist(rec, self.name, point, why)

    def _retry_timeouts(self, rec: EpisodeRecorder, grid: OccupancyGrid) -> bool:
        """With every frontier blacklisted: give the goals that only the progress timeout
        blacklisted one more chance (``timeout_retries`` times an episode, and only when the map
        has grown since the last time), since the timeout blacklists a goal the robot was still
        driving to (a slow passage, a long detour). True when some were taken off the blacklist."""
        known = int(np.count_nonzero(grid.data != -1))
        timed = self.blacklist_why.count("progress_timeout")
        if self.retries_left <= 0 or not timed or known <= self.known_at_retry:
            return False
        self.retries_left -= 1
        self.known_at_retry = known
        kept = [(b, why) for b, why in zip(self.blacklist, self.blacklist_why, strict=True) if why != "progress_timeout"]
        self.blacklist = [b for b, _ in kept]
        self.blacklist_why = [why for _, why in kept]
        self.prev_goal = None  # the retried goals get a fresh timeout from their next plan
        rec.write(Stopped(method=self.name, reason="retry", detail={"unblacklisted": timed,
                                                                    "retries_left": self.retries_left}))
        return True

    # -- the node ------------------------------------------------------------------------
    def _run(self, robot: Robot, rec: EpisodeRecorder, stop: StopCheck) -> str:
        start = robot.pose()
        self.frame_origin = (start.x, start.y)
        self.last_progress = robot.now()
        if self.p.initial_scan:
            reason = initial_spin(robot, rec, self.cfg, stop)
            if reason is not None:
                return reason
        self.watch.start(robot.now(), robot.occupancy())
        period = 1.0 / self.p.planner_frequency
        plan = self.make_plan(robot, rec)
        reason_first = "initial"
        while True:
            reason = stop()
            if reason is not None:
                return reason
            if plan.kind == "done":
                if plan.stale:
                    why_stop = f"the map did not grow for {self.p.no_growth_stop_s:g} s"
                else:
                    why_stop = "no frontier left" if not plan.frontiers else "all frontiers blacklisted"
                rec.write(Stopped(method=self.name, reason=why_stop,
                                  detail={"blacklist": len(self.blacklist), "given_up": self.watch.given_up}))
                return COMPLETE
            if plan.kind == "same":
                # nothing new to pursue: the robot idles until the next timer tick
                self.state = (f"idle at the goal of the frontier at ({plan.target[0]:.2f}, {plan.target[1]:.2f}) "  # type: ignore[index]
                              f"until its progress timeout ({self.p.progress_timeout:g} s) blacklists it")
                robot.wait(period)
                plan = self.make_plan(robot, rec)
                continue
            result, plan, why, stopped = self._pursue(robot, rec, stop, plan, period, reason_first)
            if stopped is not None:
                return stopped
            reason_first = why

    def _pursue(
        self, robot: Robot, rec: EpisodeRecorder, stop: StopCheck, plan: _Plan, period: float, why: str
    ) -> tuple[NavResult | None, _Plan, str, str | None]:
        """Send ``plan``'s goal and drive until it ends or a timer tick picks another goal."""
        assert plan.target is not None and plan.frontier is not None
        grid = robot.occupancy()
        pose = robot.pose()
        if self.p.centroid_onto_frontier:
            keep = self.p.blacklist_tolerance_cells * grid.resolution
            aim = aim_point(grid, plan.frontier, self.aim if why == "replan_switch" else None, keep)
        else:
            aim = plan.target
        self.aim = aim
        goal = reachable_goal(grid, plannable_field(grid, pose, self.cfg), aim)
        self._record(rec, pose, plan, goal, why, robot.now())
        if goal is None:
            # move_base cannot plan to it: ABORTED
            self._add_blacklist(rec, plan.target, "aborted:no_path")
            return None, self.make_plan(robot, rec), "after_abort", None

        def replan() -> _Plan | None:
            p = self.make_plan(robot, rec)
            return p if p.kind in ("new", "done") else None

        monitor = PeriodicReplan(robot, stop, period, replan)
        yaw = 0.0 if self.p.goal_yaw else None
        self.state = f"driving to ({goal[0]:.2f}, {goal[1]:.2f}) for the frontier at ({plan.target[0]:.2f}, {plan.target[1]:.2f})"
        result = robot.navigate(goal[0], goal[1], yaw, monitor)
        if monitor.stopped is not None:
            return result, plan, why, monitor.stopped
        if monitor.switch is not None:
            self.switches += int(monitor.switch.kind == "new")
            return result, monitor.switch, "replan_switch", None
        if not result.success and result.reason != "cancelled":
            self._add_blacklist(rec, plan.target, f"aborted:{result.reason}")
            return result, self.make_plan(robot, rec), "after_abort", None
        # SUCCEEDED: makePlan immediately (the oneshot timer)
        return result, self.make_plan(robot, rec), "after_reached", None

    def _record(self, rec: EpisodeRecorder, pose: Pose, plan: _Plan, goal: tuple[float, float] | None, why: str,
                now: float) -> None:
        shown = plan.frontiers[:10]
        rec.frontiers = [
            Frontier(index=i, goal=f.centroid, centroid=f.centroid, points=f.points, size=f.size, distance_m=f.min_distance)
            for i, f in enumerate(shown[:5])
        ]
        rec.goal = goal
        rec.extra["explore_lite_goal_switches"] = self.switches
        if plan.target is not None:
            self.stall.note(now, plan.target, why)
        rec.write(BaselineDecision(
            method=self.name, pose=[pose.x, pose.y, pose.yaw],
            candidates=[{"index": i, "centroid": list(f.centroid), "size": f.size, "min_distance": f.min_distance,
                         "cost": f.cost} for i, f in enumerate(shown)],
            fields={"n_frontiers": len(plan.frontiers), "choice": plan.index,
                    "target": list(plan.target) if plan.target else None, "goal": list(goal) if goal else None,
                    "reason": why}))


def make_method(cfg: Config, rng: np.random.Generator, out_dir: Path | None = None) -> ExploreLite:
    return ExploreLite(cfg, rng, out_dir)
