"""The Strategy port: a whole exploration method (the paper's loop or a baseline).

Also what the baselines share: :func:`initial_spin` (the 360-degree scan), :class:`PeriodicReplan`
(the navigate monitor that re-plans every so many seconds of robot time and cancels the drive
when the plan changes), :func:`record_blacklist`, :class:`ProgressWatch` (a baseline's own rule
against pursuing goals that give nothing) and :class:`StallReport` (why the stall rule ended an
episode). Grid operations live in :mod:`vlmexplore.nav.gridops`, the planner's cells in
:func:`vlmexplore.nav.planner.plannable_field`, the tour solver in :mod:`vlmexplore.nav.tsp`.
"""

from __future__ import annotations

import collections
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Generic, Protocol, TypeVar, runtime_checkable

import numpy as np

from vlmexplore.core.config import Config
from vlmexplore.core.grid import OccupancyGrid
from vlmexplore.core.ports import Pose, Robot
from vlmexplore.runner.events import Blacklisted, Stuck
from vlmexplore.runner.record import EpisodeRecorder, StopCheck
from vlmexplore.runner.terminations import MEANINGS, TERMINATIONS

__all__ = ["MEANINGS", "TERMINATIONS", "PeriodicReplan", "ProgressWatch", "StallReport", "Strategy", "initial_spin",
           "record_blacklist", "spin"]

T = TypeVar("T")


@runtime_checkable
class Strategy(Protocol):
    name: str

    def run(self, robot: Robot, rec: EpisodeRecorder, stop: StopCheck) -> str:
        """Explore until done; return the termination reason (one of ``TERMINATIONS``). Must call
        ``stop()`` often (at least between goals and via the navigate monitor) and return its reason
        when it is not None. A baseline returns ``complete`` when its own stop rule fires; the runner
        records that as ``no_frontiers``."""
        ...


def spin(robot: Robot, rec: EpisodeRecorder, turns: int, step_rad: float, stop: StopCheck) -> str | None:
    """The 360-degree scan: ``turns`` in-place turns of ``step_rad``. Returns a stop reason or None."""
    p = robot.pose()
    rec.scan_point(p.x, p.y)
    for _ in range(max(0, turns)):
        reason = stop()
        if reason is not None:
            return reason
        robot.rotate(step_rad)
    return stop()


def initial_spin(robot: Robot, rec: EpisodeRecorder, cfg: Config, stop: StopCheck) -> str | None:
    """A baseline's first scan, with the paper's turns (``loop.scan_turns`` of ``loop.scan_step_deg``)."""
    return spin(robot, rec, cfg.loop.scan_turns, math.radians(cfg.loop.scan_step_deg), stop)


class PeriodicReplan(Generic[T]):
    """A navigate monitor: ends the drive when ``stop()`` gives a reason (kept in ``stopped``) or
    when ``replan()``, asked every ``period_s`` of robot time, returns a new plan (kept in
    ``switch``); ``replan`` returns None to keep driving."""

    def __init__(self, robot: Robot, stop: StopCheck, period_s: float, replan: Callable[[], T | None]) -> None:
        self.robot = robot
        self.stop = stop
        self.period_s = period_s
        self.replan = replan
        self.next = robot.now() + period_s
        self.stopped: str | None = None
        self.switch: T | None = None

    def __call__(self) -> bool:
        reason = self.stop()
        if reason is not None:
            self.stopped = reason
            return True
        if self.robot.now() < self.next:
            return False
        self.next = self.robot.now() + self.period_s
        plan = self.replan()
        if plan is None:
            return False
        self.switch = plan
        return True


def record_blacklist(rec: EpisodeRecorder, method: str, point: tuple[float, float], why: str) -> None:
    """A baseline's blacklisted goal: drawn on ``map.png`` and one ``blacklist`` event."""
    rec.blacklist.append(point)
    rec.write(Blacklisted(method=method, point=list(point), reason=why))


class ProgressWatch:
    """A baseline's own rule against goals that give nothing, from what the method knows: its map
    and its pose, never the simulator's coverage.

    Progress is the map's known area (free or occupied cells) growing by ``min_gain_m2``, or the
    robot coming ``closer_m`` nearer to the target it kept since the previous look than it has
    been to that target since the map last grew (a target within ``same_m`` of an earlier one is
    the same target; coming nearer to a target just switched to is not progress). When neither happened for ``timeout_s`` of
    robot time, :meth:`update` returns the nearest target pursued in that time, and the clock
    starts again: the method blacklists it. A robot that switches between goals it never reaches, or idles at goals whose unknown
    it cannot see, then runs out of goals and stops by its own rule (``no_frontiers``) instead of
    running into the runner's stall rule (``stuck``). ``timeout_s`` 0 switches it off.

    Nearing a goal is progress only for so long: a robot whose goals keep moving (detections that
    come and go beside unknown cells no pose sees) comes nearer to one or another at every look
    and never reaches any. When the map's free area has not grown by ``stale_fraction`` for
    ``stale_s`` (:meth:`stale`), whatever the robot did, the method has seen no new space in that
    time and stops by its own rule, its goals given up (the runner's stall rule on the method's own
    map). ``stale_s`` 0 switches that off."""

    def __init__(self, timeout_s: float, min_gain_m2: float = 0.25, closer_m: float = 0.25, same_m: float = 0.3,
                 stale_s: float = 0.0, stale_fraction: float = 0.001) -> None:
        self.timeout_s = timeout_s
        self.stale_s = stale_s
        self.stale_fraction = stale_fraction
        self.grown_at = 0.0  # robot time of the free area's last growth by stale_fraction
        self.free_m2 = -math.inf
        self.min_gain_m2 = min_gain_m2
        self.closer_m = closer_m
        self.same_m = same_m
        self.since = 0.0
        self.known_m2 = -math.inf
        self.best: list[tuple[float, float, float]] = []  # (x, y, nearest distance since the map last grew)
        self.pursued: list[tuple[float, float]] = []  # targets since the last progress
        self.given_up = 0  # targets returned by update(), in all
        self.last: tuple[float, float] | None = None  # the target of the previous update

    def start(self, now: float, grid: OccupancyGrid) -> None:
        self.since = now
        self.grown_at = now
        self.free_m2 = _free_m2(grid)
        self.known_m2 = _known_m2(grid)
        self.best = []
        self.pursued = []

    def update(self, now: float, grid: OccupancyGrid, pose: Pose, target: tuple[float, float] | None) -> list[tuple[float, float]]:
        """Note the robot's state; the targets to give up (empty while there is progress)."""
        if self.timeout_s <= 0:
            return []
        progress = False
        known = _known_m2(grid)
        if known >= self.known_m2 + self.min_gain_m2:
            self.known_m2 = known
            self.best = []  # a new map: nearness counts from here
            progress = True
        if target is not None:
            progress |= self._closer(pose, target)
            if not any(math.hypot(target[0] - x, target[1] - y) < self.same_m for x, y in self.pursued):
                self.pursued.append(target)
        if progress:
            self.since = now
            self.pursued = [target] if target is not None else []
            return []
        if now - self.since <= self.timeout_s or not self.pursued:
            return []
        # one goal at a time, the nearest pursued: a robot that swaps between a near goal it never
        # gets to and a far one is turned round by the near one; the far one keeps its chance for
        # another ``timeout_s`` (two frontiers that turn the robot round can both be real)
        out = [min(self.pursued, key=lambda q: pose.dist(*q))]
        self.given_up += len(out)
        self.since = now
        self.pursued = [p for p in self.pursued if math.hypot(p[0] - out[0][0], p[1] - out[0][1]) >= self.same_m]
        return out

    def stale(self, now: float, grid: OccupancyGrid) -> bool:
        """True when the map's free area has not grown by ``stale_fraction`` of itself for
        ``stale_s`` of robot time."""
        if self.stale_s <= 0:
            return False
        free = _free_m2(grid)
        if free > self.free_m2 * (1.0 + self.stale_fraction):
            self.free_m2 = free
            self.grown_at = now
        return now - self.grown_at >= self.stale_s

    def _closer(self, pose: Pose, target: tuple[float, float]) -> bool:
        d = pose.dist(*target)
        kept = self.last is not None and math.hypot(target[0] - self.last[0], target[1] - self.last[1]) < self.same_m
        self.last = target
        for i, (x, y, best) in enumerate(self.best):
            if math.hypot(target[0] - x, target[1] - y) < self.same_m:
                # only a goal kept since the last look counts: a robot that swaps between far goals
                # comes nearer to one or the other at every swap without reaching any
                progress = kept and d <= best - self.closer_m
                if progress or (not kept and d < best):
                    self.best[i] = (x, y, d)
                return progress
        self.best.append((target[0], target[1], d))
        return False


def _free_m2(grid: OccupancyGrid) -> float:
    return float(np.count_nonzero(grid.free)) * grid.resolution * grid.resolution


def _known_m2(grid: OccupancyGrid) -> float:
    return float(np.count_nonzero(~grid.unknown)) * grid.resolution * grid.resolution


@dataclass
class _Goal:
    t: float
    target: tuple[float, float]
    why: str


class StallReport:
    """What a baseline did lately, to say in ``decisions.jsonl`` why the runner's stall rule
    (``limits.stall_s`` without new coverage) ended its episode as ``stuck``."""

    def __init__(self, method: str, window_s: float) -> None:
        self.method = method
        self.window_s = window_s
        self.goals: collections.deque[_Goal] = collections.deque(maxlen=5000)

    def note(self, t: float, target: tuple[float, float], why: str) -> None:
        self.goals.append(_Goal(t, target, why))

    def write(self, rec: EpisodeRecorder, now: float, state: str) -> None:
        """One ``stuck`` event: the decisions of the last stall window and ``state`` (what the
        method was doing when the rule fired)."""
        recent = [g for g in self.goals if g.t >= now - self.window_s]
        targets = {(round(g.target[0] * 2) / 2, round(g.target[1] * 2) / 2) for g in recent}
        switches = sum(g.why in ("replan_switch", "reassign_switch") for g in recent)
        if not recent:
            why = f"no new goal in the last {self.window_s:g} s: {state}"
        elif switches * 2 >= len(recent):
            why = (f"goal switching: {switches} of {len(recent)} goals in the last {self.window_s:g} s replaced the "
                   f"goal being driven to, among {len(targets)} targets, and none added coverage; {state}")
        else:
            why = (f"{len(recent)} goals in the last {self.window_s:g} s (among {len(targets)} targets) were reached "
                   f"or failed without adding coverage; {state}")
        rec.write(Stuck(method=self.method, reason=why, window_s=self.window_s, goals=len(recent), switches=switches,
                        targets=len(targets)))
