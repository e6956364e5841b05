"""The ground truth of a simulated building.

Besides its cells a world may carry what only the RGB camera needs: ``furniture`` (boxes whose
footprints are already WALL cells, so every sensor but the camera treats them as obstacles),
``doors`` (the openings cut through walls, for door frames and lintels) and ``dark`` (the ids of
unlit rooms).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from vlmexplore.core.errors import UserError
from vlmexplore.core.grid import OccupancyGrid, cell_to_world, world_to_cell

# Ground-truth cell classes (uint8).
FREE = 0
WALL = 1
OUT_OF_BOUNDS = 2  # cells the map marks unknown, or outside the building: not traversable, opaque


class WorldError(UserError):
    """A world that cannot be loaded or used (message is one line, for the user)."""


@dataclass(frozen=True)
class Box:
    """One part of a piece of furniture (or a door's lintel): an axis-aligned box in metres."""

    kind: str  # what it is, for the renderer's colours ("desk", "chair", "bed", "shelving", ...)
    x0: float
    y0: float
    x1: float
    y1: float
    z0: float  # bottom, metres above the floor
    z1: float  # top
    room: int = 0  # the label id of the room it stands in (0 = none)


@dataclass
class World:
    """A building: free / wall / out-of-bounds cells on a grid (row 0 at the lowest y)."""

    name: str
    cells: np.ndarray  # uint8 (height, width) of FREE / WALL / OUT_OF_BOUNDS
    resolution: float  # metres per cell
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)  # world pose of cell (0, 0)'s corner
    start: tuple[float, float, float] | None = None  # default start pose (x, y, yaw), if the source gives one
    labels: np.ndarray | None = None  # int32 (height, width): room id per cell, 0 = none
    label_names: dict[int, str] = field(default_factory=dict)  # room id -> category ("Bedroom", "corridor")
    source: str = ""  # file path, or "generated:STYLE:SEED:WxH"
    license: str = ""
    furniture: tuple[Box, ...] = ()  # boxes drawn by the camera; their footprints are WALL cells
    doors: tuple[tuple[float, float, float, float], ...] = ()  # openings (x0, y0, x1, y1) cut through walls
    dark: frozenset[int] = frozenset()  # label ids of unlit rooms (the camera draws them near black)

    @property
    def height(self) -> int:
        return int(self.cells.shape[0])

    @property
    def width(self) -> int:
        return int(self.cells.shape[1])

    @property
    def free(self) -> np.ndarray:
        return self.cells == FREE

    @property
    def blocked(self) -> np.ndarray:
        """Walls and out-of-bounds: what the robot cannot enter and sensors cannot see through."""
        return self.cells != FREE

    def as_occupancy(self) -> OccupancyGrid:
        """The ground truth as a nav_msgs-style grid (free 0, wall 100, out of bounds -1)."""
        data = np.full(self.cells.shape, -1, dtype=np.int8)
        data[self.cells == FREE] = 0
        data[self.cells == WALL] = 100
        return OccupancyGrid(data, self.resolution, self.origin)

    def world_to_cell(self, x: float, y: float) -> tuple[int, int]:
        return world_to_cell(self.origin, self.resolution, x, y)

    def cell_to_world(self, row: float, col: float) -> tuple[float, float]:
        return cell_to_world(self.origin, self.resolution, row, col)

    @property
    def size_m(self) -> tuple[float, float]:
        return self.width * self.resolution, self.height * self.resolution
