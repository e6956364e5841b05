"""A move_base-like global costmap: obstacles inflated by the robot radius, unknown allowed.

The cells whose centre lies within the robot radius plus ``inflation_m`` of an obstacle form the
inflated zone. With a finite ``inflation_cost`` (``nav.inflation_cost``) only the robot's own
radius is lethal, as in costmap_2d's inflation layer: the zone stays passable at that extra cost
per cell, so a plan keeps the margin wherever it can and still passes an opening the robot's body
fits through; with ``LETHAL_ZONE_COST`` (``build``'s default) the zone is lethal. ``comfortable`` marks the cells outside the inflated zone (the follower cuts corners only
across them).

Building one is cheap when a costmap of a nearly identical map was built just before (the usual
case: each scan changes the map near the robot only): the cells that differ are found, and the
distance transform, traversability and cost are recomputed only in a window around them, which
gives the same arrays as a build from scratch. A second build for the very same read-only grid
object (the simulator's map snapshots are read-only) returns the costmap already built.
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np

from vlmexplore.core.config import NavConfig
from vlmexplore.core.grid import OCCUPIED, UNKNOWN, OccupancyGrid

HALF_DIAGONAL = 0.7072  # half a cell's diagonal, in cells
PATCH_MAX_FRACTION = 0.25  # rebuild from scratch when more of the map than this changed
LETHAL_ZONE_COST = 1e9  # an inflated-zone cost this high makes the zone lethal
_RECENT = 4  # costmaps kept for reuse (one per robot and parameter set in practice)


@dataclass
class Costmap:
    """Traversability and cost for the robot's centre on an occupancy grid (row 0 = lowest y)."""

    grid: OccupancyGrid
    # float32 metres from each cell centre to the nearest occupied cell centre, exact up to
    # ``clearance_cap_m`` (twice the inflated radius plus two cells: all the costs depend on) and
    # ``clearance_cap_m`` beyond it
    clearance: np.ndarray
    traversable: np.ndarray  # bool: the robot's centre may be here (clear of obstacles by the robot radius)
    cost: np.ndarray  # float64 per-cell traversal cost (inf where not traversable)
    clearance_cap_m: float = math.inf
    # bool: traversable and outside the inflated zone (None: the same as ``traversable``)
    comfortable: np.ndarray | None = None
    # searches already run on this costmap (the planner's cache; it lives as long as the costmap)
    searches: dict[Any, Any] = field(default_factory=dict, repr=False, compare=False)

    @classmethod
    def build(
        cls,
        grid: OccupancyGrid,
        robot_radius_m: float,
        inflation_m: float = 0.0,
        allow_unknown: bool = True,
        cost_near_wall: float = 2.0,
        inflation_cost: float = math.inf,
    ) -> Costmap:
        """``inflation_cost``: the extra cost of a cell in the inflated zone (``LETHAL_ZONE_COST``
        or more: the zone is lethal, as if the robot were ``inflation_m`` wider)."""
        params = (float(robot_radius_m), float(inflation_m), bool(allow_unknown), float(cost_near_wall),
                  float(inflation_cost))
        hit = _same_grid(grid, params)
        if hit is not None:
            return hit
        cm = _patched(grid, params)
        if cm is None:
            cm = _from_scratch(grid, params)
        _remember(grid, params, cm)
        return cm

    @classmethod
    def for_nav(cls, grid: OccupancyGrid, robot_radius_m: float, nav: NavConfig) -> Costmap:
        """The costmap of ``nav``'s settings (the planner's, the loop's and the baselines')."""
        return cls.build(grid, robot_radius_m, nav.inflation_m, nav.allow_unknown, nav.cost_near_wall,
                         nav.inflation_cost)

    def is_traversable_xy(self, x: float, y: float) -> bool:
        r, c = self.grid.world_to_cell(x, y)
        return self.grid.in_bounds(r, c) and bool(self.traversable[r, c])

    def nearest_traversable(self, x: float, y: float, max_m: float) -> tuple[int, int] | None:
        """The traversable cell nearest (x, y) within ``max_m``, as (row, col), or None. A
        comfortable cell (outside the inflated zone) within ``max_m`` is taken instead when the
        straight line to it from the nearest traversable cell stays on traversable cells: a goal
        is a place to stand with the planner's margin, and the margin is only passed through; a
        goal that no such line leads out of (a passage that is all margin) stays where it is."""
        near = _nearest_in(self.grid, self.traversable, x, y, max_m)
        if near is None or self.comfortable is None or self.comfortable[near]:
            return near
        g = self.grid
        calm = _nearest_in(g, self.comfortable, x, y, max_m)
        if calm is None:
            return near
        n = max(abs(calm[0] - near[0]), abs(calm[1] - near[1])) * 2
        rows = np.rint(np.linspace(near[0], calm[0], n + 1)).astype(np.intp)
        cols = np.rint(np.linspace(near[1], calm[1], n + 1)).astype(np.intp)
        return calm if bool(self.traversable[rows, cols].all()) else near


def _nearest_in(g: OccupancyGrid, mask: np.ndarray, x: float, y: float, max_m: float) -> tuple[int, int] | None:
    """The cell of ``mask`` nearest (x, y) within ``max_m``, as (row, col), or None."""
    r0, c0 = g.world_to_cell(x, y)
    k = int(np.ceil(max_m / g.resolution)) + 1
    rlo, rhi = max(0, r0 - k), min(g.height, r0 + k + 1)
    clo, chi = max(0, c0 - k), min(g.width, c0 + k + 1)
    if rlo >= rhi or clo >= chi:
        return None
    win = mask[rlo:rhi, clo:chi]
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


Params = tuple[float, float, bool, float, float]  # radius, inflation, unknown allowed, near-wall factor, zone cost


def _cap_m(grid: OccupancyGrid, params: Params) -> float:
    radius = params[0] + params[1]
    return 2.0 * radius + 2.0 * grid.resolution


def _fill(data: np.ndarray, clearance: np.ndarray, res: float, params: Params,
          traversable: np.ndarray, cost: np.ndarray, comfortable: np.ndarray) -> None:
    """Traversability and cost of cells from their clearance (metres) and map values, in place."""
    robot_radius_m, inflation_m, allow_unknown, cost_near_wall, inflation_cost = params
    # A cell is lethal when its centre may be nearer than the radius to an obstacle cell's
    # boundary: centre-to-centre distance minus half a cell diagonal bounds the distance to the
    # nearest point of that cell (so a path on traversable cells never touches a known wall).
    radius = robot_radius_m + inflation_m
    margin = clearance - np.float32(HALF_DIAGONAL * res)
    np.greater_equal(margin, np.float32(radius - 1e-6), out=comfortable)
    if inflation_cost >= LETHAL_ZONE_COST:
        traversable[...] = comfortable
    else:
        np.greater_equal(margin, np.float32(robot_radius_m - 1e-6), out=traversable)
    if not allow_unknown:
        traversable &= data != UNKNOWN
        comfortable &= data != UNKNOWN
    cost[...] = 1.0
    if cost_near_wall > 0:
        # Cheaper to stay central: linear penalty up to 2 x radius beyond the lethal zone.
        band = np.clip(1.0 - (clearance - radius) / max(radius, 1e-3), 0.0, 1.0)  # float32, as always
        cost += cost_near_wall * band
    if 0 < inflation_cost < LETHAL_ZONE_COST:
        cost[traversable & ~comfortable] += inflation_cost
    cost[~traversable] = np.inf


def _clearance(occupied: np.ndarray, res: float, cap_m: float) -> np.ndarray:
    src = np.where(occupied, 0, 255).astype(np.uint8)
    dist = cv2.distanceTransform(src, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    np.minimum(dist, np.float32(cap_m / res + 2.0), out=dist)  # no obstacle at all: a huge value
    # The exact distance is the root of a whole number of squared cells; OpenCV's value may be one
    # float32 step off depending on where the cell lies in its vector loop, so it is rounded
    # back to that number (a window and the whole map then give the same bits).
    np.multiply(dist, dist, out=dist)
    np.rint(dist, out=dist)
    clearance = np.sqrt(dist)
    clearance *= np.float32(res)
    np.minimum(clearance, np.float32(cap_m), out=clearance)
    return clearance


def _from_scratch(grid: OccupancyGrid, params: Params) -> Costmap:
    cap = _cap_m(grid, params)
    clearance = _clearance(grid.data == OCCUPIED, grid.resolution, cap)
    traversable = np.empty(grid.data.shape, dtype=bool)
    comfortable = np.empty(grid.data.shape, dtype=bool)
    cost = np.empty(grid.data.shape, dtype=np.float64)
    _fill(grid.data, clearance, grid.resolution, params, traversable, cost, comfortable)
    return Costmap(grid=grid, clearance=clearance, traversable=traversable, cost=cost, clearance_cap_m=cap,
                   comfortable=comfortable)


# -- reuse -----------------------------------------------------------------------------------
# Recent builds: (weak reference to the grid, its data as built, parameters, costmap).
_recent: list[tuple[weakref.ref[OccupancyGrid], np.ndarray, Params, Costmap]] = []


def _same_grid(grid: OccupancyGrid, params: Params) -> Costmap | None:
    if grid.data.flags.writeable:  # a grid its owner may edit: never trust identity
        return None
    for ref, _, p, cm in _recent:
        if ref() is grid and p == params:
            return cm
    return None


def _remember(grid: OccupancyGrid, params: Params, cm: Costmap) -> None:
    data = grid.data if not grid.data.flags.writeable else grid.data.copy()
    try:
        ref = weakref.ref(grid)
    except TypeError:
        return
    _recent.insert(0, (ref, data, params, cm))
    for old in _recent[_RECENT:]:
        old[3].searches.clear()  # a costmap still in use only loses its kept searches (memory)
    del _recent[_RECENT:]


def _patched(grid: OccupancyGrid, params: Params) -> Costmap | None:
    """The costmap of ``grid`` made from the most recent build of a map of the same frame and
    parameters, recomputed only around the cells that differ; None when there is none to start
    from or too much changed."""
    base = None
    for _, data, p, cm in _recent:
        g = cm.grid
        if (p == params and data.shape == grid.data.shape and g.resolution == grid.resolution
                and tuple(g.origin) == tuple(grid.origin)):
            base = (data, cm)
            break
    if base is None:
        return None
    old_data, old = base
    changed = np.flatnonzero(old_data != grid.data)
    h, w = grid.data.shape
    if changed.size > PATCH_MAX_FRACTION * h * w:
        return None
    clearance = old.clearance.copy()
    traversable = old.traversable.copy()
    comfortable = (old.comfortable if old.comfortable is not None else old.traversable).copy()
    cost = old.cost.copy()
    if changed.size:
        rows, cols = np.divmod(changed, w)
        res = grid.resolution
        cap = old.clearance_cap_m
        # A cell's capped clearance depends on the obstacles within the cap only: cells farther
        # than that from every changed cell keep their values; obstacles up to the cap beyond
        # the window are included in the distance transform.
        k = int(math.ceil(cap / res)) + 1
        r0, r1 = max(0, int(rows.min()) - k), min(h, int(rows.max()) + k + 1)
        c0, c1 = max(0, int(cols.min()) - k), min(w, int(cols.max()) + k + 1)
        R0, R1, C0, C1 = max(0, r0 - k), min(h, r1 + k), max(0, c0 - k), min(w, c1 + k)
        sub = _clearance(grid.data[R0:R1, C0:C1] == OCCUPIED, res, cap)
        win = (slice(r0, r1), slice(c0, c1))
        clearance[win] = sub[r0 - R0 : r1 - R0, c0 - C0 : c1 - C0]
        _fill(grid.data[win], clearance[win], res, params, traversable[win], cost[win], comfortable[win])
    return Costmap(grid=grid, clearance=clearance, traversable=traversable, cost=cost, clearance_cap_m=old.clearance_cap_m,
                   comfortable=comfortable)
