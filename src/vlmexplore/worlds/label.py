"""The name a world goes by in episode folders, bench keys, reports and the oracle's JSON.

``world_label(text)`` depends on the world alone, not on how ``--world`` / ``--worlds`` spelled
it: a catalogue name or generated spec labels itself (``office``, ``generated-office-7-25x18``); a
map file is labelled by its file name without the suffix, or by its folder's name when the file is
``map.yaml`` / ``map.json`` (``brsu-c069/map.yaml`` -> ``brsu-c069``), so a relative path, an
absolute one, and a path with a trailing slash give the same label. Labels keep letters, digits,
``_``, ``.`` and ``-``.
"""

from __future__ import annotations

import re
from pathlib import Path

WORLD_SUFFIXES = (".yaml", ".yml", ".json")
GENERIC_STEMS = ("map",)  # file names that say nothing: such a map is named after its folder


def clean_label(text: str) -> str:
    """``text`` with every run of other characters replaced by ``-`` (``world`` if nothing is left)."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "-", text).strip("-_.") or "world"


def is_world_file(text: str) -> bool:
    """True when ``text`` names a map file (by its suffix) rather than a catalogue name or spec."""
    return text.strip().rstrip("/\\").lower().endswith(WORLD_SUFFIXES)


def world_label(text: str) -> str:
    """The label of the world ``text`` names (see the module docstring)."""
    spec = str(text).strip()
    if is_world_file(spec) or "/" in spec or "\\" in spec:
        path = Path(spec.rstrip("/\\"))
        stem = path.stem if path.suffix.lower() in WORLD_SUFFIXES else path.name
        folder = path.absolute().parent.name
        if stem.lower() in GENERIC_STEMS and folder:
            stem = folder
        return clean_label(stem)
    return clean_label(spec)
