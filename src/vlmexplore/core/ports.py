"""The interfaces between the exploration core and the outside world.

The core (frontiers, memory, explorer, selectors) only ever sees these types. A simulator,
a ROS node or a user's own robot implements :class:`Robot`; a selector implements
:class:`Selector`. Nothing here imports a simulator, a VLM vendor or ROS.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal, Protocol, get_args, runtime_checkable

import numpy as np

from vlmexplore.core.grid import OccupancyGrid


@dataclass(frozen=True)
class Pose:
    """A planar pose in the world (map) frame, REP 103: metres, yaw in radians CCW from +x."""

    x: float
    y: float
    yaw: float

    def dist(self, x: float, y: float) -> float:
        return math.hypot(x - self.x, y - self.y)

    def bearing(self, x: float, y: float) -> float:
        return math.atan2(y - self.y, x - self.x)


NavReason = Literal["reached", "no_path", "no_progress", "timeout", "cancelled", "blocked", "rejected"]
NAV_REASONS: tuple[str, ...] = get_args(NavReason)


@dataclass
class NavResult:
    """What a navigate() call ended with."""

    success: bool
    reason: NavReason
    distance_m: float = 0.0  # distance driven during this call (true pose in simulation)
    duration_s: float = 0.0  # robot time spent

    def __post_init__(self) -> None:
        if self.reason not in NAV_REASONS:
            raise ValueError(f"NavResult.reason must be one of {', '.join(NAV_REASONS)}, got {str(self.reason)[:60]!r}")


# Called by Robot.navigate at every control step; returning True cancels the goal.
NavMonitor = Callable[[], bool]


@runtime_checkable
class Robot(Protocol):
    """What the exploration core needs of any robot (simulated, ROS, or a user's own)."""

    def pose(self) -> Pose:
        """Current pose in the map frame."""
        ...

    def occupancy(self) -> OccupancyGrid:
        """The robot's current occupancy map (-1 unknown, 0 free, 100 occupied)."""
        ...

    def rotate(self, angle_rad: float) -> None:
        """Turn in place by a relative angle (positive CCW), sensing along the way."""
        ...

    def capture_rgb(self, yaw: float) -> np.ndarray:
        """Turn in place to face absolute ``yaw`` and return an RGB image (H, W, 3) uint8."""
        ...

    def navigate(
        self, x: float, y: float, yaw: float | None = None, monitor: NavMonitor | None = None
    ) -> NavResult:
        """Drive to (x, y) [and yaw], planning on the current map; blocks until done or failed."""
        ...

    def wait(self, seconds: float) -> None:
        """Account for ``seconds`` the robot stood still (for example while a VLM answered).

        The simulator advances its clock; a real robot's clock already ran, so it returns at once."""
        ...

    def now(self) -> float:
        """Seconds of robot time since the episode started (simulated time in the simulator)."""
        ...

    def odometer(self) -> float:
        """Metres driven since the episode started (from the true pose in the simulator)."""
        ...


@runtime_checkable
class Forkable(Protocol):
    """A robot whose whole state can be copied, with privileged coverage: the simulator.

    Only privileged references (the ``rollout`` selector, the oracle) use it; the core never needs it."""

    def fork(self) -> Robot:
        """An independent copy (pose, maps, coverage, clock, random state); the original is untouched."""
        ...

    def coverage(self) -> float:
        """Ground-truth coverage in [0, 1]."""
        ...


@runtime_checkable
class MobileBase(Protocol):
    """The low-level base a path follower drives (the simulator implements it)."""

    def pose(self) -> Pose: ...

    def occupancy(self) -> OccupancyGrid: ...

    def map_version(self) -> int:
        """Increments whenever the occupancy map changes."""
        ...

    def drive(self, v: float, w: float, duration: float) -> bool:
        """Command linear ``v`` (m/s) and angular ``w`` (rad/s) for ``duration`` s, clipped to the
        robot's limits; returns False if the motion was stopped early by a collision."""
        ...

    def now(self) -> float: ...

    def odometer(self) -> float: ...


@dataclass(frozen=True)
class Frontier:
    """A candidate frontier as the selector sees it."""

    index: int  # the number drawn on the map and used in the prompt (0..n-1)
    goal: tuple[float, float]  # world point on the frontier (moment centroid snapped onto it)
    centroid: tuple[float, float]  # moment centroid of the contour (may lie off the frontier)
    points: np.ndarray  # (N, 2) world (x, y) of the contour points
    size: int  # number of contour points
    distance_m: float  # Euclidean distance from the robot used by the filter (to the goal, or the nearest point)


@dataclass
class DecisionRecord:
    """An earlier decision and how it turned out (for selectors that remember)."""

    step: int
    pose: Pose
    n_candidates: int
    choice: int
    goal: tuple[float, float]
    outcome: str = ""  # NavResult.reason once known


@dataclass
class Continuation:
    """How a forked copy of an episode went on after one choice (privileged, simulation only).

    ``trace`` holds (metres driven since the fork, coverage) each time coverage grew, starting with
    (0, coverage at the fork); ``termination`` is why the copy stopped (``target`` when it reached
    the target coverage, ``horizon`` at the distance cap, or the loop's own termination)."""

    choice: int
    trace: list[tuple[float, float]]
    distance_m: float  # metres driven by the copy in all
    time_s: float  # robot seconds the copy ran
    termination: str

    @property
    def final_coverage(self) -> float:
        return self.trace[-1][1] if self.trace else 0.0

    def distance_to(self, coverage: float) -> float:
        """Metres after the fork at which coverage first reached ``coverage`` (inf if never)."""
        for d, c in self.trace:
            if c >= coverage - 1e-9:
                return d
        return math.inf


@dataclass
class DecisionContext:
    """Everything a selector may use to pick a frontier at a decision point."""

    step: int
    pose: Pose
    grid: OccupancyGrid
    frontiers: list[Frontier]
    trajectory: np.ndarray  # (N, 2) world xy of the path so far
    scan_points: list[tuple[float, float]]  # where 360-degree scans were made
    decision_points: list[tuple[float, float]]
    blacklist: list[tuple[float, float]]
    history: list[DecisionRecord]
    rng: np.random.Generator
    robot_radius_m: float
    capture: Callable[[int], np.ndarray]  # image facing frontier i (the robot turns toward it)
    path_distances: Callable[[], list[float]]  # path length on the current map to each frontier goal
    # Privileged, simulation only: continue a copy of the whole episode after choosing frontier i
    # (see Continuation); None on a real robot. Used by the ``rollout`` reference selector.
    simulate: Callable[..., Continuation] | None = None
    # Every frontier the detector kept (the candidates among them), drawn on the VLM's map.
    all_frontiers: list[Frontier] = field(default_factory=list)
    # A prepared prompt map (the offline decision benchmark replays recorded ones): drawn maps use it as is.
    map_image: np.ndarray | None = None
    # "decision_point" (2+ frontiers near) or "sweep_decision" (the final sweep's nearest candidates)
    kind: str = "decision_point"


@dataclass
class Choice:
    """A selector's answer and what it cost."""

    index: int
    reason: str  # short machine-readable reason: "nearest", "vlm", "fallback:parse", ...
    reasoning: str = ""  # free text (a VLM's explanation)
    latency_s: float = 0.0  # seconds the robot waited for this answer
    tokens_in: int = 0
    tokens_out: int = 0
    calls: int = 0  # provider requests made
    fallback: bool = False
    events: list[dict[str, Any]] = field(default_factory=list)  # faults, retries, corrective turns
    record: dict[str, Any] = field(default_factory=dict)  # extra fields for this decision's line in decisions.jsonl


@runtime_checkable
class Selector(Protocol):
    """Picks one frontier at a decision point."""

    name: str

    def choose(self, ctx: DecisionContext) -> Choice: ...

    def outcome(self, record: DecisionRecord) -> None:
        """Told how the last choice turned out (after navigation)."""
        ...

    def close(self) -> None: ...
