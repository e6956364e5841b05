"""A move_base-like global costmap: obstacles inflated by the robot radius, unknown allowed."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from vlmexplore.core.grid import OCCUPIED, UNKNOWN, OccupancyGrid

HALF_DIAGONAL = 0.7072  # half a cell's diagonal, in cells


@dataclass
class Costmap:
    """Traversability and cost for the robot's centre on an occupancy grid (row 0 = lowest y)."""

    grid: OccupancyGrid
    clearance: np.ndarray  # float32 metres from each cell centre to the nearest occupied cell centre
    traversable: np.ndarray  # bool: the robot's centre may be here
    cost: np.ndarray  # float64 per-cell traversal cost (inf where not traversable)

    @classmethod
    def build(
        cls,
        grid: OccupancyGrid,
        robot_radius_m: float,
        inflation_m: float = 0.0,
        allow_unknown: bool = True,
        cost_near_wall: float = 2.0,
    ) -> Costmap:
        occ = grid.data == OCCUPIED
        src = np.where(occ, 0, 255).astype(np.uint8)
        clearance = cv2.distanceTransform(src, cv2.DIST_L2, cv2.DIST_MASK_PRECISE).astype(np.float32)
        clearance *= grid.resolution
        # A cell is lethal when its centre may be nearer than the radius to an obstacle cell's
        # boundary: centre-to-centre distance minus half a cell diagonal bounds the distance to the
        # nearest point of that cell (so a path on traversable cells never touches a known wall).
        radius = robot_radius_m + inflation_m
        traversable = clearance - HALF_DIAGONAL * grid.resolution >= radius - 1e-6
        if not allow_unknown:
            traversable &= grid.data != UNKNOWN
        cost = np.ones(grid.data.shape, dtype=np.float64)
        if cost_near_wall > 0:
            # Cheaper to stay central: linear penalty up to 2 x radius beyond the lethal zone.
            band = np.clip(1.0 - (clearance - radius) / max(radius, 1e-3), 0.0, 1.0)
            cost += cost_near_wall * band
        cost[~traversable] = np.inf
        return cls(grid=grid, clearance=clearance, traversable=traversable, cost=cost)

    def is_traversable_xy(self, x: float, y: float) -> bool:
        r, c = self.grid.world_to_cell(x, y)
        return self.grid.in_bounds(r, c) and bool(self.traversable[r, c])

    def nearest_traversable(self, x: float, y: float, max_m: float) -> tuple[int, int] | None:
        """The traversable cell nearest (x, y) within ``max_m``, as (row, col), or None."""
        g = self.grid
        r0, c0 = g.world_to_cell(x, y)
        k = int(np.ceil(max_m / g.resolution)) + 1
        rlo, rhi = max(0, r0 - k), min(g.height, r0 + k + 1)
        clo, chi = max(0, c0 - k), min(g.width, c0 + k + 1)
        if rlo >= rhi or clo >= chi:
            return None
        win = self.traversable[rlo:rhi, clo:chi]
        rr, cc = np.nonzero(win)
        if rr.size == 0:
            return None
        rr = rr + rlo
        cc = cc + clo
        d2 = (rr - r0) ** 2 + (cc - c0) ** 2
        i = int(np.argmin(d2))
        if np.sqrt(d2[i]) * g.resolution > max_m:
            return None
        return int(rr[i]), int(cc[i])
