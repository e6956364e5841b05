"""Hand-made worlds and frontier candidates shared by the tests."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from vlmexplore.core.ports import Frontier, Pose
from vlmexplore.worlds.world import FREE, WALL, World

RES = 0.05


def room(width_m: float, height_m: float, wall: int = 1, res: float = RES) -> World:
    """A rectangular room ``width_m`` x ``height_m`` overall (its walls included): free inside a
    border ``wall`` cells thick, origin (0, 0)."""
    w, h = int(round(width_m / res)), int(round(height_m / res))
    cells = np.full((h, w), WALL, dtype=np.uint8)
    cells[wall:h - wall, wall:w - wall] = FREE
    return World("room", cells, res, (0.0, 0.0, 0.0))


def frontier(index: int, goal: tuple[float, float], points: Sequence[Sequence[float]] | np.ndarray | None = None,
             size: int | None = None, distance_m: float | None = None, pose: Pose | None = None) -> Frontier:
    """A candidate with ``goal`` as its goal and centroid. ``points`` default to the goal alone and
    ``size`` to their number; ``distance_m`` to the distance from ``pose`` (1.0 without one)."""
    pts = np.asarray(points if points is not None else [goal], dtype=float).reshape(-1, 2)
    g = (float(goal[0]), float(goal[1]))
    if distance_m is None:
        distance_m = pose.dist(*g) if pose is not None else 1.0
    return Frontier(index=index, goal=g, centroid=g, points=pts, size=len(pts) if size is None else size,
                    distance_m=distance_m)


def vertical_frontier(index: int, x: float, y0: float, y1: float, pose: Pose | None = None,
                      res: float = RES) -> Frontier:
    """A straight frontier along x = ``x`` from ``y0`` to ``y1`` (one point per cell), its goal the middle point."""
    ys = np.arange(y0, y1, res)
    pts = np.stack([np.full_like(ys, x), ys], axis=1)
    return frontier(index, (x, float(ys[len(ys) // 2])), pts, pose=pose)
