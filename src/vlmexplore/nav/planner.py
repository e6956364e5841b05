"""Global planning on a costmap: shortest paths with scikit-image's MCP (Dijkstra on the grid).

The search runs on a window around the known part of the map (plus a margin and the endpoints),
which keeps plans cheap early in an episode when most of the grid is unknown.
"""

from __future__ import annotations

import math

import numpy as np
from skimage.graph import MCP_Geometric

from vlmexplore.core.grid import OCCUPIED
from vlmexplore.nav.costmap import Costmap
from vlmexplore.nav.gridops import known_window

ESCAPE_RADIUS_M = 0.5  # around a start inside the inflated zone, non-occupied cells are passable ...
ESCAPE_COST = 20.0  # ... at this cost per cell


class Planner:
    """Shortest paths for the robot's centre on one costmap (build a new one when the map changes)."""

    def __init__(self, costmap: Costmap, margin_m: float = 1.5) -> None:
        self.cm = costmap
        self.margin_m = margin_m
        self.margin = int(math.ceil(margin_m / costmap.grid.resolution))

    def _start_cell(self, x: float, y: float) -> tuple[int, int] | None:
        """The robot's own cell (unless it is occupied on the map: then the nearest traversable one).

        The robot may stand in the inflated zone (the map discretises walls, a bumper hit adds an
        obstacle next to it); the search then escapes through the non-occupied cells around the
        start at a high cost, as move_base clears the robot's footprint.
        """
        g = self.cm.grid
        r, c = g.world_to_cell(x, y)
        if g.in_bounds(r, c) and g.data[r, c] != OCCUPIED:
            return r, c
        return self.cm.nearest_traversable(x, y, max_m=0.6)

    def _search(
        self, start: tuple[int, int], ends: list[tuple[int, int]], uniform: bool
    ) -> tuple[MCP_Geometric, np.ndarray, tuple[int, int]]:
        """Dijkstra from ``start`` until every end is reached: first on a window around the start
        and the ends (most goals are near), then, if some end was not reached, on the window of the
        whole known map."""
        rs = [start[0]] + [r for r, _ in ends]
        cs = [start[1]] + [c for _, c in ends]
        span = max(max(rs) - min(rs), max(cs) - min(cs))
        pad = max(self.margin, span // 2)
        h, w = self.cm.grid.data.shape
        local = (max(0, min(rs) - pad), min(h, max(rs) + pad + 1), max(0, min(cs) - pad), min(w, max(cs) + pad + 1))
        full = known_window(self.cm.grid, self.margin_m, [start, *ends]) or local
        mcp, costs, off = self._search_in(local, start, ends, uniform)
        if local != full and not all(np.isfinite(costs[r - off[0], c - off[1]]) for r, c in ends):
            mcp, costs, off = self._search_in(full, start, ends, uniform)
        return mcp, costs, off

    def _search_in(
        self, win: tuple[int, int, int, int], start: tuple[int, int], ends: list[tuple[int, int]], uniform: bool
    ) -> tuple[MCP_Geometric, np.ndarray, tuple[int, int]]:
        r0, r1, c0, c1 = win
        cost = self.cm.cost[r0:r1, c0:c1]
        if uniform:
            cost = np.where(np.isfinite(cost), 1.0, np.inf)
        if not self.cm.traversable[start]:
            cost = cost.copy()
            k = int(math.ceil(ESCAPE_RADIUS_M / self.cm.grid.resolution))
            sr, sc = start[0] - r0, start[1] - c0
            a0, a1 = max(0, sr - k), min(cost.shape[0], sr + k + 1)
            b0, b1 = max(0, sc - k), min(cost.shape[1], sc + k + 1)
            yy, xx = np.mgrid[a0:a1, b0:b1]
            disc = (yy - sr) ** 2 + (xx - sc) ** 2 <= k * k
            sub = cost[a0:a1, b0:b1]
            occ = self.cm.grid.data[r0 + a0:r0 + a1, c0 + b0:c0 + b1] == OCCUPIED
            # Only cells no nearer to an obstacle than the start: the way out never goes deeper in.
            clr = self.cm.clearance[r0 + a0:r0 + a1, c0 + b0:c0 + b1]
            deeper = clr < self.cm.clearance[start] - 0.5 * self.cm.grid.resolution
            escape = disc & ~np.isfinite(sub) & ~occ & ~deeper
            sub[escape] = ESCAPE_COST
        mcp = MCP_Geometric(cost, fully_connected=True)
        local_ends = [(r - r0, c - c0) for r, c in ends]
        costs, _ = mcp.find_costs([(start[0] - r0, start[1] - c0)], local_ends, find_all_ends=True)
        return mcp, costs, (r0, c0)

    def plan(
        self, start_xy: tuple[float, float], goal_cell: tuple[int, int]
    ) -> list[tuple[float, float]] | None:
        """World waypoints from the start to the centre of ``goal_cell`` (which must be traversable)."""
        start = self._start_cell(*start_xy)
        if start is None or not self.cm.traversable[goal_cell]:
            return None
        if start == goal_cell:
            return [self.cm.grid.cell_to_world(*goal_cell)]
        mcp, costs, (r0, c0) = self._search(start, [goal_cell], uniform=False)
        if not np.isfinite(costs[goal_cell[0] - r0, goal_cell[1] - c0]):
            return None
        cells = np.asarray(mcp.traceback((goal_cell[0] - r0, goal_cell[1] - c0)), dtype=float)
        cells[:, 0] += r0
        cells[:, 1] += c0
        return [tuple(p) for p in self.cm.grid.cells_to_world(cells).tolist()]  # type: ignore[misc]

    def path_lengths(self, start_xy: tuple[float, float], goals_xy: list[tuple[float, float]], snap_m: float) -> list[float]:
        """Shortest path length (metres) to each goal (snapped to traversable within ``snap_m``); inf if none."""
        start = self._start_cell(*start_xy)
        out = [math.inf] * len(goals_xy)
        if start is None or not goals_xy:
            return out
        cells: list[tuple[int, int] | None] = [self.cm.nearest_traversable(x, y, snap_m) for x, y in goals_xy]
        ends = [c for c in cells if c is not None]
        if not ends:
            return out
        _, costs, (r0, c0) = self._search(start, ends, uniform=True)
        res = self.cm.grid.resolution
        for i, c in enumerate(cells):
            if c is not None:
                v = costs[c[0] - r0, c[1] - c0]
                out[i] = float(v) * res if np.isfinite(v) else math.inf
        return out


def path_length(path: list[tuple[float, float]]) -> float:
    return float(sum(math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in zip(path, path[1:], strict=False)))
