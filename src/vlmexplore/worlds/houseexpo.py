"""HouseExpo floor plans (JSON) as worlds.

A HouseExpo file holds ``verts``: one closed polygon in metres whose inside is free space and whose
boundary is the wall (interior walls are thin notches of the polygon), and ``room_category``:
``{name: [[x1, y1, x2, y2], ...]}``, the bounding box of each room in metres. There is no pixel grid:
the polygon is filled (cv2.fillPoly) at the resolution asked for, its boundary is drawn as a wall
``wall_cells`` thick so that thin notches stay closed, and everything outside is OUT_OF_BOUNDS, with
a margin of ``margin_cells`` around the polygon's bounding box. Each room box becomes one label id
(``World.labels``) named after its category (``World.label_names``), on the free cells inside it.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from vlmexplore.util.files import read_text_capped
from vlmexplore.util.text import clip
from vlmexplore.worlds.world import FREE, OUT_OF_BOUNDS, WALL, World, WorldError

DEFAULT_RESOLUTION = 0.05
MAX_JSON_BYTES = 16 << 20  # HouseExpo plans are 2-50 kB
MAX_COORD_M = 1e6  # |x|, |y| of every vertex and room corner, in metres
SHIFT = 4  # fixed-point bits for cv2 polygon vertices (1/16 of a cell)


def _coordinate(v: Any) -> bool:
    """A number of metres within MAX_COORD_M of 0 (an integer too large for a float is not)."""
    if isinstance(v, bool) or not isinstance(v, int | float):
        return False
    try:
        return math.isfinite(float(v)) and abs(float(v)) <= MAX_COORD_M
    except OverflowError:
        return False


def _finite_pair(value: Any) -> bool:
    return isinstance(value, list | tuple) and len(value) == 2 and all(_coordinate(v) for v in value)


def parse_houseexpo(
    doc: Any, where: str
) -> tuple[np.ndarray, list[tuple[str, tuple[float, float, float, float]]], str]:
    """Check a decoded HouseExpo document; return (verts (N, 2) metres, rooms, id)."""
    if not isinstance(doc, dict):
        raise WorldError(f"{where}: not a HouseExpo file (expected a JSON object with 'verts')")
    verts = doc.get("verts")
    if not isinstance(verts, list) or len(verts) < 3:
        raise WorldError(f"{where}: 'verts' must be a list of at least three [x, y] points in metres")
    for i, v in enumerate(verts):
        if not _finite_pair(v):
            raise WorldError(
                f"{where}: 'verts' point {i} must be [x, y], two numbers within {MAX_COORD_M:g} m of 0, "
                f"not {clip(v, 60)}"
            )
    pts = np.asarray(verts, dtype=np.float64)
    rooms: list[tuple[str, tuple[float, float, float, float]]] = []
    cats = doc.get("room_category", {})
    if cats is None:
        cats = {}
    if not isinstance(cats, dict):
        raise WorldError(f"{where}: 'room_category' must map a category to a list of [x1, y1, x2, y2] boxes")
    for name, boxes in cats.items():
        if not isinstance(boxes, list):
            raise WorldError(
                f"{where}: room_category {clip(name, 40)} must be a list of [x1, y1, x2, y2] boxes"
            )
        for box in boxes:
            if not isinstance(box, list | tuple) or len(box) != 4 or not all(_coordinate(v) for v in box):
                raise WorldError(
                    f"{where}: room_category {clip(name, 40)} has a box that is not [x1, y1, x2, y2] "
                    f"within {MAX_COORD_M:g} m of 0: {clip(box, 60)}"
                )
            x1, y1, x2, y2 = (float(v) for v in box)
            rooms.append((str(name), (min(x1, x2), min(y1, y2), max(x1, x2), max(y1, y2))))
    ident = doc.get("id", "")
    return pts, rooms, str(ident) if ident is not None else ""


def rasterise_houseexpo(
    verts: np.ndarray,
    rooms: list[tuple[str, tuple[float, float, float, float]]],
    resolution: float = DEFAULT_RESOLUTION,
    name: str = "houseexpo",
    margin_cells: int = 4,
    wall_cells: int = 2,
) -> World:
    """Rasterise a HouseExpo polygon (metres) into a World."""
    if not (math.isfinite(resolution) and resolution > 0):
        raise WorldError(f"{name}: resolution must be > 0 metres per cell, not {resolution}")
    xmin, ymin = verts.min(axis=0)
    xmax, ymax = verts.max(axis=0)
    pad = margin_cells + wall_cells
    width = int(math.ceil((xmax - xmin) / resolution)) + 2 * pad + 1
    height = int(math.ceil((ymax - ymin) / resolution)) + 2 * pad + 1
    if width * height > 40_000_000:
        raise WorldError(f"{name}: {width} x {height} cells is too large at {resolution} m per cell")
    ox = float(xmin) - pad * resolution
    oy = float(ymin) - pad * resolution
    # cv2 pixel (c, r) has its centre at integer coordinates; our cell (r, c) has its centre at
    # origin + (c + 0.5) * resolution, so pixel coordinates are (x - ox) / res - 0.5.
    px = (verts[:, 0] - ox) / resolution - 0.5
    py = (verts[:, 1] - oy) / resolution - 0.5
    pts = np.round(np.stack([px, py], axis=1) * (1 << SHIFT)).astype(np.int32).reshape(-1, 1, 2)
    inside = np.zeros((height, width), dtype=np.uint8)
    cv2.fillPoly(inside, [pts], 1, lineType=cv2.LINE_8, shift=SHIFT)
    boundary = np.zeros((height, width), dtype=np.uint8)
    cv2.polylines(boundary, [pts], True, 1, thickness=1, lineType=cv2.LINE_8, shift=SHIFT)
    if wall_cells > 1:
        kernel = np.ones((wall_cells, wall_cells), dtype=np.uint8)
        boundary = np.asarray(cv2.dilate(boundary, kernel), dtype=np.uint8)
    cells = np.full((height, width), OUT_OF_BOUNDS, dtype=np.uint8)
    cells[inside.astype(bool)] = FREE
    cells[boundary.astype(bool)] = WALL
    if not np.any(cells == FREE):
        raise WorldError(f"{name}: the floor plan has no free cell at {resolution} m per cell")

    labels = np.zeros((height, width), dtype=np.int32)
    label_names: dict[int, str] = {}
    for i, (cat, (x1, y1, x2, y2)) in enumerate(rooms, start=1):
        c0 = max(int(math.floor((x1 - ox) / resolution)), 0)
        c1 = min(int(math.ceil((x2 - ox) / resolution)), width)
        r0 = max(int(math.floor((y1 - oy) / resolution)), 0)
        r1 = min(int(math.ceil((y2 - oy) / resolution)), height)
        label_names[i] = cat
        if c0 < c1 and r0 < r1:
            sub = labels[r0:r1, c0:c1]
            sub[cells[r0:r1, c0:c1] == FREE] = i
    return World(
        name=name,
        cells=cells,
        resolution=float(resolution),
        origin=(ox, oy, 0.0),
        labels=labels,
        label_names=label_names,
    )


def load_houseexpo(path: str | Path, resolution: float | None = None, name: str | None = None) -> World:
    """Load a HouseExpo JSON file as a World (see the module docstring)."""
    path = Path(path)
    text = read_text_capped(path, MAX_JSON_BYTES, "HouseExpo JSON", error=WorldError)
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise WorldError(
            f"{path}: malformed JSON at line {exc.lineno} column {exc.colno} ({exc.msg})"
        ) from None
    except RecursionError:
        raise WorldError(f"{path}: the JSON is nested too deeply for a HouseExpo plan") from None
    except ValueError:  # an integer beyond Python's 4300-digit conversion limit
        raise WorldError(f"{path}: the JSON holds a number too long to read") from None
    verts, rooms, _ident = parse_houseexpo(doc, str(path))
    world = rasterise_houseexpo(
        verts, rooms, DEFAULT_RESOLUTION if resolution is None else resolution, name=name or path.stem
    )
    world.source = str(path)
    return world
