"""A scripted robot for unit tests of the exploration loop: no simulator, no sensing.

:class:`ScriptedRobot` implements the :class:`~vlmexplore.core.ports.Robot` port on a hand-made
:class:`OccupancyGrid`. The map changes only when the test says so: a rule can reveal a region
when the robot reaches a point, and another can make navigation to a point fail with a given
reason. Every rotate / navigate / capture call is recorded in ``calls``; the clock and odometer
advance with each motion (straight lines at ``speed_mps``, turns at ``yaw_rate_rps``).

:func:`pocket` puts a small unknown square in free space: the ring of free cells around it is one
frontier whose goal lies next to the square, so a test places frontiers where it wants them.

With ``stalls`` the robot makes no headway (a follower that cannot get past something the map
does not show): ``navigate`` lets the clock run, asks the monitor every ``stall_step_s``, and
ends only when the monitor ends the drive.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from vlmexplore.core.grid import FREE, OCCUPIED, UNKNOWN, OccupancyGrid
from vlmexplore.core.ports import NavMonitor, NavResult, Pose
from vlmexplore.runner.record import EpisodeRecorder

if TYPE_CHECKING:
    from vlmexplore.core.ports import NavReason

Point = tuple[float, float]
Box = tuple[float, float, float, float]  # x0, y0, x1, y1 in metres


def walled_grid(width_m: float = 6.0, height_m: float = 6.0, resolution: float = 0.1) -> OccupancyGrid:
    """A known, free rectangle with a one-cell occupied border; origin at (0, 0)."""
    h, w = int(round(height_m / resolution)), int(round(width_m / resolution))
    data = np.full((h, w), FREE, dtype=np.int8)
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = OCCUPIED
    return OccupancyGrid(data, resolution, (0.0, 0.0, 0.0))


def fill(grid: OccupancyGrid, box: Box, value: int) -> None:
    """Set every cell whose centre lies in ``box`` to ``value`` (FREE, OCCUPIED or UNKNOWN)."""
    x0, y0, x1, y1 = box
    res, (ox, oy, _) = grid.resolution, grid.origin
    eps = 1e-6
    c0, c1 = math.ceil((x0 - ox) / res - 0.5 - eps), math.floor((x1 - ox) / res - 0.5 + eps)
    r0, r1 = math.ceil((y0 - oy) / res - 0.5 - eps), math.floor((y1 - oy) / res - 0.5 + eps)
    grid.data[max(r0, 0):max(r1 + 1, 0), max(c0, 0):max(c1 + 1, 0)] = value


def pocket(grid: OccupancyGrid, x: float, y: float, cells: int = 1) -> Box:
    """An unknown square of (2 * cells + 1)^2 cells around the cell holding (x, y); returns its box.

    The free ring around it is one frontier, with its goal on the ring (``cells + 1`` cells from
    the centre). Revealing the box (``fill(grid, box, FREE)``) removes the frontier."""
    r, c = grid.world_to_cell(x, y)
    cx, cy = grid.cell_to_world(r, c)
    half = cells * grid.resolution
    box = (cx - half, cy - half, cx + half, cy + half)
    fill(grid, box, UNKNOWN)
    return box


@dataclass
class Reveal:
    """On reaching a point within ``radius_m`` of ``at``, set ``box`` to ``value`` (once)."""

    at: Point
    box: Box
    value: int = FREE
    radius_m: float = 0.3
    done: bool = False


@dataclass
class Failure:
    """Navigation to a point within ``radius_m`` of ``at`` fails with ``reason``, ``times`` times."""

    at: Point
    reason: NavReason = "no_path"
    radius_m: float = 0.3
    times: int = 1_000_000


@dataclass
class ScriptedRobot:
    grid: OccupancyGrid
    start: Pose = field(default_factory=lambda: Pose(1.0, 1.0, 0.0))
    speed_mps: float = 0.5
    yaw_rate_rps: float = 1.0
    fail_all: NavReason | None = None  # every navigation fails with this reason
    stalls: bool = False  # navigate never moves the robot; it returns when the monitor ends the drive
    stall_step_s: float = 0.5
    reveals: list[Reveal] = field(default_factory=list)
    failures: list[Failure] = field(default_factory=list)
    calls: list[tuple[str, tuple[float, ...]]] = field(default_factory=list)
    clock_s: float = 0.0
    driven_m: float = 0.0

    def __post_init__(self) -> None:
        self._pose = self.start

    # -- scripting ---------------------------------------------------------------------------
    def reveal_on_reach(self, at: Point, box: Box, value: int = FREE, radius_m: float = 0.3) -> None:
        self.reveals.append(Reveal(at, box, value, radius_m))

    def fail_at(self, at: Point, reason: NavReason = "no_path", radius_m: float = 0.3, times: int = 1_000_000) -> None:
        self.failures.append(Failure(at, reason, radius_m, times))

    def navigations(self) -> list[Point]:
        """The (x, y) of every navigate() call, in order."""
        return [(c[1][0], c[1][1]) for c in self.calls if c[0] == "navigate"]

    def count(self, kind: str) -> int:
        return sum(1 for c in self.calls if c[0] == kind)

    # -- the Robot port ----------------------------------------------------------------------
    def pose(self) -> Pose:
        return self._pose

    def occupancy(self) -> OccupancyGrid:
        return self.grid.copy()

    def rotate(self, angle_rad: float) -> None:
        self.calls.append(("rotate", (angle_rad,)))
        self._turn_to(self._pose.yaw + angle_rad)

    def capture_rgb(self, yaw: float) -> np.ndarray:
        self.calls.append(("capture", (yaw,)))
        self._turn_to(yaw)
        return np.zeros((8, 8, 3), dtype=np.uint8)

    def navigate(self, x: float, y: float, yaw: float | None = None, monitor: NavMonitor | None = None) -> NavResult:
        self.calls.append(("navigate", (x, y)))
        if monitor is not None and monitor():
            return NavResult(False, "cancelled")
        reason: NavReason | None = self.fail_all
        for f in self.failures:
            if reason is None and f.times > 0 and math.hypot(x - f.at[0], y - f.at[1]) <= f.radius_m:
                f.times -= 1
                reason = f.reason
        if reason is not None:
            return NavResult(False, reason)
        if self.stalls:
            while monitor is not None:
                self.clock_s += self.stall_step_s
                if monitor():
                    return NavResult(False, "cancelled")
            return NavResult(False, "no_progress")
        d = self._pose.dist(x, y)
        t = d / self.speed_mps
        self.clock_s += t
        self.driven_m += d
        self._pose = Pose(x, y, self._pose.yaw if yaw is None else yaw)
        for r in self.reveals:
            if not r.done and math.hypot(x - r.at[0], y - r.at[1]) <= r.radius_m:
                fill(self.grid, r.box, r.value)
                r.done = True
        return NavResult(True, "reached", distance_m=d, duration_s=t)

    def wait(self, seconds: float) -> None:
        self.clock_s += seconds

    def now(self) -> float:
        return self.clock_s

    def odometer(self) -> float:
        return self.driven_m

    def _turn_to(self, yaw: float) -> None:
        turn = math.atan2(math.sin(yaw - self._pose.yaw), math.cos(yaw - self._pose.yaw))
        self.clock_s += abs(turn) / self.yaw_rate_rps
        self._pose = Pose(self._pose.x, self._pose.y, math.atan2(math.sin(yaw), math.cos(yaw)))


def run_recorded(method: Any, robot: ScriptedRobot, out_dir: Path, until_s: float,
                 reason: str = "stuck") -> tuple[str, list[dict[str, Any]]]:
    """Run a strategy on ``robot``, recording to ``out_dir``; the stop rule answers ``reason``
    after ``until_s`` of robot time. Returns the termination and the lines of decisions.jsonl."""
    rec = EpisodeRecorder(out_dir=out_dir)
    rec.open()
    got = method.run(robot, rec, lambda: reason if robot.now() > until_s else None)
    rec.close()
    return got, [json.loads(x) for x in (out_dir / "decisions.jsonl").read_text().splitlines()]
