"""What an exploration strategy reports while it runs (decisions, scan points, overlays).

The episode runner owns the recorder and writes the episode folder from it; strategies only
call these methods. ``decisions.jsonl`` is streamed (one flushed line per decision) into
``decisions.jsonl.partial``, renamed to ``decisions.jsonl`` by :meth:`EpisodeRecorder.close`: an
episode that ends (also by Ctrl-C or an error) loses nothing that was decided, and one that is
killed or whose disk fills leaves only the ``.partial`` file (see :class:`vlmexplore.util.atomic.LineFile`).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from vlmexplore.core.ports import Frontier
from vlmexplore.runner.events import Candidate, Event, Line
from vlmexplore.util.atomic import LineFile
from vlmexplore.util.jsonsafe import jsonable
from vlmexplore.util.redact import env_secrets, redact

# How a goal of the paper's loop was chosen (result.json "goals"); the first two are the selector's.
GOAL_KINDS = ("decision_point", "sweep_decision", "single", "sweep", "backtrack")
SELECTOR_KINDS = ("decision_point", "sweep_decision")

# A StopCheck returns a termination reason ("max_distance", "max_time", "interrupted", ...) or None.
StopCheck = Callable[[], str | None]


@dataclass
class VlmTotals:
    calls: int = 0
    wait_s: float = 0.0
    tokens_in: int = 0
    tokens_out: int = 0
    fallbacks: int = 0


@dataclass
class EpisodeRecorder:
    out_dir: Path | None = None
    decisions: int = 0
    scan_points: list[tuple[float, float]] = field(default_factory=list)
    frontiers: list[Frontier] = field(default_factory=list)  # the last candidates (drawn on map.png)
    decision_points: list[tuple[float, float]] = field(default_factory=list)
    blacklist: list[tuple[float, float]] = field(default_factory=list)
    goals_reached: list[tuple[float, float]] = field(default_factory=list)  # from "nav" events (map.png)
    goals_failed: list[tuple[float, float]] = field(default_factory=list)
    goal: tuple[float, float] | None = None
    vlm: VlmTotals = field(default_factory=VlmTotals)
    extra: dict[str, Any] = field(default_factory=dict)  # method-specific numbers for result.json
    secrets: list[str] = field(default_factory=env_secrets)  # masked in decisions.jsonl (API keys)
    _fh: LineFile | None = None

    def open(self) -> None:
        if self.out_dir is not None and self._fh is None:
            self._fh = LineFile(self.out_dir / "decisions.jsonl")

    def close(self) -> None:
        """Give ``decisions.jsonl`` its name (unless a write to it failed)."""
        fh, self._fh = self._fh, None
        if fh is not None:
            fh.commit()

    def write(self, line: Line) -> None:
        """A typed line (:mod:`vlmexplore.runner.events`): an event through :meth:`event`, a decision
        through :meth:`decision` (a recorder that publishes them overrides those two)."""
        if isinstance(line, Event):
            self.event(line.to_json())
        else:
            self.decision(line.to_json())

    def decision(self, entry: dict[str, Any]) -> None:
        """One line of decisions.jsonl: pose, candidates, choice, reason, selector, and any events."""
        self.decisions += 1
        entry = {"decision": self.decisions, **entry}
        if self._fh is not None:
            self._fh.write_line(json.dumps(redact(jsonable(entry), self.secrets)))

    def event(self, entry: dict[str, Any]) -> None:
        """A line in decisions.jsonl that is not a decision (a fault, a backtrack, a blacklist)."""
        goal = entry.get("goal")
        if entry.get("event") == "nav" and isinstance(goal, (list, tuple)) and len(goal) == 2:
            (self.goals_reached if entry.get("success") else self.goals_failed).append((float(goal[0]), float(goal[1])))
        if self._fh is not None:
            self._fh.write_line(json.dumps(redact(jsonable(entry), self.secrets)))

    def scan_point(self, x: float, y: float) -> None:
        self.scan_points.append((float(x), float(y)))

    def add_vlm(self, calls: int, wait_s: float, tokens_in: int, tokens_out: int, fallback: bool) -> None:
        self.vlm.calls += calls
        self.vlm.wait_s += wait_s
        self.vlm.tokens_in += tokens_in
        self.vlm.tokens_out += tokens_out
        self.vlm.fallbacks += int(fallback)


def frontier_summary(f: Frontier) -> dict[str, Any]:
    """A candidate as decisions.jsonl lists it (:class:`~vlmexplore.runner.events.Candidate`)."""
    return Candidate.of(f).to_json()


def vlm_fields(rec: EpisodeRecorder) -> dict[str, Any]:
    """result.json's ``vlm_*`` numbers: the VLM selector's own counts when it ran (they include the
    requests of a decision that failed inside the selector), else the decisions' sums."""
    c = rec.extra.get("vlm") or {}
    return {
        "vlm_calls": c.get("requests", rec.vlm.calls),
        "vlm_wait_s": c.get("wait_s", rec.vlm.wait_s),
        "vlm_tokens_in": c.get("tokens_in", rec.vlm.tokens_in),
        "vlm_tokens_out": c.get("tokens_out", rec.vlm.tokens_out),
        "vlm_fallbacks": c.get("fallbacks", rec.vlm.fallbacks),
        "vlm_invalid_replies": c.get("invalid_replies", 0),
        "vlm_corrections": c.get("corrected", 0),
        "vlm_retries": c.get("retries", 0),
    }
