"""The total deadline of the request being made, kept in a context variable.

A provider wraps each request in ``with deadline(seconds):``; the HTTP client it gives its SDK
(:mod:`vlmexplore.vlm.providers.http`) bounds every socket operation by :func:`remaining`, so
connecting, sending and every byte of the reply count against the one deadline. Outside the block
nothing is bounded here (the SDK's own per-operation timeouts still apply).
"""

from __future__ import annotations

import contextlib
import contextvars
import time
from collections.abc import Iterator

_DEADLINE: contextvars.ContextVar[float | None] = contextvars.ContextVar("vlm_request_deadline", default=None)


@contextlib.contextmanager
def deadline(seconds: float) -> Iterator[None]:
    """Every request made inside the block must finish within ``seconds`` in all."""
    token = _DEADLINE.set(time.monotonic() + max(0.0, seconds))
    try:
        yield
    finally:
        _DEADLINE.reset(token)


def remaining() -> float | None:
    """Seconds left of the current deadline (negative once passed), or None outside one."""
    end = _DEADLINE.get()
    return None if end is None else end - time.monotonic()
