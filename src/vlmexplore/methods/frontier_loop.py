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

This file is the paper's algorithm. Where the ``default`` preset departs from it (worth-the-drive
rules, path lengths, the final sweep) the loop asks :class:`~.frontier_departures.Departures`,
which answers as the paper's code does when its rule is off (the ``paper`` preset); with
``loop.backtrack_to: sweep`` the robot goes straight to the sweep's nearest frontiers by path
instead of back to a decision point. The loop stops as ``complete`` when no frontier is left on
the map (or the final sweep found none reachable, or none worth the drive without
``loop.sweep_leftovers``), and as ``frontiers_left``
when it stops by its own rule with frontiers left that it never drove toward (none near the robot
or a live decision point, and no final sweep: the ``paper`` preset).

Every goal the robot drives to is counted by how it was chosen (``goals`` in result.json): by the
selector at a decision point (``decision_point``, or ``sweep_decision`` at a final sweep), as the
only candidate (``single``), by the final sweep handing one candidate (``sweep``), or by
backtracking to a decision point (``backtrack``). ``selector_share`` is the selector's part.

A simulated robot (``ports.Forkable``) lets a privileged selector continue copies of the episode
after each candidate (``DecisionContext.simulate``, used by the ``rollout`` reference;
:mod:`.frontier_lookahead`).
"""

from __future__ import annotations

import copy
import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import cv2
import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from vlmexplore.core.config import Config
from vlmexplore.core.errors import EpisodeStop, UserError
from vlmexplore.core.frontiers import RawFrontier, filter_frontiers, find_frontiers
from vlmexplore.core.grid import FREE, OccupancyGrid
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
from vlmexplore.methods.frontier_departures import SEEN_CHECK_M, Departures, SeenCheck, Sweep
from vlmexplore.methods.frontier_lookahead import simulate
from vlmexplore.nav.costmap import Costmap
from vlmexplore.nav.planner import Planner
from vlmexplore.runner.events import Backtrack, BlacklistAll, Decision, DecisionPointRemoved, NavDone
from vlmexplore.runner.record import GOAL_KINDS, SELECTOR_KINDS, EpisodeRecorder, StopCheck, frontier_summary
from vlmexplore.runner.terminations import COMPLETE, FRONTIERS_LEFT, STUCK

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


def goal_shares(goals: dict[str, int]) -> float | None:
    """The share of goals the selector chose (None when no goal was driven to)."""
    total = sum(goals.values())
    return sum(goals.get(k, 0) for k in SELECTOR_KINDS) / total if total else None


@dataclass
class _Backtrack:
    point: tuple[float, float]
    yaw: float | None


class PathLengths:
    """The candidates' path lengths at a decision, computed on first ask (``ctx.path_distances``)
    or given when already known; ``known`` says whether anyone needed them."""

    def __init__(self, compute: Callable[[], list[float]], given: list[float] | None = None) -> None:
        self.compute = compute
        self.lengths = None if given is None else list(given)

    @property
    def known(self) -> bool:
        return self.lengths is not None

    def __call__(self) -> list[float]:
        if self.lengths is None:
            self.lengths = self.compute()
        return self.lengths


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
        self._trajectory_xy = np.empty((0, 2))  # its first points as an array (never written in place)
        self.vertices: list[tuple[float, float]] = []  # scan positions, in order (the code's graph)
        self.all_frontiers: list[RawFrontier] = []  # every frontier the last search detected on its map
        self._last_scan: tuple[float, float] | None = None
        self.decision_points_seen = 0
        self.goals: dict[str, int] = dict.fromkeys(GOAL_KINDS, 0)
        self.failures = 0
        self.iterations = 0
        self.started = False
        self.forked = False  # True in a copy made for a privileged look-ahead
        self.departures = Departures(cfg, self._frontiers, self._planner)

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
            return STUCK
        p = self._note_pose(robot)
        if self._last_scan is None or math.hypot(p.x - self._last_scan[0], p.y - self._last_scan[1]) > cfg.loop.rescan_min_move_m:
            if cfg.loop.scan_on_goal:
                self.scan(robot, rec)
                p = self._note_pose(robot)
        grid = robot.occupancy()
        cands, dists = self.departures.candidates(robot, grid, p.x, p.y)
        rec.frontiers = cands
        if not cands:
            # 0 frontiers: back to the nearest decision point that is still alive, or stop.
            target = self._backtrack_target(robot, rec, grid, p)
            if target is None:
                return self._finished(rec, grid, p)
            if isinstance(target, _Backtrack):
                self._backtrack(robot, rec, stop, p, target)
            elif len(target.frontiers) == 1:
                f = target.frontiers[0]
                n = rec.decisions + 1
                rec.write(Decision(t=robot.now(), pose=[p.x, p.y, p.yaw], kind="sweep",
                                      candidates=[frontier_summary(f)], choice=0, reason="final_sweep",
                                      selector="sweep"))
                self._goto_frontier(robot, rec, stop, grid, f, n, "sweep")
            else:
                self._decide(robot, rec, stop, p, grid, target.frontiers, "sweep_decision")
        elif len(cands) == 1:
            # 1 frontier: go there.
            n = rec.decisions + 1
            rec.write(Decision(t=robot.now(), pose=[p.x, p.y, p.yaw], kind="single",
                                  candidates=[frontier_summary(cands[0])], choice=0,
                                  reason="only_frontier", selector="none"))
            res = self._goto_frontier(robot, rec, stop, grid, cands[0], n, "single")
            self._outcome(n, p, cands, 0, res)
        else:
            # 2+ frontiers: a decision point (one per place), and the selector chooses.
            if not any(math.hypot(q[0] - p.x, q[1] - p.y) < cfg.loop.dp_merge_radius_m for q in self.dps.points):
                self.dps.push((p.x, p.y))
            self.decision_points_seen += 1
            rec.decision_points = list(self.dps.points)
            self._decide(robot, rec, stop, p, grid, cands, "decision_point", dists)
        if self.failures >= cfg.loop.max_consecutive_failures:
            return STUCK
        return None

    def _finished(self, rec: EpisodeRecorder, grid: OccupancyGrid, p: Pose) -> str:
        """No candidate and no decision point left: ``complete`` when no frontier is left on the
        map either, or when the final sweep weighed those left (none reachable, or none worth the
        drive without ``loop.sweep_leftovers``); ``frontiers_left`` when frontiers are left that the loop never drove toward (no
        final sweep: the paper's code). ``frontiers_left`` in result.json counts them."""
        left = self.frontiers_left(grid, p)
        rec.extra["frontiers_left"] = left
        return FRONTIERS_LEFT if left and not self.cfg.loop.final_sweep else COMPLETE

    def frontiers_left(self, grid: OccupancyGrid, p: Pose) -> int:
        """Frontiers the last search found on ``grid``, at any distance, that are not blacklisted
        and not known to be worth nothing (nothing is computed, counted or cached for this)."""
        fcfg = self.cfg.frontier
        retarget = fcfg.min_contour_points if fcfg.retarget_blacklisted else 0
        return len(filter_frontiers(self.all_frontiers, p.x, p.y, math.inf, len(self.all_frontiers),
                                    self.blacklist.contains, fcfg.distance_to, retarget,
                                    self.departures.known_worthless(grid)))

    # -- scan, detect, drive ----------------------------------------------------------------
    def scan(self, robot: Robot, rec: EpisodeRecorder) -> None:
        """The paper's 360-degree scan: nine 40-degree turns (``loop.scan_turns``, ``scan_step_deg``)."""
        step = math.radians(self.cfg.loop.scan_step_deg)
        for _ in range(self.cfg.loop.scan_turns):
            robot.rotate(step)
        p = robot.pose()
        self._last_scan = (p.x, p.y)
        self.vertices.append((p.x, p.y))
        rec.scan_point(p.x, p.y)

    def _frontiers(self, grid: OccupancyGrid, x: float, y: float, radius: float | None = None,
                   limit: int | None = None) -> list[Frontier]:
        """The paper's frontiers at (x, y): contours of more than ``frontier.min_contour_points``
        points within ``radius`` (default ``frontier.max_distance_m``), nearest first, blacklisted
        goals dropped, at most ``limit`` (default ``frontier.max_frontiers``)."""
        fcfg = self.cfg.frontier
        if limit is not None:
            fcfg = replace(fcfg, max_frontiers=limit)
        cands, raw = find_frontiers(grid, x, y, fcfg, self.blacklist.contains, max_distance_m=radius,
                                    is_worthless=self.departures.worthless(grid))
        self.all_frontiers = raw  # every frontier of this map (radius and blacklist do not change it)
        return cands

    def _planner(self, robot: Robot) -> Planner:
        return Planner(Costmap.for_nav(robot.occupancy(), self.cfg.sim.robot_radius_m, self.cfg.nav))

    def _note_pose(self, robot: Robot, min_step_m: float = 1e-3) -> Pose:
        p = robot.pose()
        if not self.trajectory or math.hypot(p.x - self.trajectory[-1][0], p.y - self.trajectory[-1][1]) > min_step_m:
            self.trajectory.append((p.x, p.y))
        return p

    def _navigate(self, robot: Robot, stop: StopCheck, x: float, y: float, yaw: float | None,
                  seen: SeenCheck | None = None) -> NavResult:
        """Drive to (x, y); ``seen`` (asked every ``SEEN_CHECK_M`` of driving) ends the drive early,
        as ``cancelled``, when it says so."""
        step = self.cfg.sim.trajectory_log_every_m
        next_check = robot.odometer() + SEEN_CHECK_M

        def monitor() -> bool:
            nonlocal next_check
            self._note_pose(robot, step)
            if stop() is not None:
                return True
            if seen is not None and robot.odometer() >= next_check:
                next_check = robot.odometer() + SEEN_CHECK_M
                return seen.check()
            return False

        res = robot.navigate(x, y, yaw, monitor)
        self._note_pose(robot)
        return res

    def _goto_frontier(self, robot: Robot, rec: EpisodeRecorder, stop: StopCheck, grid: OccupancyGrid,
                       f: Frontier, decision_no: int, kind: str) -> NavResult:
        yaw = facing_unknown_yaw(grid, f) if self.cfg.loop.face_frontier_yaw else None
        rec.goal = f.goal
        self.goals[kind] += 1
        seen = self.departures.seen_check(robot, f.goal)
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
        rec.write(NavDone(decision=decision_no, goal=list(f.goal), success=res.success, reason=reason,
                          distance_m=res.distance_m, duration_s=res.duration_s, t=robot.now()))
        self.failures = self.failures + 1 if not res.success else 0
        return res

    # -- decisions --------------------------------------------------------------------------
    def _decide(self, robot: Robot, rec: EpisodeRecorder, stop: StopCheck, p: Pose, grid: OccupancyGrid,
                cands: list[Frontier], kind: str, dists: list[float] | None = None) -> None:
        """Ask the selector among 2+ candidates, record the decision, then act on it. ``dists``:
        the candidates' path lengths when already known (what ``ctx.path_distances()`` returns)."""
        n = rec.decisions + 1
        lengths = PathLengths(lambda: self._planner(robot).path_lengths(
            (p.x, p.y), [f.goal for f in cands], snap_m=self.cfg.nav.goal_snap_m), dists)
        ctx = self._context(robot, rec, n, p, grid, cands, kind, lengths)
        choice = self._choose(ctx)
        if choice.latency_s > 0:
            robot.wait(choice.latency_s)
        rec.add_vlm(choice.calls, choice.latency_s, choice.tokens_in, choice.tokens_out, choice.fallback)
        rec.write(Decision(
            t=robot.now(), pose=[p.x, p.y, p.yaw], kind=kind, candidates=[frontier_summary(f) for f in cands],
            choice=choice.index, reason=choice.reason, selector=self.selector.name, latency_s=choice.latency_s,
            tokens_in=choice.tokens_in, tokens_out=choice.tokens_out, calls=choice.calls, fallback=choice.fallback,
            reasoning=choice.reasoning[:2000],
            path_distances=lengths() if lengths.known else None,  # only when asked for, or known already
            events=choice.events or None, record=choice.record))
        self.act(robot, rec, stop, p, grid, cands, choice.index, n, kind)

    def _context(self, robot: Robot, rec: EpisodeRecorder, step: int, pose: Pose, grid: OccupancyGrid,
                 cands: list[Frontier], kind: str, lengths: PathLengths) -> DecisionContext:
        def capture(i: int) -> np.ndarray:
            g = cands[i].goal
            return robot.capture_rgb(math.atan2(g[1] - pose.y, g[0] - pose.x))

        look_ahead = None
        if isinstance(robot, Forkable) and not self.forked:
            def look_ahead(i: int, base: Selector, target: float = 0.99, horizon_m: float = 0.0) -> Continuation:
                return simulate(self, robot, rec, grid, pose, cands, i, kind, base, target, horizon_m)

        return DecisionContext(
            step=step, pose=pose, grid=grid, frontiers=cands,
            trajectory=self._trajectory_array(),
            scan_points=list(rec.scan_points), decision_points=list(self.dps.points),
            blacklist=list(self.blacklist.points), history=list(self.history), rng=self.rng,
            robot_radius_m=self.cfg.sim.robot_radius_m, capture=capture, path_distances=lengths,
            simulate=look_ahead, kind=kind,
            all_frontiers=[Frontier(-1, r.goal, r.centroid, r.points, r.size, pose.dist(*r.goal))
                           for r in self.all_frontiers],
        )

    def _trajectory_array(self) -> np.ndarray:
        """The driven path as an (N, 2) array of its own; only the points added since the last
        call are converted (the path only grows)."""
        done = self._trajectory_xy
        n = done.shape[0]
        if len(self.trajectory) > n:
            done = np.concatenate([done, np.asarray(self.trajectory[n:], dtype=float).reshape(-1, 2)])
            self._trajectory_xy = done
        return done.copy()

    def act(self, robot: Robot, rec: EpisodeRecorder, stop: StopCheck, p: Pose, grid: OccupancyGrid,
            cands: list[Frontier], index: int, n: int, kind: str) -> None:
        """Go to the chosen candidate; an index that names none (an unreadable reply) blacklists them all."""
        if index < 0 or index >= len(cands):
            # The paper's rule for an unreadable reply: blacklist every visible frontier.
            for f in cands:
                self.blacklist.add(f.goal)
            rec.blacklist = list(self.blacklist.points)
            rec.write(BlacklistAll(decision=n, goals=[list(f.goal) for f in cands]))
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

    # -- backtracking -----------------------------------------------------------------------
    def _backtrack_target(self, robot: Robot, rec: EpisodeRecorder, grid: OccupancyGrid,
                          p: Pose) -> _Backtrack | Sweep | None:
        """The nearest decision point with a frontier still near it (dead ones are removed), or,
        with none left, what the final sweep offers (None: nothing, the loop stops)."""
        lcfg = self.cfg.loop
        by_distance = self.dps.by_distance(p.x, p.y)  # the paper: Euclidean, nearest first
        order = self.departures.order(robot, p, by_distance) if lcfg.backtrack_to == "decision_point" else []
        for dp in order:
            if math.hypot(dp[0] - p.x, dp[1] - p.y) < lcfg.dp_merge_radius_m or not self.departures.alive(robot, grid, dp):
                # Dead (no frontier left near it), or we are standing on it and see none: remove.
                self.dps.remove(dp)
                rec.write(DecisionPointRemoved(point=list(dp), t=robot.now()))
                continue
            yaw = self._graph_yaw(p, dp) if lcfg.backtrack_via_graph else None
            if lcfg.backtrack_pop_picked:  # the paper's code pops the decision point it goes to
                self.dps.remove(dp)
            rec.decision_points = list(self.dps.points)
            return _Backtrack(dp, yaw)
        rec.decision_points = list(self.dps.points)
        return self.departures.sweep(robot, rec, grid, p, self.blacklist.add)

    def _graph_yaw(self, p: Pose, dp: tuple[float, float]) -> float | None:
        """The paper's code drives to a decision point along the graph of visited vertices (scan
        positions, consecutive ones linked), arriving with the yaw of the path's last edge."""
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
        rec.write(Backtrack(to=list(point), t=robot.now(), pose=[p.x, p.y, p.yaw], decision_points=len(self.dps)))
        self.goals["backtrack"] += 1
        res = self._navigate(robot, stop, point[0], point[1], target.yaw)
        if res.reason == "cancelled":
            return
        if not res.success and point in self.dps.points:
            # Unreachable decision point: drop it rather than retry forever.
            self.dps.remove(point)
            rec.write(DecisionPointRemoved(point=list(point), reason=res.reason, t=robot.now()))
        rec.decision_points = list(self.dps.points)
        self.failures = self.failures + 1 if not res.success else 0

    # -- a copy for the privileged look-ahead (frontier_lookahead.py) -----------------------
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
        new.departures = self.departures.fork(new._frontiers, new._planner)
        return new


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
            rec.extra["frontiers_skipped_small"] = self.loop.departures.skipped_small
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
