"""The lines of ``decisions.jsonl`` as types: one dataclass per kind of line, one serialisation.

A strategy builds these and hands them to the recorder (``EpisodeRecorder.decision`` /
``.event``), which writes :meth:`Line.to_json` as one JSON line. A field left at None is not
written (a decision without path lengths has no ``path_distances``); every other field is written
in the order the class declares it, an event's name first. The keys are what docs/evaluation.md
and the readers of episode folders (``eval``, ``report``, ``decisions``) read.

Decisions: :class:`Decision` (the paper's loop: at a decision point, the only frontier, a final
sweep) and :class:`BaselineDecision` (a baseline's goal choice). Events: :class:`NavDone` (a
drive to a frontier ended), :class:`BlacklistAll` (an unreadable reply), :class:`DecisionPointRemoved`,
:class:`Backtrack`, :class:`FinalSweep`, :class:`SweepUnreachable`, :class:`SweepNotWorth`,
:class:`Blacklisted` (a baseline's goal), :class:`Stopped` (a baseline's own stop rule) and
:class:`Stuck` (why the stall rule ended a baseline).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, ClassVar

from vlmexplore.core.ports import Frontier

Point = list[float]  # [x, y] in metres, as JSON writes it


@dataclass(kw_only=True)
class Line:
    """One line of decisions.jsonl."""

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if value is not None:
                out[f.name] = value
        return out


@dataclass(kw_only=True)
class Event(Line):
    """A line that is not a decision: ``{"event": NAME, ...}``."""

    NAME: ClassVar[str] = ""

    def to_json(self) -> dict[str, Any]:
        return {"event": self.NAME, **super().to_json()}


# -- decisions ------------------------------------------------------------------------------
@dataclass(kw_only=True)
class Candidate(Line):
    """A frontier as a decision lists it (rounded to the millimetre)."""

    index: int
    goal: Point
    size: int
    distance_m: float

    @classmethod
    def of(cls, f: Frontier) -> Candidate:
        return cls(index=f.index, goal=[round(f.goal[0], 3), round(f.goal[1], 3)], size=f.size,
                   distance_m=round(f.distance_m, 3))


@dataclass(kw_only=True)
class Decision(Line):
    """A goal of the paper's loop: ``kind`` is how it was chosen (``decision_point``,
    ``sweep_decision``, ``single``, ``sweep``); the selector's part (latency, tokens, reasoning,
    path lengths it asked for, its events and its own ``record``) only where a selector chose."""

    t: float
    pose: list[float]
    kind: str
    candidates: list[dict[str, Any]]
    choice: int
    reason: str
    selector: str
    latency_s: float | None = None
    tokens_in: int | None = None
    tokens_out: int | None = None
    calls: int | None = None
    fallback: bool | None = None
    reasoning: str | None = None
    path_distances: list[float] | None = None
    events: list[dict[str, Any]] | None = None
    record: dict[str, Any] = field(default_factory=dict)  # the selector's own keys, written last

    def to_json(self) -> dict[str, Any]:
        out = super().to_json()
        del out["record"]
        out.update(self.record)
        return out


@dataclass(kw_only=True)
class BaselineDecision(Line):
    """A baseline's goal choice: the method, the robot's pose, the candidates it weighed, then the
    method's own fields in its order (``fields``: counts, the choice, target, goal, reason)."""

    method: str
    pose: list[float]
    candidates: list[dict[str, Any]]
    fields: dict[str, Any] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        return {"method": self.method, "selector": self.method, "pose": self.pose, "candidates": self.candidates,
                **self.fields}


# -- the paper's loop -----------------------------------------------------------------------
@dataclass(kw_only=True)
class NavDone(Event):
    """A drive to a frontier goal ended: ``reason`` is the navigation's (``reached``, ``no_path``,
    ...) or ``seen_on_the_way``."""

    NAME: ClassVar[str] = "nav"
    decision: int
    goal: Point
    success: bool
    reason: str
    distance_m: float
    duration_s: float
    t: float


@dataclass(kw_only=True)
class BlacklistAll(Event):
    """The paper's rule for an unreadable reply: every candidate shown is blacklisted."""

    NAME: ClassVar[str] = "blacklist_all"
    decision: int
    goals: list[Point]


@dataclass(kw_only=True)
class DecisionPointRemoved(Event):
    """A decision point dropped: dead (no frontier near it), stood on, or unreachable (``reason``)."""

    NAME: ClassVar[str] = "dp_removed"
    point: Point
    reason: str | None = None
    t: float


@dataclass(kw_only=True)
class Backtrack(Event):
    NAME: ClassVar[str] = "backtrack"
    to: Point
    t: float
    pose: list[float]
    decision_points: int


@dataclass(kw_only=True)
class FinalSweep(Event):
    """The final sweep found ``candidates`` frontiers and offers ``offered`` of them."""

    NAME: ClassVar[str] = "final_sweep"
    candidates: int
    offered: int
    t: float


@dataclass(kw_only=True)
class SweepUnreachable(Event):
    """None of the sweep's frontiers is reachable on the current map: all blacklisted."""

    NAME: ClassVar[str] = "sweep_unreachable"
    goals: list[Point]


@dataclass(kw_only=True)
class SweepNotWorth(Event):
    """None of the sweep's reachable frontiers is worth the drive (``path_m`` each); with
    ``leftovers`` the sweep offers them all the same (``loop.sweep_leftovers``), else the loop stops."""

    NAME: ClassVar[str] = "sweep_not_worth"
    goals: list[Point]
    path_m: list[float]
    t: float
    leftovers: bool = False


# -- the baselines --------------------------------------------------------------------------
@dataclass(kw_only=True)
class Blacklisted(Event):
    """A baseline's goal given up (``reason``: reached, failed:..., no_path, progress_timeout, ...)."""

    NAME: ClassVar[str] = "blacklist"
    method: str
    point: Point
    reason: str


@dataclass(kw_only=True)
class Stopped(Event):
    """A baseline's own stop rule fired (``reason`` in words; ``detail``: the method's counts)."""

    NAME: ClassVar[str] = "stop"
    method: str
    reason: str
    detail: dict[str, Any] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        return {"event": self.NAME, "method": self.method, "reason": self.reason, **self.detail}


@dataclass(kw_only=True)
class Stuck(Event):
    """Why the runner's stall rule ended a baseline: its goals in the last stall window."""

    NAME: ClassVar[str] = "stuck"
    method: str
    reason: str
    window_s: float
    goals: int
    switches: int
    targets: int
