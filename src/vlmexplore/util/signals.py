"""Termination signals end a command the way Ctrl-C does.

A robot supervisor, a batch scheduler, ``timeout`` or a closed terminal stops a process with
SIGTERM or SIGHUP, not SIGINT. Inside :func:`stop_signals` (``vlmexplore``'s entry point wraps
every command in it) each of the three raises :class:`Stopped`, a ``KeyboardInterrupt``, so every
``except KeyboardInterrupt`` that saves work (an episode writes its folder with ``termination:
interrupted``, a bench keeps its finished episodes) runs for all three alike. The command then
exits with :func:`exit_status`, 128 + the signal's number (130 for SIGINT, 143 for SIGTERM, 129
for SIGHUP), as a shell reports a process the signal ended.

Only the first signal interrupts: later SIGTERM / SIGHUP are noted and ignored, so the files being
written after the first one are finished (a second Ctrl-C still interrupts, as a user who presses
it twice means). :func:`deferred` holds a signal back over a block that must not be cut (the last
files of an episode) and raises it when the block ends, or leaves it to :func:`raise_pending` (an
episode's set-up: the signal then ends the episode at its first step, recorded as interrupted).

How a command uses it: nothing is needed beyond catching ``KeyboardInterrupt`` where its work is
saved; it returns ``exit_status()`` after an interruption and may name the signal with
:func:`received_name` (``"SIGTERM"``).
"""

from __future__ import annotations

import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType
from typing import Any

# SIGHUP does not exist on Windows
STOP_SIGNALS = tuple(s for s in (signal.SIGINT, signal.SIGTERM, getattr(signal, "SIGHUP", None)) if s is not None)
_NOTE = "vlmexplore: {name} again: still writing the files; kill -9 stops at once\n"


class Stopped(KeyboardInterrupt):
    """The run was stopped by a signal (``signum``); a KeyboardInterrupt, so Ctrl-C's handling applies."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal_name(signum))
        self.signum = signum


class _State:
    received: int | None = None  # the first stop signal of this command
    deferring: int = 0  # depth of deferred() blocks
    pending: int | None = None  # a signal held back by deferred()


_state = _State()


def signal_name(signum: int) -> str:
    try:
        return signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"


def _handler(signum: int, frame: FrameType | None) -> None:
    first = _state.received is None
    if first:
        _state.received = signum
    if _state.deferring:
        _state.pending = _state.pending or signum
        return
    if first or signum == signal.SIGINT:
        raise Stopped(signum)
    try:
        sys.stderr.write(_NOTE.format(name=signal_name(signum)))
    except (OSError, ValueError):
        pass


@contextmanager
def stop_signals() -> Iterator[None]:
    """SIGINT, SIGTERM and SIGHUP raise :class:`Stopped` inside the block (see the module
    docstring). Outside the main thread (where Python cannot set handlers) it does nothing."""
    _state.received = _state.pending = None
    _state.deferring = 0
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old: dict[int, Any] = {}
    for s in STOP_SIGNALS:
        try:
            old[s] = signal.signal(s, _handler)
        except (OSError, ValueError):  # a signal this platform or embedding does not let us catch
            continue
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


@contextmanager
def deferred(raise_at_end: bool = True) -> Iterator[None]:
    """Hold a stop signal back until the block ends, then raise it (see the module docstring);
    with ``raise_at_end`` False it stays pending until :func:`raise_pending`."""
    _state.deferring += 1
    try:
        yield
    finally:
        _state.deferring -= 1
    if raise_at_end:
        raise_pending()


def raise_pending() -> None:
    """Raise the stop signal a :func:`deferred` block held back, if any (outside such a block)."""
    if not _state.deferring and _state.pending is not None:
        signum, _state.pending = _state.pending, None
        raise Stopped(signum)


def caused_by_stop(exc: BaseException) -> bool:
    """Whether ``exc`` came of a stop signal: a C function that the handler's exception reached
    raises ``SystemError: ... returned a result with an exception set`` (or another error) with the
    :class:`Stopped` as its cause or context."""
    seen: set[int] = set()
    cur: BaseException | None = exc
    while cur is not None and id(cur) not in seen:
        if isinstance(cur, KeyboardInterrupt):
            return True
        seen.add(id(cur))
        cur = cur.__cause__ or cur.__context__
    return False


def received() -> int | None:
    """The first stop signal received in this command, or None."""
    return _state.received


def received_name() -> str | None:
    """``"SIGTERM"`` and the like for :func:`received`, or None."""
    return signal_name(_state.received) if _state.received is not None else None


def exit_status(default: int = 130) -> int:
    """128 + the number of the signal that stopped the command (``default`` when none did)."""
    return 128 + _state.received if _state.received is not None else default
