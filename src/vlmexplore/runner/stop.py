"""The stop rule of an episode: ``cfg.limits`` and the stall rule, one object for every runner.

A :class:`StopRule` is the ``stop()`` a strategy calls between goals and while it drives. Each
call checks, in this order:

1. ``interrupted`` (the ROS node shutting down);
2. the stall rule: ``stuck`` when the progress measure (the simulator's coverage; on ROS the known
   free area) has not grown by ``min_gain`` within ``limits.stall_s`` of robot time (0 = off);
3. ``max_distance``: the robot's odometer reached ``limits.max_distance_m``;
4. ``max_time``: robot time reached ``limits.max_sim_time_s``, or wall time ``limits.max_wall_time_s``
   (``wall_clock=None``: no wall-time limit);
5. ``max_decisions``: the recorder counted ``limits.max_decisions`` decisions (``decisions=None``:
   not counted).

A privileged look-ahead (a forked copy of a simulated episode) stops by the same rule on the
copy's robot, without the wall-time and decision limits of the episode it looks ahead from.

Everything but the wall-time limit reads robot time and robot state only, at every call, so the
same seed and config stop at the same point on a fast machine and on a loaded one. A progress
display is not part of it (see :mod:`vlmexplore.runner.progress`).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Protocol

from vlmexplore.core.config import LimitsConfig
from vlmexplore.runner.terminations import INTERRUPTED, MAX_DECISIONS, MAX_DISTANCE, MAX_TIME, STUCK

COVERAGE_MIN_GAIN = 0.001  # the stall rule's "grew": 0.1 % coverage


class Odometry(Protocol):
    def now(self) -> float: ...

    def odometer(self) -> float: ...


def _perf_counter() -> float:
    return time.perf_counter()


class StopRule:
    """``stop()`` for one episode (see the module docstring). Build it just before the episode runs."""

    def __init__(
        self,
        limits: LimitsConfig,
        robot: Odometry,
        decisions: Callable[[], int] | None,
        progress: Callable[[], float] | None = None,
        min_gain: float = COVERAGE_MIN_GAIN,
        interrupted: Callable[[], bool] | None = None,
        wall_clock: Callable[[], float] | None = _perf_counter,
    ) -> None:
        self.limits = limits
        self.robot = robot
        self.decisions = decisions
        self.progress = progress
        self.min_gain = min_gain
        self.interrupted = interrupted
        self.wall_clock = wall_clock
        self.t_wall0 = wall_clock() if wall_clock is not None else 0.0
        self.best = progress() if progress is not None else 0.0  # best progress so far ...
        self.best_t = robot.now()  # ... and the robot time it was reached

    def restart_stall_clock(self) -> None:
        """Count the stall time from now (after the user held the robot: ROS pause/resume)."""
        self.best_t = self.robot.now()

    def wall_elapsed(self) -> float:
        return self.wall_clock() - self.t_wall0 if self.wall_clock is not None else 0.0

    def __call__(self) -> str | None:
        if self.interrupted is not None and self.interrupted():
            return INTERRUPTED
        lim = self.limits
        now = self.robot.now()
        if self.progress is not None:
            value = self.progress()
            if value >= self.best + self.min_gain:
                self.best, self.best_t = value, now
            elif lim.stall_s > 0 and now - self.best_t > lim.stall_s:
                return STUCK  # e.g. explore_lite switching between two goals for ever
        if self.robot.odometer() >= lim.max_distance_m:
            return MAX_DISTANCE
        if now >= lim.max_sim_time_s or (self.wall_clock is not None and self.wall_elapsed() >= lim.max_wall_time_s):
            return MAX_TIME
        if self.decisions is not None and self.decisions() >= lim.max_decisions:
            return MAX_DECISIONS
        return None
