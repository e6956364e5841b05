"""What a running episode shows: a progress bar on a terminal, a log line every few seconds elsewhere.

The display only reads the robot (coverage, odometer, clock) and is throttled on wall time; it
never changes what the episode does. The stop rule (:mod:`vlmexplore.runner.stop`) is separate.
"""

from __future__ import annotations

import sys
import time
from typing import IO, Any, Protocol

UI_PERIOD_S = 0.2  # the display reads the robot at most this often (wall time)
LOG_PERIOD_S = 5.0  # a progress line at most this often when stderr is not a terminal


class Progress(Protocol):
    def update(self, coverage: float | None, distance_m: float, sim_time_s: float) -> None: ...

    def close(self) -> None: ...


def progress_text(coverage: float | None, distance_m: float, sim_time_s: float) -> str:
    cov = f"coverage {100 * coverage:.1f}%, " if coverage is not None else ""
    return f"{cov}{distance_m:.1f} m, {sim_time_s:.0f} s simulated"


class BarProgress:
    """A tqdm bar of coverage with the distance driven (for a terminal)."""

    def __init__(self, file: IO[str] | None = None) -> None:
        from tqdm import tqdm

        self.bar = tqdm(total=100, unit="%", bar_format="{desc} |{bar}| {n:.1f}% coverage {postfix}", leave=False,
                        file=file if file is not None else sys.stderr)

    def update(self, coverage: float | None, distance_m: float, sim_time_s: float) -> None:
        self.bar.n = round(100 * (coverage or 0.0), 1)
        self.bar.set_postfix_str(f"{distance_m:.1f} m, {sim_time_s:.0f} s")

    def close(self) -> None:
        self.bar.close()


class LogProgress:
    """A line at the first update, then one per ``period_s`` of wall time:
    ``progress: coverage 41.2%, 63.0 m, 410 s simulated``."""

    def __init__(self, file: IO[str] | None = None, period_s: float = LOG_PERIOD_S, label: str = "progress") -> None:
        self.file = file
        self.period_s = period_s
        self.label = label
        self._last: float | None = None

    def update(self, coverage: float | None, distance_m: float, sim_time_s: float) -> None:
        now = time.perf_counter()
        if self._last is not None and now - self._last < self.period_s:
            return
        self._last = now
        out = self.file if self.file is not None else sys.stderr
        print(f"{self.label}: {progress_text(coverage, distance_m, sim_time_s)}", file=out, flush=True)

    def close(self) -> None:
        pass


def auto_progress(stream: IO[str] | None = None) -> Progress:
    """A bar when ``stream`` (stderr by default) is a terminal, progress lines otherwise."""
    stream = stream if stream is not None else sys.stderr
    try:
        tty = stream.isatty()
    except (AttributeError, ValueError):
        tty = False
    return BarProgress(stream) if tty else LogProgress(stream)


class Display:
    """Feeds a :class:`Progress` from a robot, at most every ``UI_PERIOD_S`` of wall time."""

    def __init__(self, sink: Progress | None, robot: Any, period_s: float = UI_PERIOD_S) -> None:
        self.sink = sink
        self.robot = robot
        self.period_s = period_s
        self._last: float | None = None

    def tick(self) -> None:
        if self.sink is None:
            return
        now = time.perf_counter()
        if self._last is not None and now - self._last <= self.period_s:
            return
        self._last = now
        cov = self.robot.coverage() if hasattr(self.robot, "coverage") else None
        self.sink.update(cov, self.robot.odometer(), self.robot.now())

    def close(self) -> None:
        if self.sink is not None:
            self.sink.close()
