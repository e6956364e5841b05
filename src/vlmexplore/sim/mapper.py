"""An occupancy mapper like RTAB-Map's 2D grid: log-odds per cell, free-space ray clearing.

Each scan updates a cell at most once (as RTAB-Map builds one local grid per scan and then merges
it): the cells a beam crossed get ``log_odds_miss``, the end cell of a beam with a return gets
``log_odds_hit`` (a hit wins over a miss in the same scan), clamped to
[``log_odds_min``, ``log_odds_max``]. The int8 grid (-1 unknown, 0 free, 100 occupied) is kept up
to date only where the log-odds changed, so reading it costs nothing; ``version`` counts the scans
that changed it.
"""

from __future__ import annotations

import copy

import numpy as np

from vlmexplore.core.config import SimConfig
from vlmexplore.core.grid import OccupancyGrid
from vlmexplore.sim import kernels
from vlmexplore.sim.depth import Scan
from vlmexplore.sim.raycast import PaddedGrid


class OccupancyMapper:
    def __init__(self, shape: tuple[int, int], resolution: float, origin: tuple[float, float, float],
                 cfg: SimConfig, padded: PaddedGrid) -> None:
        self.shape = shape
        self.resolution = float(resolution)
        self.origin = (float(origin[0]), float(origin[1]), float(origin[2]))
        self.padded = padded
        n = padded.hp * padded.wp
        # Log-odds and the int8 map live on the padded grid so scan indices need no conversion;
        # the border is never written (walks stop at the first blocked cell, hits outside are dropped).
        self._lo = np.zeros(n, dtype=np.float32)
        self._map_pad = np.full((padded.hp, padded.wp), -1, dtype=np.int8)
        self._flat_map = self._map_pad.ravel()
        p = padded.pad
        self._view = self._map_pad[p : p + shape[0], p : p + shape[1]]
        self._inside = np.zeros(n, dtype=bool)
        self._inside.reshape(padded.hp, padded.wp)[p : p + shape[0], p : p + shape[1]] = True
        self._scratch = np.zeros(n, dtype=bool)
        self._mark: np.ndarray | None = None  # the compiled update's per-cell marks (all 0 between scans)
        self.hit = np.float32(cfg.log_odds_hit)
        self.miss = np.float32(cfg.log_odds_miss)
        self.lo_min = np.float32(cfg.log_odds_min)
        self.lo_max = np.float32(cfg.log_odds_max)
        self.occ_thr = np.float32(cfg.log_odds_occupied)
        self.free_thr = np.float32(cfg.log_odds_free)
        self.version = 0
        self._snapshot: OccupancyGrid | None = None
        self._snapshot_version = -1

    def _classify(self, lo: np.ndarray) -> np.ndarray:
        out = np.full(lo.shape, -1, dtype=np.int8)
        out[lo > self.occ_thr] = 100
        out[lo < self.free_thr] = 0
        return out

    def update(self, scan: Scan) -> bool:
        """Integrate one scan; returns True when the int8 map changed."""
        k = kernels.map_update.compiled()
        if k is not None:
            if self._mark is None:
                self._mark = np.zeros(self._lo.shape[0], dtype=np.uint8)
            changed = bool(k(self._lo, self._flat_map, self._mark, self._inside, scan.miss_idx, scan.hit_idx,
                                        self.miss, self.hit, self.lo_min, self.lo_max, self.occ_thr, self.free_thr))
            if changed:
                self.version += 1
            return changed
        hits = scan.hit_idx
        if hits.size:
            hits = hits[np.take(self._inside, hits)]
        miss = scan.miss_idx
        if hits.size and miss.size:
            self._scratch[hits] = True
            miss = miss[~np.take(self._scratch, miss)]
            self._scratch[hits] = False
        lo = self._lo
        changed = False
        for cells, delta in ((miss, self.miss), (hits, self.hit)):
            if cells.size == 0:
                continue
            # Fancy assignment with repeated indices writes the same value: one update per cell.
            new = np.clip(np.take(lo, cells) + delta, self.lo_min, self.lo_max)
            lo[cells] = new
            cls = self._classify(new)
            diff = cls != np.take(self._flat_map, cells)
            if diff.any():
                self._flat_map[cells[diff]] = cls[diff]
                changed = True
        if changed:
            self.version += 1
        return changed

    @property
    def data_view(self) -> np.ndarray:
        """The live int8 map (H, W); do not write to it."""
        return self._view

    def grid(self) -> OccupancyGrid:
        """The current map as an OccupancyGrid; a read-only snapshot, copied once per version."""
        if self._snapshot is None or self._snapshot_version != self.version:
            data = self._view.copy()
            data.setflags(write=False)
            self._snapshot = OccupancyGrid(data, self.resolution, self.origin)
            self._snapshot_version = self.version
        return self._snapshot

    def fork(self) -> OccupancyMapper:
        """An independent copy: the log-odds and the map are copied, the fixed tables shared."""
        new = copy.copy(self)
        new._lo = self._lo.copy()
        new._map_pad = self._map_pad.copy()
        new._flat_map = new._map_pad.ravel()
        p = self.padded.pad
        new._view = new._map_pad[p : p + self.shape[0], p : p + self.shape[1]]
        new._scratch = np.zeros_like(self._scratch)
        new._mark = None
        return new

    def log_odds(self) -> np.ndarray:
        p = self.padded.pad
        return self._lo.reshape(self.padded.hp, self.padded.wp)[p : p + self.shape[0], p : p + self.shape[1]].copy()
