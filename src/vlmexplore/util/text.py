"""Values shown in one-line messages: never echoed whole.

:func:`shorten` cuts plain text to one line of about 60 characters; :func:`clip` gives a ``repr``-like text of any value, cut to about 60 characters, in time and
memory that do not depend on the value's size: a 1 MB string, a 5000-digit integer or a YAML alias
bomb (a list that shares itself a billion times over) all come out as a short line.
"""

from __future__ import annotations

import reprlib

_REPR = reprlib.Repr()
_REPR.maxlevel = 2
_REPR.maxlist = _REPR.maxtuple = _REPR.maxdict = _REPR.maxset = _REPR.maxfrozenset = 4
_REPR.maxstring = _REPR.maxother = _REPR.maxlong = 60


def clip(value: object, limit: int = 60) -> str:
    """A short ``repr`` of ``value`` for a message, at most about ``limit`` characters, on one line."""
    try:
        text = _REPR.repr(value)
    except ValueError:  # an int too long to turn into text (Python's 4300-digit limit)
        bits = value.bit_length() if isinstance(value, int) else 0
        text = f"<an integer of {bits} bits>" if bits else f"<{type(value).__name__}>"
    text = text.replace("\n", " ").replace("\r", " ")
    if len(text) > limit:
        keep = max(limit - 3, 1)
        text = text[:keep] + "..."
    return text


def shorten(text: str, limit: int = 60) -> str:
    """``text`` on one line, cut to about ``limit`` characters (``...`` marks the cut)."""
    one = " ".join(text[: limit * 4].split())
    return one if len(one) <= limit and len(text) <= limit * 4 else one[: max(limit - 3, 1)] + "..."
