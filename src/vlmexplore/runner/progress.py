"""What a running command shows: a progress bar on a terminal, a log line every few seconds elsewhere.

An episode's display only reads the robot (coverage, odometer, clock) and is throttled on wall
time; it never changes what the episode does. The stop rule (:mod:`vlmexplore.runner.stop`) is
separate. A longer job with steps of its own (a bench's episodes, the report's figures) shows its
state with a :class:`Ticker` from :func:`auto_ticker`: a bar on a terminal, else a line
``bench: 3/12 episodes ... (41 s)`` every few seconds, also while one step takes long.
"""

from __future__ import annotations

import sys
import threading
import time
from typing import IO, Any, Protocol

UI_PERIOD_S = 0.2  # the display reads the robot at most this often (wall time)
LOG_PERIOD_S = 5.0  # a progress line at most this often when stderr is not a terminal


class Progress(Protocol):
    """What an episode's display feeds. A sink may also have ``begin(text)``: the runner calls it
    once, before the simulator loads, so that the first line comes at once."""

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

    def begin(self, text: str) -> None:
        self.bar.set_description_str(text.split(",")[0])
        self.bar.refresh()

    def update(self, coverage: float | None, distance_m: float, sim_time_s: float) -> None:
        self.bar.set_description_str("")
        self.bar.n = round(100 * (coverage or 0.0), 1)
        self.bar.set_postfix_str(f"{distance_m:.1f} m, {sim_time_s:.0f} s")

    def close(self) -> None:
        self.bar.close()


class LogProgress:
    """``progress: starting office with nearest, seed 0, into runs/...`` at :meth:`begin`, a line at
    the first update, then one per ``period_s`` of wall time:
    ``progress: coverage 41.2%, 63.0 m, 410 s simulated``."""

    def __init__(self, file: IO[str] | None = None, period_s: float = LOG_PERIOD_S, label: str = "progress") -> None:
        self.file = file
        self.period_s = period_s
        self.label = label
        self._last: float | None = None

    def begin(self, text: str) -> None:
        self._print(f"{self.label}: {text}")

    def _print(self, line: str) -> None:
        try:
            print(line, file=self.file if self.file is not None else sys.stderr, flush=True)
        except (OSError, ValueError):  # a closed or broken stream: progress is not worth a failure
            pass

    def update(self, coverage: float | None, distance_m: float, sim_time_s: float) -> None:
        now = time.perf_counter()
        if self._last is not None and now - self._last < self.period_s:
            return
        self._last = now
        self._print(f"{self.label}: {progress_text(coverage, distance_m, sim_time_s)}")

    def close(self) -> None:
        pass


def is_terminal(stream: IO[str] | None = None) -> bool:
    """Whether ``stream`` (stderr by default) is a terminal."""
    stream = stream if stream is not None else sys.stderr
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False


def auto_progress(stream: IO[str] | None = None) -> Progress:
    """A bar when ``stream`` (stderr by default) is a terminal, progress lines otherwise."""
    stream = stream if stream is not None else sys.stderr
    return BarProgress(stream) if is_terminal(stream) else LogProgress(stream)


class Ticker(Protocol):
    """The state of a job made of steps, set as a short text (``3/12 episodes, 3 ok``)."""

    def set(self, text: str) -> None: ...

    def close(self) -> None: ...


class LogTicker:
    """``label: text (elapsed s)`` on ``file``: at once when the first text is set, then every
    ``period_s`` of wall time from a background thread, so a step that takes minutes still shows
    the job is alive. ``close()`` prints nothing more."""

    def __init__(self, label: str, file: IO[str] | None = None, period_s: float = LOG_PERIOD_S) -> None:
        self.label = label
        self.file = file
        self.period_s = period_s
        self._text = ""
        self._t0 = time.perf_counter()
        self._last: float | None = None
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._beat, name=f"{label}-progress", daemon=True)
        self._thread.start()

    def set(self, text: str) -> None:
        with self._lock:
            self._text = text
            due = self._last is None or time.perf_counter() - self._last >= self.period_s
        if due:
            self._emit()

    def _emit(self) -> None:
        with self._lock:
            if not self._text:
                return
            self._last = now = time.perf_counter()
            line = f"{self.label}: {self._text} ({now - self._t0:.0f} s)"
        out = self.file if self.file is not None else sys.stderr
        try:
            print(line, file=out, flush=True)
        except (OSError, ValueError):  # a closed or broken stream: progress is not worth a failure
            pass

    def _beat(self) -> None:
        while not self._stop.wait(self.period_s / 4):
            with self._lock:
                due = self._last is not None and time.perf_counter() - self._last >= self.period_s
            if due:
                self._emit()

    def close(self) -> None:
        self._stop.set()
        self._thread.join()


class BarTicker:
    """The text as a tqdm status line with the elapsed time (for a terminal)."""

    def __init__(self, label: str, file: IO[str] | None = None) -> None:
        from tqdm import tqdm

        self.label = label
        self.bar = tqdm(total=None, bar_format="{desc} [{elapsed}]", leave=False,
                        file=file if file is not None else sys.stderr)

    def set(self, text: str) -> None:
        self.bar.set_description_str(f"{self.label}: {text}")

    def close(self) -> None:
        self.bar.close()


class NoTicker:
    """Shows nothing (``--quiet``)."""

    def set(self, text: str) -> None:
        pass

    def close(self) -> None:
        pass


def auto_ticker(label: str, enabled: bool = True, stream: IO[str] | None = None) -> Ticker:
    """A :class:`BarTicker` on a terminal, a :class:`LogTicker` elsewhere, nothing when not ``enabled``."""
    if not enabled:
        return NoTicker()
    return BarTicker(label, stream) if is_terminal(stream) else LogTicker(label, stream)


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
