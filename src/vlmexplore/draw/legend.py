"""Legends in the shared colour scheme: a panel under an OpenCV map, handles for matplotlib figures.

An entry is a key of :data:`ENTRIES`; both kinds of legend draw the same symbol in the same colour
(:mod:`vlmexplore.draw.colours`), so ``map.png`` and the report's path figures read alike.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import cv2
import numpy as np

from vlmexplore.draw import colours as C

# key -> (symbol, colour, text)
ENTRIES: dict[str, tuple[str, C.RGB, str]] = {
    "trajectory": ("line", C.TRAJECTORY, "trajectory"),
    "scan_points": ("dot", C.SCAN_POINT, "360-degree scan"),
    "robot": ("robot", C.ROBOT, "robot, heading"),
    "end": ("dot_big", C.ROBOT, "robot at the end"),
    "frontiers": ("square", C.FRONTIER, "frontier"),
    "candidates": ("digit", C.CANDIDATE, "candidate number"),
    "decision_points": ("ring", C.DECISION_POINT, "decision point"),
    "blacklist": ("cross", C.BLACKLIST, "blacklisted goal"),
    "reached": ("ring_small", C.REACHED, "goal reached"),
    "failed": ("cross", C.BLACKLIST, "goal not reached"),
    "dropped": ("cross", C.DROPPED, "goal dropped unvisited"),
    "goal": ("ring", C.GOAL, "current goal"),
    "unknown": ("swatch", C.UNKNOWN, "unknown"),
    "free": ("swatch", C.FREE, "free"),
    "occupied": ("swatch", C.OCCUPIED, "occupied"),
    "explored": ("swatch", C.EXPLORED, "explored"),
    "unexplored": ("swatch", C.UNEXPLORED, "unexplored (navigable)"),
    "blank": ("swatch", C.BLANK, "wall / outside"),
}

FONT = cv2.FONT_HERSHEY_SIMPLEX
SYMBOL_PX = 22


def _symbol(img: np.ndarray, kind: str, colour: C.RGB, x: int, yc: int) -> None:
    s = SYMBOL_PX
    cx = x + s // 2
    if kind == "line":
        cv2.line(img, (x + 1, yc), (x + s - 2, yc), colour, 2, cv2.LINE_AA)
    elif kind == "dot":
        cv2.circle(img, (cx, yc), 4, colour, -1, cv2.LINE_AA)
    elif kind == "dot_big":
        cv2.circle(img, (cx, yc), 6, colour, -1, cv2.LINE_AA)
    elif kind == "robot":
        cv2.arrowedLine(img, (x + 5, yc), (x + s, yc), C.HEADING, 3, cv2.LINE_AA, tipLength=0.4)
        cv2.circle(img, (x + 5, yc), 5, colour, -1, cv2.LINE_AA)
    elif kind == "square":
        cv2.rectangle(img, (x + 2, yc - 2), (x + s - 3, yc + 1), colour, -1)
    elif kind == "digit":
        (tw, th), _ = cv2.getTextSize("0", FONT, 0.6, 2)
        org = (cx - tw // 2, yc + th // 2)
        cv2.putText(img, "0", org, FONT, 0.6, C.LABEL_OUTLINE, 5, cv2.LINE_AA)
        cv2.putText(img, "0", org, FONT, 0.6, colour, 2, cv2.LINE_AA)
    elif kind == "ring":
        cv2.circle(img, (cx, yc), 7, colour, 2, cv2.LINE_AA)
    elif kind == "ring_small":
        cv2.circle(img, (cx, yc), 5, colour, 2, cv2.LINE_AA)
    elif kind == "cross":
        cv2.line(img, (cx - 5, yc - 5), (cx + 5, yc + 5), colour, 2, cv2.LINE_AA)
        cv2.line(img, (cx - 5, yc + 5), (cx + 5, yc - 5), colour, 2, cv2.LINE_AA)
    else:  # swatch
        cv2.rectangle(img, (x + 2, yc - 7), (x + s - 3, yc + 7), colour, -1)
        cv2.rectangle(img, (x + 2, yc - 7), (x + s - 3, yc + 7), (90, 90, 90), 1)


def legend_panel(width: int, keys: Sequence[str], font_scale: float = 0.45) -> np.ndarray:
    """A white RGB panel ``width`` px wide holding the entries ``keys``, wrapped into rows."""
    row_h, gap, pad = 26, 16, 8
    items = []
    for k in keys:
        kind, colour, text = ENTRIES[k]
        (tw, _), _ = cv2.getTextSize(text, FONT, font_scale, 1)
        items.append((kind, colour, text, SYMBOL_PX + 6 + tw))
    rows: list[list[tuple[str, C.RGB, str, int]]] = [[]]
    used = pad
    for it in items:
        if rows[-1] and used + it[3] > width - pad:
            rows.append([])
            used = pad
        rows[-1].append(it)
        used += it[3] + gap
    panel = np.full((pad + row_h * len(rows) + pad // 2, max(1, width), 3), C.PANEL, dtype=np.uint8)
    cv2.line(panel, (0, 0), (width - 1, 0), (200, 200, 200), 1)
    for r, row in enumerate(rows):
        yc = pad + r * row_h + row_h // 2
        x = pad
        for kind, colour, text, w in row:
            _symbol(panel, kind, colour, x, yc)
            (_, th), _ = cv2.getTextSize(text, FONT, font_scale, 1)
            cv2.putText(panel, text, (x + SYMBOL_PX + 6, yc + th // 2), FONT, font_scale, C.TEXT, 1, cv2.LINE_AA)
            x += w + gap
    return panel


def with_legend(img: np.ndarray, keys: Sequence[str]) -> np.ndarray:
    """``img`` (RGB) with a legend panel of ``keys`` below it."""
    return np.ascontiguousarray(np.concatenate([img, legend_panel(img.shape[1], keys)], axis=0))


def mpl_handles(keys: Sequence[str]) -> list[Any]:
    """matplotlib legend handles for ``keys``, drawn as in :func:`legend_panel`."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    out: list[Any] = []
    for k in keys:
        kind, colour, text = ENTRIES[k]
        c = C.mpl(colour)
        if kind == "line":
            out.append(Line2D([], [], color=c, linewidth=1.5, label=text))
        elif kind in ("dot", "dot_big"):
            out.append(Line2D([], [], color=c, marker="o", markersize=5 if kind == "dot" else 7, linestyle="none",
                              label=text))
        elif kind in ("ring", "ring_small"):
            out.append(Line2D([], [], color=c, marker="o", markerfacecolor="none", markersize=8 if kind == "ring" else 6,
                              linestyle="none", label=text))
        elif kind == "cross":
            out.append(Line2D([], [], color=c, marker="x", markersize=7, linestyle="none", label=text))
        else:
            out.append(Patch(facecolor=c, edgecolor=(0.35, 0.35, 0.35), linewidth=0.5, label=text))
    return out
