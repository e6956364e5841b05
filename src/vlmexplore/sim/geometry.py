"""Ground-truth fields precomputed once per world: blocked mask, distance field, navigable area.

All distances are metres between cell centres. ``clearance_m`` is the distance from a cell's
centre to the nearest face of a blocked cell (``distance_m - resolution / 2``): the robot's centre
may occupy a cell when its clearance is at least the robot radius. Positions are resolved to the
cell that holds them (the grid is the simulator's spatial resolution).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from vlmexplore.core.errors import UserError
from vlmexplore.worlds.world import World


class SimError(UserError):
    """A simulation setup problem meant for the user (a start pose in a wall, ...)."""


def blocked_mask(world: World) -> np.ndarray:
    """True where the robot cannot go and sensors cannot see through (walls, out of bounds)."""
    return np.asarray(world.cells != 0)


def distance_field_m(blocked: np.ndarray, resolution: float) -> np.ndarray:
    """float32 (H, W): Euclidean distance from each cell centre to the nearest blocked cell centre.

    Blocked cells get 0. Outside the grid counts as blocked (the border is a wall), so a world with
    no blocked cells still has finite distances.
    """
    free = np.pad(~blocked, 1, constant_values=False).astype(np.uint8)
    d = cv2.distanceTransform(free, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    return (d[1:-1, 1:-1] * np.float32(resolution)).astype(np.float32)


def clearance_field_m(distance_m: np.ndarray, resolution: float) -> np.ndarray:
    """Distance from a cell centre to the nearest blocked cell's face (negative inside walls)."""
    out = distance_m - np.float32(0.5 * resolution)
    out[distance_m <= 0] = -np.float32(0.5 * resolution)
    return out


def navigable_mask(clearance_m: np.ndarray, robot_radius_m: float, start_rc: tuple[int, int]) -> np.ndarray:
    """Cells the robot's centre can reach from ``start_rc``: clearance >= radius, 4-connected.

    4-connectivity is the conservative choice: the swept collision check of the kinematics can
    follow any 4-connected chain of such cells, but not every diagonal pinch.
    """
    ok = (clearance_m >= robot_radius_m - 1e-6).astype(np.uint8)
    r, c = start_rc
    if not (0 <= r < ok.shape[0] and 0 <= c < ok.shape[1]) or not ok[r, c]:
        return np.zeros(ok.shape, dtype=bool)
    _, lab = cv2.connectedComponents(ok, connectivity=4)
    return np.asarray(lab == lab[r, c])


@dataclass
class Geometry:
    """The precomputed ground truth the simulator's models share."""

    world: World
    blocked: np.ndarray  # bool (H, W)
    distance_m: np.ndarray  # float32 (H, W)
    clearance_m: np.ndarray  # float32 (H, W)
    robot_radius_m: float

    @classmethod
    def build(cls, world: World, robot_radius_m: float) -> Geometry:
        if world.cells.ndim != 2 or world.cells.size == 0:
            raise SimError(f"world {world.name!r} has an empty grid")
        if not (world.resolution > 0):
            raise SimError(f"world {world.name!r} has a non-positive resolution {world.resolution}")
        blocked = blocked_mask(world)
        dist = distance_field_m(blocked, world.resolution)
        return cls(world, blocked, dist, clearance_field_m(dist, world.resolution), float(robot_radius_m))

    def cell_of(self, x: float, y: float) -> tuple[int, int]:
        res = self.world.resolution
        ox, oy = self.world.origin[0], self.world.origin[1]
        return int(np.floor((y - oy) / res)), int(np.floor((x - ox) / res))

    def clearance_at(self, x: float, y: float) -> float:
        """Clearance (m) of the cell holding (x, y); negative outside the grid or in a wall."""
        r, c = self.cell_of(x, y)
        if 0 <= r < self.clearance_m.shape[0] and 0 <= c < self.clearance_m.shape[1]:
            return float(self.clearance_m[r, c])
        return -1.0

    def is_free_for_robot(self, x: float, y: float) -> bool:
        return self.clearance_at(x, y) >= self.robot_radius_m - 1e-6

    def navigable(self, start_x: float, start_y: float) -> np.ndarray:
        return navigable_mask(self.clearance_m, self.robot_radius_m, self.cell_of(start_x, start_y))

    def check_start(self, x: float, y: float) -> None:
        """Raise :class:`SimError` (one line) when the robot cannot stand at (x, y)."""
        r, c = self.cell_of(x, y)
        h, w = self.blocked.shape
        name = self.world.name
        if not (0 <= r < h and 0 <= c < w):
            raise SimError(f"start ({x:.2f}, {y:.2f}) lies outside world {name!r}")
        cell = int(self.world.cells[r, c])
        if cell != 0:
            what = "a wall" if cell == 1 else "out-of-bounds space"
            raise SimError(f"start ({x:.2f}, {y:.2f}) lies in {what} of world {name!r}")
        clr = float(self.clearance_m[r, c])
        if clr < self.robot_radius_m - 1e-6:
            raise SimError(
                f"start ({x:.2f}, {y:.2f}) is {max(clr, 0.0):.2f} m from a wall in world {name!r}; "
                f"the robot needs {self.robot_radius_m:.2f} m"
            )
