"""Global planning on a costmap: shortest paths with scikit-image's MCP (Dijkstra on the grid).

The search runs on a window around the start and the goals first, and on the window of the whole
known map (plus a margin and the endpoints) only when some goal is not reachable in the first.
Before each search the goals that the window does not connect to the start (8-connected
components of the passable cells, a linear-time labelling) are set aside: Dijkstra then stops at
the last goal it can reach instead of sweeping every reachable cell for a goal it never finds.
The answer is the same as a search that waited for every goal.

Path lengths (uniform costs from a start outside the inflated zone: every passable cell costs 1,
a diagonal step sqrt(2)) are searched with libtcod's Dijkstra (``tcod.path``), about twice as fast
as MCP on the same windows. It counts in whole numbers, so the diagonal weight is a convergent
p/q of sqrt(2) (the largest whose sums cannot overflow 32 bits on the window; 3363/2378 up to
600 000 passable cells): lengths agree with MCP's to 1e-7 of their value (a few micrometres).
Plans, whose costs vary per cell, stay with MCP.

A search from one start on one costmap is kept on the costmap (``Costmap.searches``): a second
question from the same start for goals the kept search already reached (the ``nearest``
selector's path lengths right after the final sweep asked for them, a plan to one of them) is
answered from it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np
import tcod.path
from skimage.graph import MCP_Geometric

from vlmexplore.core.config import Config
from vlmexplore.core.grid import OCCUPIED, OccupancyGrid
from vlmexplore.core.ports import Pose
from vlmexplore.nav.costmap import Costmap
from vlmexplore.nav.dijkstra import UnitSearch
from vlmexplore.nav.gridops import clear_around, known_window, robot_cell

MARGIN_M = 1.5  # plans search the known part of the map and this margin when the window fails
ESCAPE_RADIUS_M = 0.5  # around a start inside the inflated zone, non-occupied cells are passable ...
ESCAPE_COST = 20.0  # ... at this cost per cell
KEEP_SEARCHES = 2  # searches kept per costmap (a uniform one and a plan, in practice)
# Convergents p/q of sqrt(2) (diagonal, cardinal step weights for whole-number path costs).
SQRT2_CONVERGENTS = ((47321, 33461), (19601, 13860), (8119, 5741), (3363, 2378), (1393, 985), (577, 408),
                     (239, 169), (99, 70))
INT32_MAX = 2**31 - 1
ASTAR_MAX_GOALS = 10  # libtcod A* for this many goals or fewer, Dijkstra for more (measured crossover)


@dataclass
class _Search:
    mcp: MCP_Geometric | None  # None when no goal was reachable (nothing was searched)
    costs: np.ndarray  # accumulated cost from the start over the window (inf: not reached)
    offset: tuple[int, int]  # the window's first row and column
    done: frozenset[tuple[int, int]]  # goal cells whose cost is final (reached, or known unreachable)

    def cost_at(self, cell: tuple[int, int]) -> float:
        r, c = cell[0] - self.offset[0], cell[1] - self.offset[1]
        if 0 <= r < self.costs.shape[0] and 0 <= c < self.costs.shape[1]:
            return float(self.costs[r, c])
        return math.inf


class Planner:
    """Shortest paths for the robot's centre on one costmap (build a new one when the map changes)."""

    def __init__(self, costmap: Costmap, margin_m: float = MARGIN_M) -> None:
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

    def _search(self, start: tuple[int, int], ends: list[tuple[int, int]], uniform: bool,
                until: _Until | None = None) -> _Search:
        """Dijkstra from ``start`` until every end is reached: first on a window around the start
        and the ends (most goals are near), then, if some end cannot be reached there, on the
        window of the whole known map. ``until`` (uniform searches only) may end it sooner: see
        :func:`_unit_lengths`; the ends left unsearched are then not in the answer's ``done``."""
        kept = self.cm.searches.get((start, uniform))
        if kept is not None and kept.done.issuperset(ends):
            return kept
        rs = [start[0]] + [r for r, _ in ends]
        cs = [start[1]] + [c for _, c in ends]
        span = max(max(rs) - min(rs), max(cs) - min(cs))
        pad = max(self.margin, span // 2)
        h, w = self.cm.grid.data.shape
        local = (max(0, min(rs) - pad), min(h, max(rs) + pad + 1), max(0, min(cs) - pad), min(w, max(cs) + pad + 1))
        full = known_window(self.cm.grid, self.margin_m, [start, *ends]) or local
        found = None
        if local != full:
            cost = self._cost_in(local, start, uniform)
            if len(self._connected(cost, local, start, ends)) == len(set(ends)):
                found = self._run(cost, local, start, ends, unit=uniform and bool(self.cm.traversable[start]),
                                  until=until)
        if found is None:
            cost = self._cost_in(full, start, uniform)
            found = self._run(cost, full, start, self._connected(cost, full, start, ends), known=ends,
                              unit=uniform and bool(self.cm.traversable[start]), until=until)
        self.cm.searches[(start, uniform)] = found
        while len(self.cm.searches) > KEEP_SEARCHES:
            self.cm.searches.pop(next(iter(self.cm.searches)))
        return found

    def _cost_in(self, win: tuple[int, int, int, int], start: tuple[int, int], uniform: bool) -> np.ndarray:
        """The per-cell cost over the window (uniform: 1 on passable cells), with the escape zone;
        a uniform search from a traversable start gets the passable cells alone (bool: no float
        array is made for a search that counts in whole numbers)."""
        r0, r1, c0, c1 = win
        cost = self.cm.cost[r0:r1, c0:c1]
        if uniform and self.cm.traversable[start]:
            return np.isfinite(cost)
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
        return np.asarray(cost)

    @staticmethod
    def _connected(cost: np.ndarray, win: tuple[int, int, int, int], start: tuple[int, int],
                   ends: list[tuple[int, int]]) -> list[tuple[int, int]]:
        """The ends in the window that the start's 8-connected component of passable cells holds
        (exactly those a search of the window can reach)."""
        r0, r1, c0, c1 = win
        passable = cost if cost.dtype == np.bool_ else np.isfinite(cost)
        sr, sc = start[0] - r0, start[1] - c0
        if not passable[sr, sc]:
            return []
        inside = [(r, c) for r, c in ends if r0 <= r < r1 and c0 <= c < c1 and passable[r - r0, c - c0]]
        if not inside:
            return []
        _, labels = cv2.connectedComponents(passable.view(np.uint8), connectivity=8, ltype=cv2.CV_32S)
        mine = labels[sr, sc]
        return [e for e in inside if labels[e[0] - r0, e[1] - c0] == mine]

    @staticmethod
    def _run(cost: np.ndarray, win: tuple[int, int, int, int], start: tuple[int, int],
             ends: list[tuple[int, int]], known: list[tuple[int, int]] | None = None, unit: bool = False,
             until: _Until | None = None) -> _Search:
        """Dijkstra on the window until every one of ``ends`` (all reachable) is reached; ``known``
        are further ends known to be unreachable here (their cost stays inf). ``unit``: every
        passable cell costs 1 (no traceback is needed: lengths only); then ``until`` may stop it
        sooner (the ends it left are not ``done``)."""
        r0, _, c0, _ = win
        unreachable = frozenset(known or ()) - frozenset(ends)
        done = frozenset(ends) | unreachable
        if not ends:
            return _Search(None, np.full(cost.shape, np.inf), (r0, c0), done)
        if unit:
            local_until = None
            if until is not None:
                def local_until(reached: dict[tuple[int, int], float], bound: float) -> bool:
                    return until({(r + r0, c + c0): v for (r, c), v in reached.items()}, bound)
            passable = cost if cost.dtype == np.bool_ else np.isfinite(cost)
            got = _unit_lengths(passable, (start[0] - r0, start[1] - c0), [(r - r0, c - c0) for r, c in ends],
                                until=local_until)
            if got is not None:
                costs, reached = got
                return _Search(None, costs, (r0, c0), frozenset((r + r0, c + c0) for r, c in reached) | unreachable)
        if cost.dtype == np.bool_:
            cost = np.where(cost, 1.0, np.inf)
        mcp = MCP_Geometric(cost, fully_connected=True)
        local_ends = [(r - r0, c - c0) for r, c in ends]
        costs, _ = mcp.find_costs([(start[0] - r0, start[1] - c0)], local_ends, find_all_ends=True)
        return _Search(mcp, np.asarray(costs), (r0, c0), done)

    def plan(
        self, start_xy: tuple[float, float], goal_cell: tuple[int, int]
    ) -> list[tuple[float, float]] | None:
        """World waypoints from the start to the centre of ``goal_cell`` (which must be traversable)."""
        start = self._start_cell(*start_xy)
        if start is None or not self.cm.traversable[goal_cell]:
            return None
        if start == goal_cell:
            return [self.cm.grid.cell_to_world(*goal_cell)]
        found = self._search(start, [goal_cell], uniform=False)
        if found.mcp is None or not math.isfinite(found.cost_at(goal_cell)):
            return None
        r0, c0 = found.offset
        cells = np.asarray(found.mcp.traceback((goal_cell[0] - r0, goal_cell[1] - c0)), dtype=float)
        cells[:, 0] += r0
        cells[:, 1] += c0
        return [tuple(p) for p in self.cm.grid.cells_to_world(cells).tolist()]  # type: ignore[misc]

    def path_lengths(self, start_xy: tuple[float, float], goals_xy: list[tuple[float, float]], snap_m: float) -> list[float]:
        """Shortest path length (metres) to each goal (snapped to traversable within ``snap_m``); inf if none."""
        return self.nearest_lengths(start_xy, goals_xy, snap_m, k=0)

    def nearest_lengths(self, start_xy: tuple[float, float], goals_xy: list[tuple[float, float]], snap_m: float,
                        k: int, accept: Callable[[int, float], bool] | None = None) -> list[float]:
        """:meth:`path_lengths`, but only as far as it takes to know the ``k`` nearest goals by
        path that ``accept(i, metres)`` takes (all, without it): goals are searched in order of
        their octile distance (no path is shorter), and the search stops once the ``k``-th
        accepted length is shorter than the next goal's octile distance. The goals it did not
        search are nan (each is longer by path than those ``k``); the others are exactly what
        :meth:`path_lengths` gives. ``accept`` must not take a goal at some length that it
        refuses at a shorter one (a worth-the-drive test that asks more of a longer drive).
        ``k`` = 0: every goal's length (:meth:`path_lengths`)."""
        start = self._start_cell(*start_xy)
        out = [math.inf] * len(goals_xy)
        if start is None or not goals_xy:
            return out
        cells: list[tuple[int, int] | None] = [self.cm.nearest_traversable(x, y, snap_m) for x, y in goals_xy]
        ends = [c for c in cells if c is not None]
        if not ends:
            return out
        res = self.cm.grid.resolution
        by_cell: dict[tuple[int, int], list[int]] = {}
        for i, c in enumerate(cells):
            if c is not None:
                by_cell.setdefault(c, []).append(i)

        def until(reached: dict[tuple[int, int], float], bound: float) -> bool:
            lengths = sorted(v for cell, v in reached.items() for i in by_cell.get(cell, ())
                             if math.isfinite(v) and (accept is None or accept(i, v * res)))
            return len(lengths) >= k and lengths[k - 1] < bound

        found = self._search(start, ends, uniform=True, until=until if k > 0 else None)
        for i, c in enumerate(cells):
            if c is None:
                continue
            if c not in found.done:
                out[i] = math.nan
                continue
            v = found.cost_at(c)
            out[i] = v * res if math.isfinite(v) else math.inf
        return out


def _grown(ok: np.ndarray, start_rc: tuple[int, int],
           window: tuple[int, int, int, int] | None) -> tuple[int, int, int, int]:
    h, w = ok.shape
    r, c = start_rc
    r0, r1, c0, c1 = window if window is not None else (0, h, 0, w)
    return min(r0, r), max(r1, r + 1), min(c0, c), max(c1, c + 1)


def unit_distance_field(ok: np.ndarray, start_rc: tuple[int, int], resolution: float,
                        window: tuple[int, int, int, int] | None = None) -> np.ndarray:
    """Shortest 8-connected path length (metres) from ``start_rc`` over True cells; inf elsewhere.

    :func:`vlmexplore.nav.gridops.distance_field` by libtcod's Dijkstra (to 1e-7 of each length):
    with ``window`` (r0, r1, c0, c1) the search stays inside it (grown to hold the start)."""
    h, w = ok.shape
    r, c = start_rc
    out = np.full(ok.shape, np.inf)
    if not (0 <= r < h and 0 <= c < w) or not ok[r, c]:
        return out
    r0, r1, c0, c1 = _grown(ok, start_rc, window)
    sub = np.ascontiguousarray(ok[r0:r1, c0:c1], dtype=bool)
    fits = [(d, k) for d, k in SQRT2_CONVERGENTS if int(np.count_nonzero(sub)) * d < INT32_MAX]
    if not fits:
        mcp = MCP_Geometric(np.where(sub, 1.0, np.inf), fully_connected=True)
        local, _ = mcp.find_costs([(r - r0, c - c0)])
        out[r0:r1, c0:c1] = np.asarray(local, dtype=float) * resolution
    else:
        diag, card = fits[0]
        pf = tcod.path.Pathfinder(tcod.path.SimpleGraph(cost=sub.view(np.int8), cardinal=card, diagonal=diag))
        pf.add_root((r - r0, c - c0))
        pf.resolve()
        dist = pf.distance
        view = out[r0:r1, c0:c1]
        reached = dist != np.iinfo(dist.dtype).max
        view[reached] = dist[reached] / card * resolution
    out[~ok] = np.inf
    return out


def unit_reach(ok: np.ndarray, start_rc: tuple[int, int],
               window: tuple[int, int, int, int] | None = None) -> np.ndarray:
    """0 where :func:`unit_distance_field` is finite, inf elsewhere (8-connected components: no search)."""
    h, w = ok.shape
    r, c = start_rc
    out = np.full(ok.shape, np.inf)
    if not (0 <= r < h and 0 <= c < w) or not ok[r, c]:
        return out
    r0, r1, c0, c1 = _grown(ok, start_rc, window)
    sub = np.ascontiguousarray(ok[r0:r1, c0:c1], dtype=bool)
    _, labels = cv2.connectedComponents(sub.view(np.uint8), connectivity=8, ltype=cv2.CV_32S)
    view = out[r0:r1, c0:c1]
    view[labels == labels[r - r0, c - c0]] = 0.0
    return out


def unit_lengths(ok: np.ndarray, start_rc: tuple[int, int], targets: list[tuple[int, int]], resolution: float,
                 reach: np.ndarray, window: tuple[int, int, int, int] | None = None) -> list[float]:
    """:func:`unit_distance_field` at ``targets`` only (``reach`` from :func:`unit_reach`): the
    search stops at the last reachable target."""
    out = [math.inf] * len(targets)
    live = [t for t in targets if math.isfinite(reach[t])]
    if not live:
        return out
    r0, r1, c0, c1 = _grown(ok, start_rc, window)
    sub = np.ascontiguousarray(ok[r0:r1, c0:c1], dtype=bool)
    got = _unit_lengths(sub, (start_rc[0] - r0, start_rc[1] - c0), [(r - r0, c - c0) for r, c in live])
    if got is None:
        field = unit_distance_field(ok, start_rc, resolution, window)
        return [float(field[t]) for t in targets]
    costs = got[0]
    for i, t in enumerate(targets):
        if math.isfinite(reach[t]):
            out[i] = float(costs[t[0] - r0, t[1] - c0]) * resolution
    return out


def unit_pathfinder(passable: np.ndarray, diag: int, card: int, n_goals: int) -> tcod.path.Pathfinder:
    """A libtcod pathfinder over the True cells of ``passable`` (8-connected, whole-number step
    weights ``card`` and ``diag``): A* toward each goal for up to ``ASTAR_MAX_GOALS`` goals, plain
    Dijkstra beyond (A* rebuilds its frontier for every new goal). Both give exact lengths."""
    cells = passable.view(np.int8)
    if n_goals <= ASTAR_MAX_GOALS:
        return tcod.path.Pathfinder(tcod.path.SimpleGraph(cost=cells, cardinal=card, diagonal=diag))
    graph = tcod.path.CustomGraph(passable.shape)
    graph.add_edges(edge_map=[[diag, card, diag], [card, 0, card], [diag, card, diag]], cost=cells)
    return tcod.path.Pathfinder(graph)


_Until = Callable[[dict[tuple[int, int], float], float], bool]


def _unit_lengths(passable: np.ndarray, start: tuple[int, int], ends: list[tuple[int, int]],
                  until: _Until | None = None) -> tuple[np.ndarray, list[tuple[int, int]]] | None:
    """8-connected shortest path lengths (cells; diagonal sqrt(2)) from ``start`` over ``passable``
    to each of ``ends`` (all reachable), by libtcod's Dijkstra, as an array with the ends' lengths
    (inf elsewhere) and the ends searched; None when the window is too large for whole-number
    costs. With numba the search is :class:`vlmexplore.nav.dijkstra.UnitSearch` (the same
    lengths, faster). Ends are searched in order of their octile distance from the start (a lower bound of
    their length); before each, ``until(lengths so far, its octile distance)`` (cells) may end
    the search."""
    n = int(np.count_nonzero(passable))
    # no path is longer than one diagonal step per passable cell
    fits = [(d, c) for d, c in SQRT2_CONVERGENTS if n * d < INT32_MAX]
    if not fits:
        return None
    diag, card = fits[0]
    compiled = UnitSearch.open(passable, start, diag, card)
    if compiled is not None:
        length: Callable[[tuple[int, int]], int] = compiled.length
    else:
        pf = unit_pathfinder(passable, diag, card, len(set(ends)))
        pf.add_root(start)

        def length(e: tuple[int, int]) -> int:
            pf.resolve(e)
            return int(pf.distance[e])

    def octile(e: tuple[int, int]) -> int:  # whole-number units, as the search counts
        dr, dc = abs(e[0] - start[0]), abs(e[1] - start[1])
        return card * (max(dr, dc) - min(dr, dc)) + diag * min(dr, dc)

    out = np.full(passable.shape, np.inf)
    reached: dict[tuple[int, int], float] = {}
    # nearest first: each resolve goes on from where the last stopped
    for e in sorted(dict.fromkeys(ends), key=octile):
        if until is not None and reached and until(reached, octile(e) / card):
            break
        reached[e] = float(length(e)) / card
    for (r, c), v in reached.items():
        out[r, c] = v
    return out, list(reached)


def path_length(path: list[tuple[float, float]]) -> float:
    return float(sum(math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in zip(path, path[1:], strict=False)))


def plannable_field(grid: OccupancyGrid, pose: Pose, cfg: Config) -> np.ndarray:
    """0 where the navigation planner can take the robot from ``pose`` on ``grid``, inf elsewhere.

    The cells are the planner's own: its costmap's traversable cells (clear by the robot radius,
    the inflated zone included unless ``nav.inflation_cost`` makes it lethal, unknown cells as
    ``nav.allow_unknown``), 8-connected to the robot inside
    the planner's search window (the known part of the map and a margin), with the robot's
    surroundings opened as the planner's escape from the inflated zone opens them. A goal taken
    from this field is one the planner can plan to, as move_base can plan to the goals an original
    sends on its own costmap; a field on a thinner robot gives goals the planner refuses.
    """
    cm = Costmap.for_nav(grid, cfg.sim.robot_radius_m, cfg.nav)
    rc = robot_cell(grid, pose)
    ok = cm.traversable
    if not ok[rc]:
        escape = clear_around(np.zeros_like(ok), rc, ESCAPE_RADIUS_M / grid.resolution) & (grid.data != OCCUPIED)
        ok = ok | escape
    field = np.full(ok.shape, np.inf)
    r0, r1, c0, c1 = known_window(grid, MARGIN_M, [rc]) or (0, grid.height, 0, grid.width)
    sub = ok[r0:r1, c0:c1]
    _, labels = cv2.connectedComponents(sub.astype(np.uint8), connectivity=8)
    k = labels[rc[0] - r0, rc[1] - c0]
    if sub[rc[0] - r0, rc[1] - c0] and k > 0:
        field[r0:r1, c0:c1][labels == k] = 0.0
    return field
