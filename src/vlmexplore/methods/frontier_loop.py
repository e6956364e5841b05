"""The paper's exploration loop (Section III), driving any Robot with any Selector.

Each iteration: a 360-degree scan (nine 40-degree turns) where the robot has moved since the last
one; detect and filter frontiers; then
- 2+ frontiers: a decision point is pushed on the decision-point list and the selector chooses;
- exactly 1: go there;
- none: backtrack to the nearest decision point that still has a frontier within 3 m on the
  current map, removing the dead ones; if none is left: stop (``complete``), or in the ``default``
  preset first sweep the whole map for frontiers left far away (the paper's code has this sweep
  but disabled). With ``loop.sweep_candidates`` >= 2 the sweep's nearest candidates go to the
  selector as a decision point.
A chosen frontier's goal is blacklisted after the robot reaches it and after navigation fails.

The ``default`` preset departs from the code in four ways that save metres (docs/PARAMETERS.md):
a frontier near in a straight line is a candidate only when its path is short too
(``frontier.max_path_m``); with no candidate near, the robot goes straight to the sweep's nearest
frontiers by path instead of back to a decision point (``loop.backtrack_to``); a drive ends as
soon as its goal can reveal almost nothing more (``loop.stop_when_worthless``); and the sweep's
worth-the-drive rule never leaves a frontier holding a fair share of the map
(``loop.sweep_worth_share``).

Every goal the robot drives to is counted by how it was chosen (``goals`` in result.json): by the
selector at a decision point (``decision_point``, or ``sweep_decision`` at a final sweep), as the
only candidate (``single``), by the final sweep handing one candidate (``sweep``), or by
backtracking to a decision point (``backtrack``). ``selector_share`` is the selector's part.

A simulated robot (``ports.Forkable``) lets a privileged selector continue copies of the episode
after each candidate (``DecisionContext.simulate``, used by the ``rollout`` reference).
"""

from __future__ import annotations

import copy
import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from vlmexplore.core.config import Config
from vlmexplore.core.errors import EpisodeStop, UserError
from vlmexplore.core.frontiers import RawFrontier, find_frontiers, sight_box, visible_unknown_area
from vlmexplore.core.grid import FREE, OCCUPIED, OccupancyGrid
from vlmexplore.core.memory import Blacklist, DecisionPointList
from vlmexplore.core.ports import (
    Choice,
    Continuation,
    DecisionContext,
    DecisionRecord,
    Forkable,
    Frontier,
    NavResult,
    Pose,
    Robot,
    Selector,
)
from vlmexplore.nav.costmap import Costmap
from vlmexplore.nav.gridops import TiledInflation
from vlmexplore.nav.planner import Planner
from vlmexplore.runner.record import GOAL_KINDS, SELECTOR_KINDS, EpisodeRecorder, StopCheck, frontier_summary

log = logging.getLogger(__name__)

_SEEN_CHECK_M = 0.4  # driven metres between two checks of loop.stop_when_worthless (two sensing steps)


class _SeenCheck:
    """Asked during a drive: has the goal been seen on the way? (``loop.stop_when_worthless``)"""

    def __init__(self, test: Callable[[], bool]) -> None:
        self.test = test
        self.seen = False

    def check(self) -> bool:
        self.seen = self.test()
        return self.seen



def facing_unknown_yaw(grid: OccupancyGrid, f: Frontier, probe_m: float = 0.2) -> float | None:
    """The paper's goal yaw: perpendicular to cv2.fitLine of the contour, on the side whose point
    ``probe_m`` away is not free (facing the unknown)."""
    pts = np.asarray(f.points, dtype=np.float32)
    if len(pts) < 2:
        return None
    vx, vy, _, _ = cv2.fitLine(pts, cv2.DIST_L2, 0, 0.01, 0.01).ravel()
    for nx, ny in ((-vy, vx), (vy, -vx)):
        px, py = float(f.goal[0] + probe_m * nx), float(f.goal[1] + probe_m * ny)
        r, c = grid.world_to_cell(px, py)
        if not grid.in_bounds(r, c) or grid.data[r, c] != FREE:
            return float(math.atan2(ny, nx))
    return float(math.atan2(-vy, vx))


def goal_shares(goals: dict[str, int]) -> float | None:
    """The share of goals the selector chose (None when no goal was driven to)."""
    total = sum(goals.values())
    return sum(goals.get(k, 0) for k in SELECTOR_KINDS) / total if total else None


@dataclass
class _Backtrack:
    point: tuple[float, float]
    yaw: float | None


@dataclass
class _Sweep:
    frontiers: list[Frontier]  # nearest by path first; 1 = go there, 2+ = a decision


class FrontierLoop:
    """The paper's loop as a Strategy."""

    name = "frontier"

    def __init__(self, cfg: Config, selector: Selector, rng: np.random.Generator) -> None:
        self.cfg = cfg
        self.selector = selector
        self.rng = rng
        self.blacklist = Blacklist(cfg.loop.blacklist_radius_m, cfg.loop.blacklist_mode)
        self.dps = DecisionPointList()
        self.history: list[DecisionRecord] = []
        self.trajectory: list[tuple[float, float]] = []  # the driven path, a point every few cm
        self.vertices: list[tuple[float, float]] = []  # scan positions, in order (the code's graph)
        self._last_scan: tuple[float, float] | None = None
        self.decision_points_seen = 0
        self.goals: dict[str, int] = dict.fromkeys(GOAL_KINDS, 0)
        self.failures = 0
        self.iterations = 0
        self.started = False
        self.forked = False  # True in a copy made for a privileged look-ahead
        self.skipped_small = 0  # frontier goals skipped as worth nothing (frontier.min_new_area_m2)
        self._area_cache: tuple[Any, Any, dict[tuple[float, float], float]] = (None, None, {})

    # -- pieces -----------------------------------------------------------------------------
    def scan(self, robot: Robot, rec: EpisodeRecorder) -> None:
        step = math.radians(self.cfg.loop.scan_step_deg)
        for _ in range(self.cfg.loop.scan_turns):
            robot.rotate(step)
        p = robot.pose()
        self._last_scan = (p.x, p.y)
        self.vertices.append((p.x, p.y))
        rec.scan_point(p.x, p.y)

    def _note_pose(self, robot: Robot, min_step_m: float = 1e-3) -> Pose:
        p = robot.pose()
        if not self.trajectory or math.hypot(p.x - self.trajectory[-1][0], p.y - self.trajectory[-1][1]) > min_step_m:
            self.trajectory.append((p.x, p.y))
        return p

    def _planner(self, robot: Robot) -> Planner:
        sim = self.cfg.sim
        nav = self.cfg.nav
        cm = Costmap.build(robot.occupancy(), sim.robot_radius_m, nav.inflation_m, nav.allow_unknown, nav.cost_near_wall)
        return Planner(cm)

    def _find(self, grid: OccupancyGrid, x: float, y: float, radius: float | None = None,
              limit: int | None = None) -> tuple[list[Frontier], list[RawFrontier]]:
        fcfg = self.cfg.frontier
        if limit is not None:
            fcfg = replace(fcfg, max_frontiers=limit)
        cands, raw = find_frontiers(grid, x, y, fcfg, self.blacklist.contains, max_distance_m=radius,
                                    is_worthless=self._worthless(grid))
        self._all_frontiers = raw  # every frontier of this map (radius and blacklist do not change it)
        return cands, raw

    def _worthless(self, grid: OccupancyGrid) -> Callable[[tuple[float, float]], bool] | None:
        """With ``frontier.min_new_area_m2`` > 0: goals whose frontier can reveal almost nothing
        (a sliver, or an opening through a gap narrower than the robot)."""
        fcfg = self.cfg.frontier
        if fcfg.min_new_area_m2 <= 0:
            return None

        def worthless(goal: tuple[float, float]) -> bool:
            return self._area_now(grid, goal, count=True) < fcfg.min_new_area_m2

        return worthless

    def _frontiers(self, grid: OccupancyGrid, x: float, y: float, radius: float | None = None,
                   limit: int | None = None) -> list[Frontier]:
        return self._find(grid, x, y, radius, limit)[0]

    def _near_frontiers(self, robot: Robot, grid: OccupancyGrid, x: float, y: float,
                        radius: float | None = None) -> tuple[list[Frontier], list[float] | None]:
        """The candidates at (x, y): frontiers within the radius, nearest first, at most
        ``frontier.max_frontiers``. With ``frontier.max_path_m`` > 0 only those whose path from
        (x, y) is at most that long (a frontier a wall's width away can be a long drive round);
        then their path lengths come back too (else None). When no frontier within the radius
        has a path at all (a robot the map shows boxed in), the radius alone decides, as without
        the rule."""
        limit_m = self.cfg.frontier.max_path_m
        if limit_m <= 0:
            return self._frontiers(grid, x, y, radius), None
        near = self._frontiers(grid, x, y, radius, limit=10_000)
        if not near:
            return near, []
        dists = self._planner(robot).path_lengths((x, y), [f.goal for f in near], snap_m=self.cfg.nav.goal_snap_m)
        if not any(math.isfinite(d) for d in dists):
            k = self.cfg.frontier.max_frontiers
            return [replace(f, index=j) for j, f in enumerate(near[:k])], dists[:k]
        keep = [i for i, d in enumerate(dists) if d <= limit_m][: self.cfg.frontier.max_frontiers]
        return [replace(near[i], index=j) for j, i in enumerate(keep)], [dists[i] for i in keep]

    def _navigate(self, robot: Robot, stop: StopCheck, x: float, y: float, yaw: float | None,
                  seen: _SeenCheck | None = None) -> NavResult:
        """Drive to (x, y); ``seen`` (asked every ``_SEEN_CHECK_M`` of driving) ends the drive early,
        as ``cancelled``, when it says so."""
        step = self.cfg.sim.trajectory_log_every_m
        next_check = [robot.odometer() + _SEEN_CHECK_M]

        def monitor() -> bool:
            self._note_pose(robot, step)
            if stop() is not None:
                return True
            if seen is not None and robot.odometer() >= next_check[0]:
                next_check[0] = robot.odometer() + _SEEN_CHECK_M
                return seen.check()
            return False

        res = robot.navigate(x, y, yaw, monitor)
        self._note_pose(robot)
        return res

    def _seen_check(self, robot: Robot, goal: tuple[float, float]) -> _SeenCheck | None:
        """With ``loop.stop_when_worthless`` (and ``frontier.min_new_area_m2`` > 0): a test, asked
        during the drive to ``goal``, whether the goal can still reveal that much on the robot's
        current map; when it cannot, what the robot drove there to see was seen on the way."""
        if not self.cfg.loop.stop_when_worthless or self.cfg.frontier.min_new_area_m2 <= 0:
            return None
        return _SeenCheck(lambda: self._area_now(robot.occupancy(), goal) < self.cfg.frontier.min_new_area_m2)

    def _area_now(self, grid: OccupancyGrid, goal: tuple[float, float], count: bool = False) -> float:
        """The unknown area ``goal`` can reveal on ``grid`` (cached per map snapshot); ``count``: a
        goal found worth nothing counts in ``frontiers_skipped_small`` (once per snapshot)."""
        fcfg = self.cfg.frontier
        if self._area_cache[0] is not grid:
            # the walls (occupied cells grown by the robot radius) only around the goals asked about
            walls = TiledInflation(grid.data, OCCUPIED, self.cfg.sim.robot_radius_m / grid.resolution)
            self._area_cache = (grid, walls, {})
        _, walls, areas = self._area_cache
        key = (round(goal[0], 3), round(goal[1], 3))
        if key not in areas:
            reach = self.cfg.nav.goal_snap_m
            ready = walls.ready(*sight_box(grid, goal, fcfg.new_area_range_m, reach_m=reach))
            areas[key] = visible_unknown_area(grid, ready, goal, fcfg.new_area_range_m, reach_m=reach)
            if count and areas[key] < fcfg.min_new_area_m2:
                self.skipped_small += 1
        return float(areas[key])

    def _context(self, robot: Robot, rec: EpisodeRecorder, step: int, pose: Pose, grid: OccupancyGrid,
                 cands: list[Frontier], kind: str) -> tuple[DecisionContext, dict[str, list[float]]]:
        cache: dict[str, list[float]] = {}

        def path_distances() -> list[float]:
            if "d" not in cache:
                planner = self._planner(robot)
                cache["d"] = planner.path_lengths((pose.x, pose.y), [f.goal for f in cands], snap_m=self.cfg.nav.goal_snap_m)
            return cache["d"]

        def capture(i: int) -> np.ndarray:
            g = cands[i].goal
            return robot.capture_rgb(math.atan2(g[1] - pose.y, g[0] - pose.x))

        simulate = None
        if isinstance(robot, Forkable) and not self.forked:
            def simulate(i: int, base: Selector, target: float = 0.99, horizon_m: float = 0.0) -> Continuation:
                return self._simulate(robot, rec, grid, pose, cands, i, kind, base, target, horizon_m)

        ctx = DecisionContext(
            step=step, pose=pose, grid=grid, frontiers=cands,
            trajectory=np.asarray(self.trajectory, dtype=float).reshape(-1, 2),
            scan_points=list(rec.scan_points), decision_points=list(self.dps.points),
            blacklist=list(self.blacklist.points), history=list(self.history), rng=self.rng,
            robot_radius_m=self.cfg.sim.robot_radius_m, capture=capture, path_distances=path_distances,
            simulate=simulate, kind=kind,
            all_frontiers=[Frontier(-1, r.goal, r.centroid, r.points, r.size, pose.dist(*r.goal))
                           for r in getattr(self, "_all_frontiers", [])],
        )
        return ctx, cache

    def _goto_frontier(self, robot: Robot, rec: EpisodeRecorder, stop: StopCheck, grid: OccupancyGrid,
                       f: Frontier, decision_no: int, kind: str) -> NavResult:
        yaw = facing_unknown_yaw(grid, f) if self.cfg.loop.face_frontier_yaw else None
        rec.goal = f.goal
        self.goals[kind] += 1
        seen = self._seen_check(robot, f.goal)
        res = self._navigate(robot, stop, f.goal[0], f.goal[1], yaw, seen)
        reason: str = res.reason
        if res.reason == "cancelled" and seen is not None and seen.seen:
            # Seen from the way there: as good as reached. Not blacklisted: the frontier rules
            # already skip it while it is worth nothing, and a frontier that grows again is offered.
            res = replace(res, success=True, reason="reached")
            reason = "seen_on_the_way"
        elif res.reason != "cancelled":
            self.blacklist.add(f.goal)  # after success and after failure, as the paper
        rec.blacklist = list(self.blacklist.points)
        rec.event({"event": "nav", "decision": decision_no, "goal": list(f.goal), "success": res.success,
                   "reason": reason, "distance_m": res.distance_m, "duration_s": res.duration_s,
                   "t": robot.now()})
        self.failures = self.failures + 1 if not res.success else 0
        return res

    # -- the loop ---------------------------------------------------------------------------
    def run(self, robot: Robot, rec: EpisodeRecorder, stop: StopCheck) -> str:
        if not self.started:
            self.started = True
            self._note_pose(robot)
            self.scan(robot, rec)
        while True:
            reason = self.step(robot, rec, stop)
            if reason:
                return reason

    def step(self, robot: Robot, rec: EpisodeRecorder, stop: StopCheck) -> str | None:
        """One iteration of the loop; returns a termination reason, or None to go on."""
        cfg = self.cfg
        reason = stop()
        if reason:
            return reason
        self.iterations += 1
        if self.iterations > cfg.limits.max_iterations:
            return "stuck"
        p = self._note_pose(robot)
        if self._last_scan is None or math.hypot(p.x - self._last_scan[0], p.y - self._last_scan[1]) > cfg.loop.rescan_min_move_m:
            if cfg.loop.scan_on_goal:
                self.scan(robot, rec)
                p = self._note_pose(robot)
        grid = robot.occupancy()
        cands, dists = self._near_frontiers(robot, grid, p.x, p.y)
        rec.frontiers = cands
        if not cands:
            target = self._backtrack_target(robot, rec, grid, p)
            if target is None:
                return "complete"
            if isinstance(target, _Backtrack):
                self._backtrack(robot, rec, stop, p, target)
            elif len(target.frontiers) == 1:
                f = target.frontiers[0]
                n = rec.decisions + 1
                rec.decision({"t": robot.now(), "pose": [p.x, p.y, p.yaw], "kind": "sweep",
                              "candidates": [frontier_summary(f)], "choice": 0, "reason": "final_sweep",
                              "selector": "sweep"})
                self._goto_frontier(robot, rec, stop, grid, f, n, "sweep")
            else:
                self._decide(robot, rec, stop, p, grid, target.frontiers, "sweep_decision")
        elif len(cands) == 1:
            n = rec.decisions + 1
            rec.decision({"t": robot.now(), "pose": [p.x, p.y, p.yaw], "kind": "single",
                          "candidates": [frontier_summary(cands[0])], "choice": 0,
                          "reason": "only_frontier", "selector": "none"})
            res = self._goto_frontier(robot, rec, stop, grid, cands[0], n, "single")
            self._outcome(n, p, cands, 0, res)
        else:
            if not any(math.hypot(q[0] - p.x, q[1] - p.y) < cfg.loop.dp_merge_radius_m for q in self.dps.points):
                self.dps.push((p.x, p.y))
            self.decision_points_seen += 1
            rec.decision_points = list(self.dps.points)
            self._decide(robot, rec, stop, p, grid, cands, "decision_point", dists)
        if self.failures >= cfg.loop.max_consecutive_failures:
            return "stuck"
        return None

    def _decide(self, robot: Robot, rec: EpisodeRecorder, stop: StopCheck, p: Pose, grid: OccupancyGrid,
                cands: list[Frontier], kind: str, dists: list[float] | None = None) -> None:
        """Ask the selector among 2+ candidates, record the decision, then act on it. ``dists``:
        the candidates' path lengths when already known (what ``ctx.path_distances()`` returns)."""
        n = rec.decisions + 1
        ctx, cache = self._context(robot, rec, n, p, grid, cands, kind)
        if dists is not None:
            cache["d"] = list(dists)
        choice = self._choose(ctx)
        if choice.latency_s > 0:
            robot.wait(choice.latency_s)
        rec.add_vlm(choice.calls, choice.latency_s, choice.tokens_in, choice.tokens_out, choice.fallback)
        entry: dict[str, Any] = {
            "t": robot.now(), "pose": [p.x, p.y, p.yaw], "kind": kind,
            "candidates": [frontier_summary(f) for f in cands], "choice": choice.index,
            "reason": choice.reason, "selector": self.selector.name, "latency_s": choice.latency_s,
            "tokens_in": choice.tokens_in, "tokens_out": choice.tokens_out, "calls": choice.calls,
            "fallback": choice.fallback, "reasoning": choice.reasoning[:2000],
        }
        if "d" in cache:  # only when the selector asked for them
            entry["path_distances"] = cache["d"]
        if choice.events:
            entry["events"] = choice.events
        entry.update(choice.record)
        rec.decision(entry)
        self._act(robot, rec, stop, p, grid, cands, choice.index, n, kind)

    def _act(self, robot: Robot, rec: EpisodeRecorder, stop: StopCheck, p: Pose, grid: OccupancyGrid,
             cands: list[Frontier], index: int, n: int, kind: str) -> None:
        if index < 0 or index >= len(cands):
            # The paper's rule for an unreadable reply: blacklist every visible frontier.
            for f in cands:
                self.blacklist.add(f.goal)
            rec.blacklist = list(self.blacklist.points)
            rec.event({"event": "blacklist_all", "decision": n, "goals": [list(f.goal) for f in cands]})
            return
        res = self._goto_frontier(robot, rec, stop, grid, cands[index], n, kind)
        self._outcome(n, p, cands, index, res)

    def _choose(self, ctx: DecisionContext) -> Choice:
        try:
            return self.selector.choose(ctx)
        except (UserError, EpisodeStop):  # the user's setup, or a selector ending the episode: stop, say why
            raise
        except Exception as exc:  # a selector bug must not end the episode: nearest instead, logged
            log.warning("selector %s failed (%s); using the nearest frontier", self.selector.name, exc)
            return Choice(index=0, reason="fallback:selector_error", fallback=True,
                          events=[{"event": "selector_error", "error": str(exc)[:300]}])

    def _outcome(self, n: int, p: Pose, cands: list[Frontier], i: int, res: NavResult) -> None:
        rec = DecisionRecord(step=n, pose=p, n_candidates=len(cands), choice=i, goal=cands[i].goal,
                             outcome=res.reason)
        self.history.append(rec)
        try:
            self.selector.outcome(rec)
        except Exception as exc:
            log.warning("selector %s outcome() failed: %s", self.selector.name, exc)

    # -- backtracking and the final sweep ---------------------------------------------------
    def _sweep_worth(self, grid: OccupancyGrid, far: list[Frontier]) -> Callable[[int, float], bool] | None:
        """With ``loop.sweep_min_area_per_m``: whether far frontier ``i`` is worth a drive of so
        many metres (None: every one is). At the end of the episode a far frontier is only worth
        the drive when what it can reveal pays for the metres to get there (areas come from
        ``frontier.min_new_area_m2``); one that can reveal a fair share of what is mapped
        (``loop.sweep_worth_share``) is worth any drive: the coverage it holds matters more
        than the metres. A longer drive never makes a frontier worth more."""
        lcfg = self.cfg.loop
        if not (lcfg.sweep_min_area_per_m > 0 and self._area_cache[0] is grid):
            return None
        areas = self._area_cache[2]
        enough = (lcfg.sweep_worth_share * float(np.count_nonzero(grid.data == FREE)) * grid.resolution ** 2
                  if lcfg.sweep_worth_share > 0 else math.inf)
        area = [areas.get((round(f.goal[0], 3), round(f.goal[1], 3)), math.inf) for f in far]

        def worth(i: int, d: float) -> bool:
            return area[i] >= min(enough, lcfg.sweep_min_area_per_m * max(1.0, d))

        return worth

    def _dp_order(self, robot: Robot, p: Pose) -> list[tuple[float, float]]:
        order = self.dps.by_distance(p.x, p.y)  # the paper: Euclidean, nearest first
        if self.cfg.loop.backtrack_order == "path" and len(order) > 1:
            dists = self._planner(robot).path_lengths((p.x, p.y), order, snap_m=self.cfg.nav.goal_snap_m)
            euclid = [math.hypot(q[0] - p.x, q[1] - p.y) for q in order]
            keyed = sorted(range(len(order)), key=lambda i: (dists[i] if math.isfinite(dists[i]) else 1e9 + euclid[i]))
            order = [order[i] for i in keyed]
        return order

    def _backtrack_target(self, robot: Robot, rec: EpisodeRecorder, grid: OccupancyGrid,
                          p: Pose) -> _Backtrack | _Sweep | None:
        lcfg = self.cfg.loop
        for dp in self._dp_order(robot, p) if lcfg.backtrack_to == "decision_point" else []:
            if math.hypot(dp[0] - p.x, dp[1] - p.y) < lcfg.dp_merge_radius_m or not self._dp_alive(robot, grid, dp):
                # Dead (no frontier left near it), or we are standing on it and see none: remove.
                self.dps.remove(dp)
                rec.event({"event": "dp_removed", "point": list(dp), "t": robot.now()})
                continue
            yaw = self._graph_yaw(p, dp) if lcfg.backtrack_via_graph else None
            if lcfg.backtrack_pop_picked:  # the paper's code pops the decision point it goes to
                self.dps.remove(dp)
            rec.decision_points = list(self.dps.points)
            return _Backtrack(dp, yaw)
        rec.decision_points = list(self.dps.points)
        if not lcfg.final_sweep:
            return None
        far = self._frontiers(grid, p.x, p.y, radius=lcfg.final_sweep_radius_m, limit=10_000)
        if not far:
            return None
        worth = self._sweep_worth(grid, far)
        k = max(1, min(lcfg.sweep_candidates, self.cfg.frontier.max_frontiers))
        # Lengths only as far as the k nearest worth-the-drive frontiers (nan: farther than those).
        dists = self._planner(robot).nearest_lengths((p.x, p.y), [f.goal for f in far], snap_m=self.cfg.nav.goal_snap_m,
                                                     k=k, accept=worth)
        order = sorted((i for i in range(len(far)) if math.isfinite(dists[i])), key=lambda i: dists[i])
        if not order:
            # None reachable on the current map: blacklist them all and finish.
            for f in far:
                self.blacklist.add(f.goal)
            rec.event({"event": "sweep_unreachable", "goals": [list(f.goal) for f in far]})
            return None
        if worth is not None:
            kept = [i for i in order if worth(i, dists[i])]
            if not kept:
                rec.event({"event": "sweep_not_worth", "goals": [list(far[i].goal) for i in order],
                           "path_m": [dists[i] for i in order], "t": robot.now()})
                return None
            order = kept
        picked = [replace(far[i], index=j) for j, i in enumerate(order[:k])]
        rec.event({"event": "final_sweep", "candidates": len(far), "offered": len(picked), "t": robot.now()})
        return _Sweep(picked)

    def _dp_alive(self, robot: Robot, grid: OccupancyGrid, dp: tuple[float, float]) -> bool:
        """A decision point is alive while a frontier lies within ``loop.backtrack_check_radius_m``
        of it (and, with ``frontier.max_path_m``, within that path length of it)."""
        radius = self.cfg.loop.backtrack_check_radius_m
        if self.cfg.frontier.max_path_m <= 0:
            return bool(self._frontiers(grid, dp[0], dp[1], radius=radius, limit=1))
        return bool(self._near_frontiers(robot, grid, dp[0], dp[1], radius=radius)[0])

    def _graph_yaw(self, p: Pose, dp: tuple[float, float]) -> float | None:
        """The paper's code drives to a decision point along the graph of visited vertices (scan
        positions, consecutive ones linked), arriving with the yaw of the path's last edge."""
        from scipy.sparse import csr_matrix
        from scipy.sparse.csgraph import dijkstra

        v = self.vertices
        if len(v) < 2:
            return None
        pts = np.asarray(v, dtype=float)
        w = np.hypot(*(pts[1:] - pts[:-1]).T) + 1e-6
        idx = np.arange(len(v) - 1)
        graph = csr_matrix((w, (idx, idx + 1)), shape=(len(v), len(v)))
        src = int(np.argmin(np.hypot(pts[:, 0] - p.x, pts[:, 1] - p.y)))
        dst = int(np.argmin(np.hypot(pts[:, 0] - dp[0], pts[:, 1] - dp[1])))
        if src == dst:
            return None
        _, pred = dijkstra(graph, directed=False, indices=src, return_predecessors=True)
        prev = int(pred[dst])
        if prev < 0:
            return None
        return float(math.atan2(dp[1] - pts[prev, 1], dp[0] - pts[prev, 0]))

    def _backtrack(self, robot: Robot, rec: EpisodeRecorder, stop: StopCheck, p: Pose, target: _Backtrack) -> None:
        point = target.point
        rec.event({"event": "backtrack", "to": list(point), "t": robot.now(),
                   "pose": [p.x, p.y, p.yaw], "decision_points": len(self.dps)})
        self.goals["backtrack"] += 1
        res = self._navigate(robot, stop, point[0], point[1], target.yaw)
        if res.reason == "cancelled":
            return
        if not res.success and point in self.dps.points:
            # Unreachable decision point: drop it rather than retry forever.
            self.dps.remove(point)
            rec.event({"event": "dp_removed", "point": list(point), "reason": res.reason, "t": robot.now()})
        rec.decision_points = list(self.dps.points)
        self.failures = self.failures + 1 if not res.success else 0

    # -- privileged look-ahead (simulation only) --------------------------------------------
    def fork(self, selector: Selector) -> FrontierLoop:
        """A copy of the loop's memory (decision points, blacklist, history, trajectory, random
        state) that drives with ``selector``; the original is untouched."""
        new = copy.copy(self)
        new.selector = selector
        new.rng = copy.deepcopy(self.rng)
        new.blacklist = copy.deepcopy(self.blacklist)
        new.dps = copy.deepcopy(self.dps)
        new.history = list(self.history)
        new.trajectory = list(self.trajectory)
        new.vertices = list(self.vertices)
        new.goals = dict(self.goals)
        new.forked = True
        return new

    def _simulate(self, robot: Robot, rec: EpisodeRecorder, grid: OccupancyGrid, p: Pose, cands: list[Frontier],
                  index: int, kind: str, base: Selector, target: float, horizon_m: float) -> Continuation:
        """Continue a copy of the episode after choosing ``cands[index]``, with ``base`` choosing from
        then on, until coverage reaches ``target``, the copy drives ``horizon_m`` (0 = no cap) or it ends."""
        assert isinstance(robot, Forkable)
        r2 = robot.fork()
        loop2 = self.fork(base)
        rec2 = EpisodeRecorder(out_dir=None, decisions=rec.decisions, scan_points=list(rec.scan_points))
        odo0, t0 = r2.odometer(), r2.now()
        cov0 = float(robot.coverage())
        trace: list[tuple[float, float]] = [(0.0, cov0)]
        lim = self.cfg.limits
        best = [cov0, t0]

        def stop2() -> str | None:
            cov = float(r2.coverage())  # type: ignore[attr-defined]
            d = r2.odometer() - odo0
            if cov > trace[-1][1] + 1e-12:
                trace.append((d, cov))
            if cov >= target:
                return "target"
            if horizon_m > 0 and d >= horizon_m:
                return "horizon"
            if r2.odometer() >= lim.max_distance_m:
                return "max_distance"
            if r2.now() >= lim.max_sim_time_s:
                return "max_time"
            if cov >= best[0] + 0.001:
                best[0], best[1] = cov, r2.now()
            elif lim.stall_s > 0 and r2.now() - best[1] > lim.stall_s:
                return "stuck"
            return None

        n = rec.decisions + 1
        try:
            loop2._act(r2, rec2, stop2, p, grid, cands, index, n, kind)
            termination = stop2() or loop2.run(r2, rec2, stop2)
        except EpisodeStop as exc:
            termination = exc.termination
        stop2()
        return Continuation(choice=index, trace=trace, distance_m=r2.odometer() - odo0, time_s=r2.now() - t0,
                            termination=termination)


class FrontierMethod:
    """The ``frontier`` method: the paper's loop with a named selector."""

    def __init__(self, loop: FrontierLoop) -> None:
        self.loop = loop
        self.name = f"frontier+{loop.selector.name}"

    def run(self, robot: Robot, rec: EpisodeRecorder, stop: StopCheck) -> str:
        try:
            return self.loop.run(robot, rec, stop)
        finally:
            rec.extra["decision_points_pushed"] = self.loop.decision_points_seen
            rec.extra["blacklisted"] = len(self.loop.blacklist)
            rec.extra["frontiers_skipped_small"] = self.loop.skipped_small
            rec.extra["goals"] = dict(self.loop.goals)
            share = goal_shares(self.loop.goals)
            rec.extra["selector_share"] = None if share is None else round(share, 4)
            summary = getattr(self.loop.selector, "summary", None)
            if self.loop.selector.name == "vlm" and callable(summary):
                rec.extra["vlm"] = summary()  # the model's decisions, fallbacks, replay source
            try:
                self.loop.selector.close()
            except Exception as exc:
                log.warning("selector close failed: %s", exc)


def make_method(cfg: Config, rng: np.random.Generator, out_dir: Path | None = None, *,
                selector: Selector) -> FrontierMethod:
    """The paper's loop with ``selector``, which the runner builds from ``--selector``
    (:func:`vlmexplore.runner.episode.build_selector`): methods never look selectors up."""
    return FrontierMethod(FrontierLoop(cfg, selector, rng))
