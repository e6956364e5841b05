"""Resampling a world to a coarser cell size (the simulator's working grid).

Maps drawn finer than the mapper's cell (RTAB-Map's ``Grid/CellSize`` is 0.05 m by default) are
resampled before simulation: a coarse cell is a wall when any part of it is wall (walls never get
thinner or open up), out of bounds when most of it is out of bounds, and free otherwise.
"""

from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np

from vlmexplore.worlds.world import FREE, OUT_OF_BOUNDS, WALL, World


def resample(world: World, cell_m: float) -> World:
    """``world`` on cells of ``cell_m`` metres (returned unchanged if it is not finer than that)."""
    if cell_m <= 0 or world.resolution >= cell_m - 1e-9:
        return world
    w_m, h_m = world.size_m
    width = max(1, int(round(w_m / cell_m)))
    height = max(1, int(round(h_m / cell_m)))

    def frac(mask: np.ndarray) -> np.ndarray:
        return cv2.resize(mask.astype(np.float32), (width, height), interpolation=cv2.INTER_AREA)

    wall = frac(world.cells == WALL)
    oob = frac(world.cells == OUT_OF_BOUNDS)
    cells = np.full((height, width), FREE, dtype=np.uint8)
    cells[oob > 0.5] = OUT_OF_BOUNDS
    cells[wall > 1e-6] = WALL
    labels = None
    if world.labels is not None:
        labels = cv2.resize(world.labels.astype(np.int32), (width, height), interpolation=cv2.INTER_NEAREST)
    res = w_m / width  # keep the metric size exact (cells may differ from cell_m by a hair)
    return replace(world, cells=cells, resolution=float(res), labels=labels,
                   source=f"{world.source} (resampled to {res:.4f} m)")
