"""The paper's exploration loop (Section III), driving any Robot with any Selector.

Each iteration: a 360-degree scan (nine 40-degree turns) where the robot has moved since the last
one; detect and filter frontiers; then
- 2+ frontiers: a decision point is pushed on the decision-point list and the selector chooses;
- exactly 1: go there;
- none: backtrack to the nearest decision point (Euclidean) that still has a frontier within
  3 m on the current map, removing the dead ones; if none is left: stop (``complete``), or in the
  ``default`` preset first sweep the whole map for frontiers left far away (the paper's code has
  this sweep but disabled).
A chosen frontier's goal is blacklisted after the robot reaches it and after navigation fails.
"""

from __future__ import annotations

import logging
import math
from dataclasses import replace
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from vlmexplore.core.config import Config
from vlmexplore.core.errors import UserError
from vlmexplore.core.frontiers import find_frontiers
from vlmexplore.core.grid import FREE, OccupancyGrid
from vlmexplore.core.memory import Blacklist, DecisionPointList
from vlmexplore.core.ports import (
    Choice,
    DecisionContext,
    DecisionRecord,
    Frontier,
    NavResult,
    Pose,
    Robot,
    Selector,
)
from vlmexplore.nav.costmap import Costmap
from vlmexplore.nav.planner import Planner
from vlmexplore.runner.record import EpisodeRecorder, StopCheck, frontier_summary
from vlmexplore.runner.registry import selector_factory

log = logging.getLogger(__name__)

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
        self.trajectory: list[tuple[float, float]] = []
        self._last_scan: tuple[float, float] | None = None
        self.decision_points_seen = 0
        self._pd_cache: dict[str, list[float]] = {}

    # -- pieces -----------------------------------------------------------------------------
    def scan(self, robot: Robot, rec: EpisodeRecorder) -> None:
        step = math.radians(self.cfg.loop.scan_step_deg)
        for _ in range(self.cfg.loop.scan_turns):
            robot.rotate(step)
        p = robot.pose()
        self._last_scan = (p.x, p.y)
        rec.scan_point(p.x, p.y)

    def _note_pose(self, robot: Robot) -> Pose:
        p = robot.pose()
        if not self.trajectory or math.hypot(p.x - self.trajectory[-1][0], p.y - self.trajectory[-1][1]) > 1e-3:
            self.trajectory.append((p.x, p.y))
        return p

    def _planner(self, robot: Robot) -> Planner:
        sim = self.cfg.sim
        nav = self.cfg.nav
        cm = Costmap.build(robot.occupancy(), sim.robot_radius_m, nav.inflation_m, nav.allow_unknown, nav.cost_near_wall)
        return Planner(cm)

    def _frontiers(self, grid: OccupancyGrid, x: float, y: float, radius: float | None = None,
                   limit: int | None = None) -> list[Frontier]:
        fcfg = self.cfg.frontier
        if limit is not None:
            fcfg = replace(fcfg, max_frontiers=limit)
        cands, _ = find_frontiers(grid, x, y, fcfg, self.blacklist.contains, max_distance_m=radius)
        return cands

    def _navigate(self, robot: Robot, stop: StopCheck, x: float, y: float, yaw: float | None) -> NavResult:
        def monitor() -> bool:
            return stop() is not None

        res = robot.navigate(x, y, yaw, monitor)
        self._note_pose(robot)
        return res

    def _context(self, robot: Robot, rec: EpisodeRecorder, step: int, pose: Pose, grid: OccupancyGrid,
                 cands: list[Frontier]) -> DecisionContext:
        cache: dict[str, list[float]] = {}
        self._pd_cache = cache

        def path_distances() -> list[float]:
            if "d" not in cache:
                planner = self._planner(robot)
                cache["d"] = planner.path_lengths((pose.x, pose.y), [f.goal for f in cands], snap_m=self.cfg.nav.goal_snap_m)
            return cache["d"]

        def capture(i: int) -> np.ndarray:
            g = cands[i].goal
            return robot.capture_rgb(math.atan2(g[1] - pose.y, g[0] - pose.x))

        return DecisionContext(
            step=step, pose=pose, grid=grid, frontiers=cands,
            trajectory=np.asarray(self.trajectory, dtype=float).reshape(-1, 2),
            scan_points=list(rec.scan_points), decision_points=list(self.dps.points),
            blacklist=list(self.blacklist.points), history=list(self.history), rng=self.rng,
            robot_radius_m=self.cfg.sim.robot_radius_m, capture=capture, path_distances=path_distances,
        )

    def _goto_frontier(self, robot: Robot, rec: EpisodeRecorder, stop: StopCheck, grid: OccupancyGrid,
                       f: Frontier, decision_no: int) -> NavResult:
        yaw = facing_unknown_yaw(grid, f) if self.cfg.loop.face_frontier_yaw else None
        rec.goal = f.goal
        res = self._navigate(robot, stop, f.goal[0], f.goal[1], yaw)
        if res.reason != "cancelled":
            self.blacklist.add(f.goal)  # after success and after failure, as the paper
        rec.blacklist = list(self.blacklist.points)
        rec.event({"event": "nav", "decision": decision_no, "goal": list(f.goal), "success": res.success,
                   "reason": res.reason, "distance_m": res.distance_m, "duration_s": res.duration_s,
                   "t": robot.now()})
        return res

    # -- the loop ---------------------------------------------------------------------------
    def run(self, robot: Robot, rec: EpisodeRecorder, stop: StopCheck) -> str:
        cfg = self.cfg
        self._note_pose(robot)
        self.scan(robot, rec)
        failures = 0
        iterations = 0
        while True:
            reason = stop()
            if reason:
                return reason
            iterations += 1
            if iterations > cfg.limits.max_iterations:
                return "stuck"
            if rec.decisions >= cfg.limits.max_decisions:
                return "max_decisions"
            p = self._note_pose(robot)
            if self._last_scan is None or math.hypot(p.x - self._last_scan[0], p.y - self._last_scan[1]) > cfg.loop.rescan_min_move_m:
                if cfg.loop.scan_on_goal:
                    self.scan(robot, rec)
                    p = self._note_pose(robot)
            grid = robot.occupancy()
            cands = self._frontiers(grid, p.x, p.y)
            rec.frontiers = cands
            if not cands:
                target = self._backtrack_target(robot, rec, grid, p)
                if target is None:
                    return "complete"
                kind, point = target
                if kind == "dp":
                    rec.event({"event": "backtrack", "to": list(point), "t": robot.now(),
                               "pose": [p.x, p.y, p.yaw], "decision_points": len(self.dps)})
                    res = self._navigate(robot, stop, point[0], point[1], None)
                    if res.reason == "cancelled":
                        continue
                    self._after_backtrack(robot, rec, point, res)
                    failures = failures + 1 if not res.success else 0
                else:  # a far frontier from the final sweep
                    f: Frontier = point  # type: ignore[assignment]
                    n = rec.decisions + 1
                    rec.decision({"t": robot.now(), "pose": [p.x, p.y, p.yaw], "kind": "sweep",
                                  "candidates": [frontier_summary(f)], "choice": 0, "reason": "final_sweep",
                                  "selector": "sweep"})
                    res = self._goto_frontier(robot, rec, stop, grid, f, n)
                    failures = failures + 1 if not res.success else 0
            elif len(cands) == 1:
                n = rec.decisions + 1
                rec.decision({"t": robot.now(), "pose": [p.x, p.y, p.yaw], "kind": "single",
                              "candidates": [frontier_summary(cands[0])], "choice": 0,
                              "reason": "only_frontier", "selector": "none"})
                res = self._goto_frontier(robot, rec, stop, grid, cands[0], n)
                self._outcome(n, p, cands, 0, res)
                failures = failures + 1 if not res.success else 0
            else:
                if not any(math.hypot(q[0] - p.x, q[1] - p.y) < cfg.loop.dp_merge_radius_m for q in self.dps.points):
                    self.dps.push((p.x, p.y))
                self.decision_points_seen += 1
                rec.decision_points = list(self.dps.points)
                n = rec.decisions + 1
                ctx = self._context(robot, rec, n, p, grid, cands)
                choice = self._choose(ctx)
                if choice.latency_s > 0:
                    robot.wait(choice.latency_s)
                rec.add_vlm(choice.calls, choice.latency_s, choice.tokens_in, choice.tokens_out, choice.fallback)
                entry: dict[str, Any] = {
                    "t": robot.now(), "pose": [p.x, p.y, p.yaw], "kind": "decision_point",
                    "candidates": [frontier_summary(f) for f in cands], "choice": choice.index,
                    "reason": choice.reason, "selector": self.selector.name, "latency_s": choice.latency_s,
                    "tokens_in": choice.tokens_in, "tokens_out": choice.tokens_out, "calls": choice.calls,
                    "fallback": choice.fallback, "reasoning": choice.reasoning[:2000],
                }
                if "d" in self._pd_cache:  # only when the selector asked for them
                    entry["path_distances"] = self._pd_cache["d"]
                if choice.events:
                    entry["events"] = choice.events
                rec.decision(entry)
                if choice.index < 0 or choice.index >= len(cands):
                    # The paper's rule for an unreadable reply: blacklist every visible frontier.
                    for f in cands:
                        self.blacklist.add(f.goal)
                    rec.blacklist = list(self.blacklist.points)
                    rec.event({"event": "blacklist_all", "decision": n, "goals": [list(f.goal) for f in cands]})
                    continue
                res = self._goto_frontier(robot, rec, stop, grid, cands[choice.index], n)
                self._outcome(n, p, cands, choice.index, res)
                failures = failures + 1 if not res.success else 0
            if failures >= cfg.loop.max_consecutive_failures:
                return "stuck"

    def _choose(self, ctx: DecisionContext) -> Choice:
        try:
            return self.selector.choose(ctx)
        except UserError:  # the user's setup (e.g. a replay that diverges): stop, say why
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

    def _backtrack_target(self, robot: Robot, rec: EpisodeRecorder, grid: OccupancyGrid,
                          p: Pose) -> tuple[str, Any] | None:
        radius = self.cfg.loop.backtrack_check_radius_m
        for dp in self.dps.by_distance(p.x, p.y):
            if math.hypot(dp[0] - p.x, dp[1] - p.y) < self.cfg.loop.dp_merge_radius_m or not self._frontiers(grid, dp[0], dp[1], radius=radius, limit=1):
                # Dead (no frontier left near it), or we are standing on it and see none: remove.
                self.dps.remove(dp)
                rec.event({"event": "dp_removed", "point": list(dp), "t": robot.now()})
                continue
            return "dp", dp
        rec.decision_points = list(self.dps.points)
        if not self.cfg.loop.final_sweep:
            return None
        far = self._frontiers(grid, p.x, p.y, radius=self.cfg.loop.final_sweep_radius_m, limit=10_000)
        if not far:
            return None
        planner = self._planner(robot)
        dists = planner.path_lengths((p.x, p.y), [f.goal for f in far], snap_m=self.cfg.nav.goal_snap_m)
        order = sorted(range(len(far)), key=lambda i: dists[i])
        best = far[order[0]]
        if not math.isfinite(dists[order[0]]):
            # None reachable on the current map: blacklist them all and finish.
            for f in far:
                self.blacklist.add(f.goal)
            rec.event({"event": "sweep_unreachable", "goals": [list(f.goal) for f in far]})
            return None
        rec.event({"event": "final_sweep", "candidates": len(far), "t": robot.now()})
        return "frontier", best

    def _after_backtrack(self, robot: Robot, rec: EpisodeRecorder, dp: tuple[float, float], res: NavResult) -> None:
        if not res.success and dp in self.dps.points:
            # Unreachable decision point: drop it rather than retry forever.
            self.dps.remove(dp)
            rec.event({"event": "dp_removed", "point": list(dp), "reason": res.reason, "t": robot.now()})
        rec.decision_points = list(self.dps.points)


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
            try:
                self.loop.selector.close()
            except Exception as exc:
                log.warning("selector close failed: %s", exc)


def make_method(cfg: Config, rng: np.random.Generator, out_dir: Path | None = None, selector: str = "nearest",
                selector_obj: Selector | None = None) -> FrontierMethod:
    sel = selector_obj if selector_obj is not None else selector_factory(selector)(cfg, rng, out_dir)
    return FrontierMethod(FrontierLoop(cfg, sel, rng))
