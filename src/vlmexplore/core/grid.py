"""Occupancy grids in the nav_msgs/OccupancyGrid convention.

``data`` is int8, row-major, shape (height, width); row 0 is at the origin (lowest y),
column 0 at the lowest x. Values: -1 unknown, 0 free, 100 occupied. The origin is the world
pose (x, y, yaw) of the corner of cell (0, 0); like most of the ROS stack we keep the yaw for
reporting but treat the grid as axis-aligned with the world frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

UNKNOWN = -1
FREE = 0
OCCUPIED = 100


def world_to_cell(origin: tuple[float, float, float], resolution: float, x: float, y: float) -> tuple[int, int]:
    """(row, col) of the cell holding world point (x, y) on a grid with this origin and resolution."""
    return (int(np.floor((y - origin[1]) / resolution)), int(np.floor((x - origin[0]) / resolution)))


def cell_to_world(origin: tuple[float, float, float], resolution: float, row: float, col: float) -> tuple[float, float]:
    """World (x, y) of the centre of cell (row, col)."""
    return (origin[0] + (float(col) + 0.5) * resolution, origin[1] + (float(row) + 0.5) * resolution)


@dataclass
class OccupancyGrid:
    data: np.ndarray  # int8 (height, width)
    resolution: float  # metres per cell
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)  # x, y, yaw of cell (0, 0)'s corner

    @property
    def height(self) -> int:
        return int(self.data.shape[0])

    @property
    def width(self) -> int:
        return int(self.data.shape[1])

    def world_to_cell(self, x: float, y: float) -> tuple[int, int]:
        """(row, col) of the cell holding world point (x, y); may lie outside the grid."""
        return world_to_cell(self.origin, self.resolution, x, y)

    def cell_to_world(self, row: float, col: float) -> tuple[float, float]:
        """World (x, y) of the centre of cell (row, col)."""
        return cell_to_world(self.origin, self.resolution, row, col)

    def cells_to_world(self, rc: np.ndarray) -> np.ndarray:
        """(N, 2) array of (row, col) -> (N, 2) array of world (x, y) cell centres."""
        rc = np.asarray(rc, dtype=float).reshape(-1, 2)
        xy = np.empty_like(rc)
        xy[:, 0] = self.origin[0] + (rc[:, 1] + 0.5) * self.resolution
        xy[:, 1] = self.origin[1] + (rc[:, 0] + 0.5) * self.resolution
        return xy

    def in_bounds(self, row: int, col: int) -> bool:
        return 0 <= row < self.height and 0 <= col < self.width

    def copy(self) -> OccupancyGrid:
        return OccupancyGrid(self.data.copy(), self.resolution, self.origin)

    @property
    def free(self) -> np.ndarray:
        return self.data == FREE

    @property
    def unknown(self) -> np.ndarray:
        return self.data == UNKNOWN

    @property
    def occupied(self) -> np.ndarray:
        return self.data == OCCUPIED
