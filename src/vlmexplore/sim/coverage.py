"""The paper's privileged coverage measure (Habitat's fog of war on the top-down map).

At each pose every cell within ``coverage_radius_m`` (5.0 m) that is in line of sight is revealed,
over 360 degrees (the paper's setting) or a field of view centred on the heading (90 degrees,
Habitat's ``FogOfWarConfig`` default). Walls and out-of-bounds cells block the view (they are
revealed themselves, as the face you see). Coverage = revealed navigable cells / navigable cells.

Line of sight is traced from the centre of the cell holding the robot along 4-connected cell
walks toward every cell of the disc (a walk cannot slip between blocked cells that touch at a
corner). A cell is revealed when its centre is within the radius and in the field of view.
"""

from __future__ import annotations

import copy
import math

import cv2
import numpy as np

from vlmexplore.sim import kernels
from vlmexplore.sim.raycast import DiscTable, PaddedGrid, disc_table, first_blocked, ragged_prefix
from vlmexplore.worlds.world import World


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2.0 * np.pi) - np.pi


class CoverageTracker:
    """Accumulates the revealed mask and the coverage fraction, incrementally."""

    def __init__(self, padded: PaddedGrid, resolution: float, origin: tuple[float, float, float],
                 navigable: np.ndarray, radius_m: float, fov_deg: float) -> None:
        self.padded = padded
        self.res = float(resolution)
        self.ox, self.oy = float(origin[0]), float(origin[1])
        self.fov = math.radians(fov_deg)
        self.full_circle = fov_deg >= 360.0 - 1e-9
        self.table: DiscTable = disc_table(radius_m / self.res)
        if padded.pad < int(math.ceil(radius_m / self.res)) + 2:
            raise ValueError("padding too small for the coverage radius")
        self.flat_off = padded.flat_offsets(self.table.dr, self.table.dc)
        n = padded.hp * padded.wp
        self._revealed = np.zeros(n, dtype=bool)
        p = padded.pad
        h, w = navigable.shape
        self._nav = np.zeros(n, dtype=bool)
        self._nav.reshape(padded.hp, padded.wp)[p : p + h, p : p + w] = navigable
        self.nav_total = int(navigable.sum())
        self.nav_revealed = 0
        self._last_cell: tuple[int, int] | None = None
        self._inner_order: tuple[np.ndarray, np.ndarray] | None = None  # shared with forks: it never changes
        self._all_rows: np.ndarray | None = None
        self._no_cells = np.zeros(0, dtype=np.int32)
        self._shape = (h, w)
        # Distance (cells) from each cell centre to the nearest blocked cell centre.
        blocked = padded.blocked.reshape(padded.hp, padded.wp)[p : p + h, p : p + w]
        free = np.pad(~blocked, 1, constant_values=False).astype(np.uint8)
        self._dist = cv2.distanceTransform(free, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)[1:-1, 1:-1]

    def _rows_for(self, yaw: float) -> np.ndarray | None:
        if self.full_circle:
            return None
        return np.flatnonzero(np.abs(_wrap(self.table.angles - yaw)) <= self.fov / 2.0 + 1e-9)

    def update(self, x: float, y: float, yaw: float) -> bool:
        """Reveal from pose; returns False when skipped (same cell with a 360-degree view)."""
        r = int(math.floor((y - self.oy) / self.res))
        c = int(math.floor((x - self.ox) / self.res))
        if self.full_circle and self._last_cell == (r, c):
            return False
        self._last_cell = (r, c)
        rows = self._rows_for(yaw)
        base = self.padded.flat(r, c)
        # Cells nearer than the distance field's value are open: skip that part of every walk.
        j0 = int(self._dist[r, c]) - 1 if 0 <= r < self._dist.shape[0] and 0 <= c < self._dist.shape[1] else 0
        k = kernels.reveal.compiled()
        if k is not None:
            if rows is None:
                if self._all_rows is None:
                    self._all_rows = np.arange(self.flat_off.shape[0], dtype=np.int64)
                rows = self._all_rows
            start = max(0, min(j0, self.flat_off.shape[1] - 1))
            skip = j0 if rows is self._all_rows and j0 > 1 else 0
            inner = self._inner(skip) if skip else self._no_cells
            self.nav_revealed += int(k(self.padded.blocked, self.flat_off, rows, int(base), start, inner, skip,
                                              self._revealed, self._nav))
            return True
        off = self.flat_off if rows is None else self.flat_off[rows]
        # A walk sees its cells up to and including the first blocked one (the wall face).
        first = first_blocked(self.padded.blocked, off, None, base, start=j0)
        first = np.where(first < 0, off.shape[1] - 1, first)
        b = np.int32(base)
        if rows is None and j0 > 1:
            # Every walk is open before entry j0: those entries are the precomputed set of
            # distinct cells of all walks' first j0 entries; only the rest is gathered per walk.
            cells = np.concatenate([self._inner(j0) + b, ragged_prefix(off, first + 1, skip=j0) + b])
        else:
            cells = ragged_prefix(off, first + 1) + b
        # The newly revealed cells (each counted once) and among them the navigable ones.
        new = cells[~np.take(self._revealed, cells)]
        if new.size:
            self._revealed[new] = True
            new = new[np.take(self._nav, new)]
            if new.size:
                self.nav_revealed += int(np.unique(new).size)
        return True

    def _inner(self, j: int) -> np.ndarray:
        """The distinct flat offsets of every walk's first ``j`` entries."""
        if self._inner_order is None:
            # Each distinct offset with the first entry (column) at which any walk holds it,
            # ordered by that column: the first j entries of all walks are a prefix of it.
            by_column = self.flat_off.T.ravel()
            offsets, first = np.unique(by_column, return_index=True)
            column = first // self.flat_off.shape[0]
            order = np.argsort(column, kind="stable")
            self._inner_order = (offsets[order], column[order])
        offsets, column = self._inner_order
        return offsets[: int(np.searchsorted(column, j))]

    def fork(self) -> CoverageTracker:
        """An independent copy: the revealed mask is copied, the fixed tables shared."""
        new = copy.copy(self)
        new._revealed = self._revealed.copy()
        return new

    @property
    def coverage(self) -> float:
        return self.nav_revealed / self.nav_total if self.nav_total else 0.0

    def revealed_mask(self) -> np.ndarray:
        p = self.padded.pad
        h, w = self._shape
        return self._revealed.reshape(self.padded.hp, self.padded.wp)[p : p + h, p : p + w].copy()


def reveal_along(world: World, xy_yaw: np.ndarray, radius_m: float = 5.0, fov_deg: float = 360.0,
                 navigable: np.ndarray | None = None) -> np.ndarray:
    """Revealed bool mask (H, W) of the fog of war along a trajectory of (x, y, yaw) rows.

    A pure function for recomputing coverage from ``trajectory.csv``; with 360 degrees repeated
    cells are skipped. ``navigable`` is only used to report nothing outside it when given.
    Coverage = ``(mask & navigable).sum() / navigable.sum()``.
    """
    poses = np.asarray(xy_yaw, dtype=np.float64).reshape(-1, 3) if np.size(xy_yaw) else np.zeros((0, 3))
    pad = int(math.ceil(radius_m / world.resolution)) + 4
    padded = PaddedGrid(np.asarray(world.cells != 0), pad)
    nav = navigable if navigable is not None else np.zeros(world.cells.shape, dtype=bool)
    tracker = CoverageTracker(padded, world.resolution, world.origin, nav, radius_m, fov_deg)
    for x, y, yaw in poses:
        tracker.update(float(x), float(y), float(yaw))
    mask = tracker.revealed_mask()
    if navigable is not None:
        mask &= navigable
    return mask
