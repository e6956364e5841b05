"""The Strategy port: a whole exploration method (the paper's loop or a baseline)."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from vlmexplore.core.ports import Robot
from vlmexplore.runner.record import EpisodeRecorder, StopCheck

# Termination reasons a strategy may return (result.json "termination").
TERMINATIONS = (
    "complete",  # the method's own stopping rule fired (no frontier, no decision point left)
    "max_distance",
    "max_time",  # simulated or wall-time limit
    "max_decisions",
    "stuck",  # the method gave up: repeated navigation failures with frontiers left
    "interrupted",  # Ctrl-C
    "error",
)


@runtime_checkable
class Strategy(Protocol):
    name: str

    def run(self, robot: Robot, rec: EpisodeRecorder, stop: StopCheck) -> str:
        """Explore until done; return the termination reason. Must call ``stop()`` often (at least
        between goals and via the navigate monitor) and return its reason when it is not None."""
        ...
