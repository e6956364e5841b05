"""Near-match suggestions for names users type: ``unknown method 'nbvv'; did you mean 'nbv'?``.

:func:`close_match` finds the nearest known name (``difflib``, case-insensitively);
:func:`unknown_name` builds the one-line message that every table of names (methods, selectors,
providers, worlds, argparse choices) uses for a name it does not know.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable

from vlmexplore.util.text import clip

CUTOFF = 0.6  # difflib's ratio below which a name is not suggested


def close_match(name: object, choices: Iterable[str], cutoff: float = CUTOFF) -> str | None:
    """The known name closest to ``name`` (ignoring case), or None when none is close."""
    known = [str(c) for c in choices]
    text = str(name).strip()[:200].lower()
    by_lower: dict[str, str] = {}
    for c in known:
        by_lower.setdefault(c.lower(), c)
    if text in by_lower:
        return by_lower[text]
    near = difflib.get_close_matches(text, list(by_lower), n=1, cutoff=cutoff)
    return by_lower[near[0]] if near else None


def unknown_name(kind: str, name: object, choices: Iterable[str], also: str = "", sort: bool = True) -> str:
    """``unknown KIND 'name'; did you mean 'x'? choose from a, b, c[, ALSO]`` on one line.

    ``also`` names other accepted forms (``"or a .yaml / .json path"``); ``sort=False`` keeps the
    order of ``choices``."""
    known = [str(c) for c in choices]
    near = close_match(name, known)
    hint = f"did you mean {near!r}? " if near is not None and near != str(name) else ""
    listed = ", ".join(sorted(known) if sort else known)
    tail = f"; {also}" if also else ""
    return f"unknown {kind} {clip(name, 60)}; {hint}choose from {listed}{tail}"
