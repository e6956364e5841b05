"""The frontier images of one decision side by side, the chosen one bordered in red (paper Figure 4(e)).

:func:`frontier_strip` builds the picture; :func:`save_strip` writes it as
``decision_NNNN_strip.jpg`` (NNNN = the decision's number in ``decisions.jsonl``).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np

from vlmexplore.draw import colours as C
from vlmexplore.util.atomic import atomic_write

TILE_HEIGHT_PX = 240
BORDER_PX = 6
GAP_PX = 4
JPEG_QUALITY = 90
FONT = cv2.FONT_HERSHEY_SIMPLEX


def strip_name(decision: int) -> str:
    return f"decision_{int(decision):04d}_strip.jpg"


def frontier_strip(images: Sequence[np.ndarray], chosen: int | None, height: int = TILE_HEIGHT_PX) -> np.ndarray:
    """The RGB images of frontiers 0..n-1 left to right, each scaled to ``height``, numbered in its
    top-left corner; the chosen one (if any) inside a red border, the others inside white."""
    if not images:
        raise ValueError("no frontier images")
    tiles = []
    for i, im in enumerate(images):
        img = np.ascontiguousarray(im, dtype=np.uint8)
        if img.ndim == 2:
            img = np.repeat(img[:, :, None], 3, axis=2)
        img = img[:, :, :3]
        h, w = img.shape[:2]
        tw = max(1, round(w * height / max(1, h)))
        tile = cv2.resize(img, (tw, height), interpolation=cv2.INTER_AREA if h > height else cv2.INTER_LINEAR)
        tile = np.ascontiguousarray(tile)
        text = str(i)
        (lw, lh), _ = cv2.getTextSize(text, FONT, 0.9, 2)
        cv2.putText(tile, text, (8, 10 + lh), FONT, 0.9, C.LABEL_OUTLINE, 6, cv2.LINE_AA)
        cv2.putText(tile, text, (8, 10 + lh), FONT, 0.9, (255, 255, 255), 2, cv2.LINE_AA)
        colour = C.CHOSEN if chosen is not None and i == chosen else C.PANEL
        tiles.append(cv2.copyMakeBorder(tile, BORDER_PX, BORDER_PX, BORDER_PX, BORDER_PX, cv2.BORDER_CONSTANT,
                                        value=colour))
    gap = np.full((height + 2 * BORDER_PX, GAP_PX, 3), C.PANEL, dtype=np.uint8)
    parts: list[np.ndarray] = []
    for k, t in enumerate(tiles):
        if k:
            parts.append(gap)
        parts.append(t)
    return np.ascontiguousarray(np.concatenate(parts, axis=1))


def save_strip(folder: Path, decision: int, images: Sequence[np.ndarray], chosen: int | None) -> Path:
    """Write the strip of one decision into ``folder``; returns its path."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / strip_name(decision)
    rgb = frontier_strip(images, chosen)
    ok, buf = cv2.imencode(".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
    if not ok:  # pragma: no cover - cv2 only fails on an empty image
        raise ValueError("could not encode the frontier strip")
    atomic_write(path, buf.tobytes())
    return path
