"""What a frontier goal can still reveal, computed again only where the map changed around it.

``frontier.min_new_area_m2`` and ``loop.stop_when_worthless`` ask the new-area estimate
(:func:`vlmexplore.core.frontiers.visible_unknown_area`) of a goal on every new map snapshot
(every 0.4 m of a drive, and for every far frontier of the final sweep). The estimate reads only
the cells of :func:`vlmexplore.core.frontiers.sight_box` (the map, and the walls inflated by the
robot radius, which depend on the map that much farther out). :class:`SightMemo` keeps each
goal's last answer with a copy of the map around it and gives it again while those cells are
the same: the answer is the one the estimate would compute.
"""

from __future__ import annotations

import math
from collections import OrderedDict

import numpy as np

from vlmexplore.core.frontiers import sight_box, visible_unknown_area
from vlmexplore.core.grid import OccupancyGrid
from vlmexplore.nav.gridops import TiledInflation

MEMO_GOALS = 512  # goals remembered (the oldest is forgotten first)


class SightMemo:
    """The new-area estimate of goals, each kept with the map cells it was computed from."""

    def __init__(self, range_m: float, reach_m: float, radius_m: float) -> None:
        self.range_m = range_m
        self.reach_m = reach_m
        self.radius_m = radius_m  # the walls' inflation
        self._memo: OrderedDict[tuple[object, ...], tuple[np.ndarray, float]] = OrderedDict()

    def area(self, grid: OccupancyGrid, walls: TiledInflation, goal: tuple[float, float]) -> float:
        """``visible_unknown_area`` of ``goal`` on ``grid`` (``walls``: its inflated walls)."""
        r0, r1, c0, c1 = sight_box(grid, goal, self.range_m, reach_m=self.reach_m)
        p = max(0, int(math.floor(self.radius_m / grid.resolution))) + 1  # the walls' reach (TiledInflation)
        h, w = grid.data.shape
        region = grid.data[max(0, r0 - p):min(h, r1 + p), max(0, c0 - p):min(w, c1 + p)]
        key = (goal, grid.data.shape, grid.resolution, tuple(grid.origin))
        kept = self._memo.get(key)
        if kept is not None and kept[0].shape == region.shape and np.array_equal(kept[0], region):
            self._memo.move_to_end(key)
            return kept[1]
        value = visible_unknown_area(grid, walls.ready(r0, r1, c0, c1), goal, self.range_m, reach_m=self.reach_m)
        self._memo[key] = (region.copy(), value)
        self._memo.move_to_end(key)
        while len(self._memo) > MEMO_GOALS:
            self._memo.popitem(last=False)
        return value
