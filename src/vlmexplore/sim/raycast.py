"""Precomputed ray tables: integer cell walks shared by the depth camera, mapper, renderer, coverage.

A table holds, for ``n`` directions, the 4-connected walk of cells (an exact grid traversal, the
Amanatides-Woo DDA) that a ray from a cell's centre crosses, as (row, col) offsets, with the
distance along the ray at which it enters each cell and which kind of cell face it crossed. A
4-connected walk cannot slip between two blocked cells that touch only at a corner, so a
rasterised diagonal wall stays opaque.

Rays are cast from the centre of the cell holding the sensor; hit distances are then measured
exactly from the true position to the crossed face line (exact for straight walls).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from vlmexplore.sim import kernels


@dataclass(frozen=True)
class RayTable:
    angles: np.ndarray  # float64 (n,) direction of each ray, radians CCW from +x
    dr: np.ndarray  # int16 (n, L) row offsets of the cells walked
    dc: np.ndarray  # int16 (n, L) column offsets
    t_enter: np.ndarray  # float32 (n, L) distance (cells) at which the ray enters the cell
    side: np.ndarray  # int8 (n, L): 0 crossed a vertical face (x = const), 1 a horizontal one, -1 start

    @property
    def n(self) -> int:
        return int(self.angles.shape[0])

    @property
    def length(self) -> int:
        return int(self.dr.shape[1])

    def direction_index(self, angles: np.ndarray) -> np.ndarray:
        """Index of the table direction nearest to each angle (table directions are uniform)."""
        k = np.rint(np.asarray(angles) * (self.n / (2.0 * math.pi))).astype(np.int64)
        return np.mod(k, self.n)


def _walk(angles: np.ndarray, length: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    n = angles.shape[0]
    dx = np.cos(angles)
    dy = np.sin(angles)
    eps = 1e-12
    step_x = np.where(dx >= 0, 1, -1).astype(np.int16)
    step_y = np.where(dy >= 0, 1, -1).astype(np.int16)
    with np.errstate(divide="ignore"):
        t_dx = np.where(np.abs(dx) > eps, 1.0 / np.abs(dx), np.inf)
        t_dy = np.where(np.abs(dy) > eps, 1.0 / np.abs(dy), np.inf)
    t_mx = 0.5 * t_dx
    t_my = 0.5 * t_dy
    cx = np.zeros(n, dtype=np.int16)
    cy = np.zeros(n, dtype=np.int16)
    dr = np.zeros((n, length), dtype=np.int16)
    dc = np.zeros((n, length), dtype=np.int16)
    te = np.zeros((n, length), dtype=np.float32)
    sd = np.full((n, length), -1, dtype=np.int8)
    for k in range(1, length):
        go_x = t_mx < t_my
        t = np.where(go_x, t_mx, t_my)
        cx = np.where(go_x, cx + step_x, cx).astype(np.int16)
        cy = np.where(go_x, cy, cy + step_y).astype(np.int16)
        t_mx = np.where(go_x, t_mx + t_dx, t_mx)
        t_my = np.where(go_x, t_my, t_my + t_dy)
        dr[:, k] = cy
        dc[:, k] = cx
        te[:, k] = t
        sd[:, k] = np.where(go_x, 0, 1)
    return dr, dc, te, sd


@lru_cache(maxsize=8)
def uniform_table(n_dirs: int, reach_cells: int) -> RayTable:
    """``n_dirs`` uniform directions, walks long enough to reach ``reach_cells`` in any direction."""
    angles = np.arange(n_dirs, dtype=np.float64) * (2.0 * math.pi / n_dirs)
    length = int(math.ceil(reach_cells * math.sqrt(2.0))) + 3
    dr, dc, te, sd = _walk(angles, length)
    for a in (dr, dc, te, sd):
        a.setflags(write=False)
    return RayTable(angles, dr, dc, te, sd)


@dataclass(frozen=True)
class DiscTable:
    """Rays from a cell centre to every cell of the disc of radius ``radius_cells`` (inclusive).

    Every cell whose centre lies within the radius appears on at least one ray; entries past a
    ray's end repeat its last cell (harmless duplicates), so the table is rectangular.
    """

    angles: np.ndarray  # (n,)
    dr: np.ndarray  # int16 (n, L)
    dc: np.ndarray  # int16 (n, L)
    radius_cells: float


@lru_cache(maxsize=8)
def disc_table(radius_cells: float) -> DiscTable:
    r_int = max(1, int(math.ceil(radius_cells)))
    yy, xx = np.mgrid[-r_int : r_int + 1, -r_int : r_int + 1]
    in_disc = xx.astype(np.int64) ** 2 + yy.astype(np.int64) ** 2 <= radius_cells**2 + 1e-9
    length = 2 * r_int + 3
    n = max(16, int(math.ceil(2.0 * math.pi * max(radius_cells, 1.0) * 1.05)))
    while True:
        # Uniform directions, about one per cell of the circumference, cover every cell of the disc.
        angles = np.arange(n, dtype=np.float64) * (2.0 * math.pi / n)
        dr, dc, _, _ = _walk(angles, length)
        inside = dr.astype(np.int32) ** 2 + dc.astype(np.int32) ** 2 <= radius_cells**2 + 1e-9
        inside = np.logical_and.accumulate(inside, axis=1)
        hit = np.zeros(in_disc.shape, dtype=bool)
        hit[dr[inside] + r_int, dc[inside] + r_int] = True
        if not (in_disc & ~hit).any():
            break
        n = int(n * 1.1) + 1
    last = inside.sum(axis=1) - 1  # >= 0: the start cell is always inside
    rows = np.arange(angles.size)
    dr = np.where(inside, dr, dr[rows, last][:, None]).astype(np.int16)
    dc = np.where(inside, dc, dc[rows, last][:, None]).astype(np.int16)
    keep = int(last.max()) + 1  # trim columns that are pure padding
    dr = np.ascontiguousarray(dr[:, :keep])
    dc = np.ascontiguousarray(dc[:, :keep])
    for arr in (angles, dr, dc):
        arr.setflags(write=False)
    return DiscTable(angles, dr, dc, float(radius_cells))


class PaddedGrid:
    """A blocked mask padded with a blocked border wide enough that no table walk leaves the array.

    ``flat(r, c)`` gives the flat index of grid cell (r, c) in the padded array; table offsets
    become flat offsets with :meth:`flat_offsets`.
    """

    def __init__(self, blocked: np.ndarray, pad: int) -> None:
        self.pad = int(pad)
        self.h, self.w = blocked.shape
        self.wp = self.w + 2 * self.pad
        self.hp = self.h + 2 * self.pad
        padded = np.ones((self.hp, self.wp), dtype=bool)
        padded[self.pad : self.pad + self.h, self.pad : self.pad + self.w] = blocked
        self.blocked = padded.ravel()

    def flat(self, r: int, c: int) -> int:
        return (r + self.pad) * self.wp + (c + self.pad)

    def flat_offsets(self, dr: np.ndarray, dc: np.ndarray) -> np.ndarray:
        return (dr.astype(np.int32) * np.int32(self.wp) + dc.astype(np.int32)).astype(np.int32)

    def unflat(self, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Padded flat indices -> grid (row, col) (may lie outside the grid)."""
        r, c = np.divmod(idx, self.wp)
        return r - self.pad, c - self.pad

    def inner_flat(self, idx: np.ndarray) -> np.ndarray:
        """Padded flat indices of cells inside the grid -> flat indices of the unpadded grid."""
        r, c = self.unflat(idx)
        return r * self.w + c


def first_blocked(blocked_flat: np.ndarray, flat_off: np.ndarray, dirs: np.ndarray | None, base: int,
                  start: int = 0, chunk: int = 48) -> np.ndarray:
    """Index along each walk ``flat_off[dirs[i]]`` (from flat cell ``base``) of the first blocked
    cell; -1 when the walk has none. ``dirs=None`` means every row of ``flat_off``. Entries before
    ``start`` are known to be open (the caller's distance field says so) and are skipped. Walks are
    tested in growing chunks, so rays that stop early (most, indoors) cost little."""
    length = flat_off.shape[1]
    n = flat_off.shape[0] if dirs is None else dirs.shape[0]
    start = max(0, min(int(start), length - 1))
    k = kernels.first_blocked.compiled()
    if k is not None:
        all_rows = np.arange(n, dtype=np.int64) if dirs is None else dirs.astype(np.int64, copy=False)
        return k(blocked_flat, flat_off, all_rows, int(base), start)  # type: ignore[no-any-return]
    first = np.full(n, -1, dtype=np.int64)
    todo = np.arange(n)
    rows = todo if dirs is None else dirs
    b = np.int32(base)
    while todo.size and start < length:
        stop = min(length, start + chunk)
        blk = np.take(blocked_flat, flat_off[rows, start:stop] + b)
        k = np.argmax(blk, axis=1)
        found = blk[np.arange(todo.size), k]
        first[todo[found]] = start + k[found]
        keep = ~found
        todo = todo[keep]
        rows = rows[keep]
        start = stop
        chunk *= 2
    return first


def ragged_prefix(flat_off: np.ndarray, counts: np.ndarray, skip: int = 0) -> np.ndarray:
    """Concatenation of ``flat_off[i, skip:counts[i]]`` over the rows (flat_off must be C-contiguous)."""
    counts = np.maximum(counts.astype(np.int64) - skip, 0)
    total = int(counts.sum())
    length = flat_off.shape[1]
    starts = np.cumsum(counts) - counts
    pos = np.arange(total, dtype=np.int64) - np.repeat(starts - np.arange(counts.size) * length - skip, counts)
    return np.take(flat_off.ravel(), pos)


def face_distance(padded: PaddedGrid, px: float, py: float, ca: np.ndarray, sa: np.ndarray,
                  hr: np.ndarray, hc: np.ndarray, side: np.ndarray, step_neg_x: np.ndarray,
                  step_neg_y: np.ndarray, t_fallback: np.ndarray) -> np.ndarray:
    """Distance (cells) from the true sensor position (px, py) (cell units) along (ca, sa) to the
    face line through which the table walk entered hit cell (hr, hc): exact for straight walls.

    The answer is kept only where it is consistent with the grid: the true ray's point just past it
    lies in a blocked cell and the point just before it in an open one. Elsewhere (corners,
    staircases of rasterised diagonal walls) ``t_fallback`` is used (the walk's own distance)."""
    k = kernels.face_distance.compiled()
    if k is not None:
        return k(padded.blocked, padded.hp, padded.wp, padded.pad, float(px), float(py),  # type: ignore[no-any-return]
                               ca, sa, hr.astype(np.int64, copy=False), hc.astype(np.int64, copy=False), side,
                               step_neg_x, step_neg_y, t_fallback.astype(np.float64, copy=False))
    with np.errstate(divide="ignore", invalid="ignore"):
        xb = hc + step_neg_x
        yb = hr + step_neg_y
        t = np.where(side == 0, (xb - px) / ca, (yb - py) / sa)
    ok = np.isfinite(t) & (t >= 0) & (t < 1e6)
    t = np.where(ok, t, t_fallback)
    eps = 1e-3
    hp, wp, pad = padded.hp, padded.wp, padded.pad

    def blocked_at(tt: np.ndarray) -> np.ndarray:
        c = np.clip(np.floor(px + tt * ca).astype(np.int64) + pad, 0, wp - 1)
        r = np.clip(np.floor(py + tt * sa).astype(np.int64) + pad, 0, hp - 1)
        return np.take(padded.blocked, r * wp + c)

    ok &= blocked_at(t + eps) & ~blocked_at(np.maximum(t - eps, 0.0))
    return np.maximum(np.where(ok, t, t_fallback), 0.0)
