"""The driven path, thinned for drawing, that never crosses a wall of the map it is drawn on.

A driven path holds a point every few centimetres. :func:`thin_path` simplifies it with
Douglas-Peucker (``cv2.approxPolyDP``, tolerance in map cells). A simplified segment that would
pass over an occupied cell (or next to one, within ``clearance_cells``) keeps the original points
it replaced. An original segment that itself crosses an occupied cell (a gap in the record, such
as a path of stop points only) is not drawn at all: the polyline is split there.
"""

from __future__ import annotations

import cv2
import numpy as np

from vlmexplore.core.grid import OccupancyGrid

OCCUPIED_MIN = 50  # the drawn map's black: 100 and any "likely occupied" value
SAMPLE_STEP_CELLS = 0.25


def _to_cells(xy: np.ndarray, grid: OccupancyGrid) -> np.ndarray:
    """(N, 2) world xy -> continuous (col, row) in cells."""
    return np.stack([(xy[:, 0] - grid.origin[0]) / grid.resolution,
                     (xy[:, 1] - grid.origin[1]) / grid.resolution], axis=1)


def _segments_hit(cr: np.ndarray, starts: np.ndarray, ends: np.ndarray, blocked: np.ndarray) -> np.ndarray:
    """For each segment cr[starts[k]] -> cr[ends[k]], whether it passes over a ``blocked`` cell."""
    if starts.size == 0:
        return np.zeros(0, dtype=bool)
    a, b = cr[starts], cr[ends]
    n = np.maximum(1, np.ceil(np.linalg.norm(b - a, axis=1) / SAMPLE_STEP_CELLS).astype(np.int64)) + 1
    seg = np.repeat(np.arange(starts.size), n)
    first = np.cumsum(n) - n
    t = (np.arange(int(n.sum())) - np.repeat(first, n)) / np.repeat(n - 1, n)
    p = a[seg] + (b - a)[seg] * t[:, None]
    col = np.floor(p[:, 0]).astype(np.int64)
    row = np.floor(p[:, 1]).astype(np.int64)
    h, w = blocked.shape
    inside = (row >= 0) & (row < h) & (col >= 0) & (col < w)
    hit = np.zeros(p.shape[0], dtype=bool)
    hit[inside] = blocked[row[inside], col[inside]]
    out = np.zeros(starts.size, dtype=bool)
    np.logical_or.at(out, seg, hit)
    return out


def _dp_indices(cr: np.ndarray, tolerance_cells: float) -> np.ndarray:
    """Indices of the points Douglas-Peucker keeps (first and last always)."""
    if len(cr) <= 2 or tolerance_cells <= 0:
        return np.arange(len(cr))
    pts = cr.astype(np.float32)
    kept = cv2.approxPolyDP(pts.reshape(-1, 1, 2), float(tolerance_cells), False).reshape(-1, 2)
    idx = []
    j = 0
    for q in kept:  # approxPolyDP returns copies of input points, in order
        while j < len(pts) and not (pts[j, 0] == q[0] and pts[j, 1] == q[1]):
            j += 1
        if j == len(pts):  # pragma: no cover - cv2 always returns input points
            return np.arange(len(cr))
        idx.append(j)
        j += 1
    if idx[-1] != len(cr) - 1:
        idx.append(len(cr) - 1)
    return np.asarray(idx, dtype=np.int64)


def thin_path(xy: np.ndarray, grid: OccupancyGrid, tolerance_cells: float = 1.0,
              clearance_cells: int = 1) -> list[np.ndarray]:
    """The polylines to draw for the driven path ``xy`` ((N, 2) world points) on ``grid``.

    Returns (M, 2) world arrays of at least 2 points each; none of their segments passes over an
    occupied cell, and a simplified segment also keeps ``clearance_cells`` away from one.
    """
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    xy = xy[np.isfinite(xy).all(axis=1)]
    if len(xy) < 2:
        return []
    keep = np.ones(len(xy), dtype=bool)
    keep[1:] = np.abs(np.diff(xy, axis=0)).max(axis=1) > 0  # drop repeats
    xy = xy[keep]
    if len(xy) < 2:
        return []
    occupied = np.asarray(grid.data) >= OCCUPIED_MIN
    k = 2 * max(0, int(clearance_cells)) + 1
    near = cv2.dilate(occupied.astype(np.uint8), np.ones((k, k), np.uint8)) > 0 if k > 1 else occupied
    cr = _to_cells(xy, grid)
    # Split where the record itself jumps over a wall.
    i = np.arange(len(xy) - 1)
    broken = np.flatnonzero(_segments_hit(cr, i, i + 1, occupied))
    bounds = np.concatenate([[0], broken + 1, [len(xy)]])
    pieces: list[np.ndarray] = []
    for s, e in zip(bounds[:-1], bounds[1:], strict=True):
        if e - s < 2:
            continue
        sub = cr[s:e]
        idx = _dp_indices(sub, tolerance_cells)
        bad = _segments_hit(sub, idx[:-1], idx[1:], near)
        if bad.any():
            out = [idx[:1]]
            for k2 in range(len(idx) - 1):
                a, b = idx[k2], idx[k2 + 1]
                out.append(np.arange(a + 1, b + 1) if bad[k2] else idx[k2 + 1:k2 + 2])
            idx = np.concatenate(out)
        pieces.append(xy[s:e][idx])
    return pieces
