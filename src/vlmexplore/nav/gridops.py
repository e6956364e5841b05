"""Grid operations on :class:`~vlmexplore.core.grid.OccupancyGrid` arrays, shared by the baseline
methods (explore_lite, nbv, tour), the ``gain`` selector and the planner.

Traversability with the robot's radius, geodesic (path) distances on the grid, nearest reachable
cells, the known window, and unknown area around points. All are pure functions of their arrays.

Path lengths use :class:`skimage.graph.MCP_Geometric` (8-connected, diagonal steps cost sqrt(2)),
a C implementation of Dijkstra on a cost raster. That keeps a whole distance field on a
500 x 500 grid under 0.1 s. The navigation planner (:mod:`vlmexplore.nav.planner`) plans the
robot's actual path; these distances are the methods' own *estimates*, as each original method
makes its own.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import cv2
import numpy as np
from skimage.graph import MCP_Geometric

from vlmexplore.core.grid import UNKNOWN, OccupancyGrid
from vlmexplore.core.ports import Pose


def disk(radius_cells: float) -> np.ndarray:
    """A filled disk structuring element (uint8) of the given radius in cells."""
    r = max(0, int(math.floor(radius_cells)))
    yy, xx = np.mgrid[-r : r + 1, -r : r + 1]
    return (xx * xx + yy * yy <= radius_cells * radius_cells + 1e-9).astype(np.uint8)


def inflate(mask: np.ndarray, radius_cells: float) -> np.ndarray:
    """Cells within ``radius_cells`` of a True cell of ``mask``."""
    if radius_cells <= 0 or not mask.any():
        return mask.copy()
    return cv2.dilate(mask.astype(np.uint8), disk(radius_cells)).astype(bool)


class TiledInflation:
    """:func:`inflate` of ``data == value``, computed tile by tile only where it is asked for:
    ``ready(box)`` returns the whole-size array whose cells in the box (and in every tile touched
    before) equal ``inflate(data == value, radius_cells)``; elsewhere it is False until asked. For
    queries around a few points of a large map (a sight test around a goal), instead of
    inflating the whole map."""

    TILE = 64  # cells per tile side

    def __init__(self, data: np.ndarray, value: int, radius_cells: float) -> None:
        self.data = data
        self.value = value
        self.radius = radius_cells
        self.out = np.zeros(data.shape, dtype=bool)
        h, w = data.shape
        self._done = np.zeros(((h + self.TILE - 1) // self.TILE, (w + self.TILE - 1) // self.TILE), dtype=bool)
        self._pad = max(0, int(math.floor(radius_cells))) + 1

    def ready(self, r0: int, r1: int, c0: int, c1: int) -> np.ndarray:
        """The array, exact on rows r0..r1-1 and columns c0..c1-1 (clipped to the grid)."""
        h, w = self.data.shape
        r0, r1, c0, c1 = max(0, r0), min(h, r1), max(0, c0), min(w, c1)
        if r0 >= r1 or c0 >= c1:
            return self.out
        t = self.TILE
        tr0, tr1, tc0, tc1 = r0 // t, (r1 - 1) // t + 1, c0 // t, (c1 - 1) // t + 1
        todo = ~self._done[tr0:tr1, tc0:tc1]
        if not todo.any():
            return self.out
        # one inflation over the bounding box of the missing tiles (plus the disk's reach)
        rows, cols = np.nonzero(todo)
        a0, a1 = (tr0 + int(rows.min())) * t, min(h, (tr0 + int(rows.max()) + 1) * t)
        b0, b1 = (tc0 + int(cols.min())) * t, min(w, (tc0 + int(cols.max()) + 1) * t)
        p = self._pad
        q0, q1, s0, s1 = max(0, a0 - p), min(h, a1 + p), max(0, b0 - p), min(w, b1 + p)
        grown = inflate(self.data[q0:q1, s0:s1] == self.value, self.radius)
        sub = grown[a0 - q0:a1 - q0, b0 - s0:b1 - s0]
        # only the tiles not done yet are written (a done tile already holds the same values)
        for i, j in zip(rows.tolist(), cols.tolist(), strict=True):
            y0, y1 = (tr0 + i) * t, min(h, (tr0 + i + 1) * t)
            x0, x1 = (tc0 + j) * t, min(w, (tc0 + j + 1) * t)
            self.out[y0:y1, x0:x1] = sub[y0 - a0:y1 - a0, x0 - b0:x1 - b0]
        self._done[tr0:tr1, tc0:tc1] = True
        return self.out


def blocked_mask(grid: OccupancyGrid, radius_m: float) -> np.ndarray:
    """Occupied cells dilated by the robot radius (where the robot's centre cannot be)."""
    return inflate(grid.occupied, radius_m / grid.resolution)


def traversable(grid: OccupancyGrid, radius_m: float, allow_unknown: bool = True) -> np.ndarray:
    """Where the robot's centre may go: not within ``radius_m`` of an obstacle, free (or unknown)."""
    ok = ~blocked_mask(grid, radius_m)
    if not allow_unknown:
        ok &= grid.free
    else:
        ok &= grid.free | grid.unknown
    return ok


def clear_around(mask: np.ndarray, rc: tuple[int, int], radius_cells: float) -> np.ndarray:
    """``mask`` with a disk around ``rc`` set True (the robot stands there, so it can leave)."""
    out = mask.copy()
    k = disk(radius_cells).astype(bool)
    r = k.shape[0] // 2
    h, w = mask.shape
    r0, c0 = rc
    rs, re = max(0, r0 - r), min(h, r0 + r + 1)
    cs, ce = max(0, c0 - r), min(w, c0 + r + 1)
    if rs >= re or cs >= ce:
        return out
    out[rs:re, cs:ce] |= k[rs - (r0 - r) : re - (r0 - r), cs - (c0 - r) : ce - (c0 - r)]
    return out


def distance_field(ok: np.ndarray, start_rc: tuple[int, int], resolution: float,
                   window: tuple[int, int, int, int] | None = None) -> np.ndarray:
    """Shortest 8-connected path length (metres) from ``start_rc`` over True cells; inf elsewhere.

    With ``window`` (r0, r1, c0, c1) the search stays inside it (cells outside are inf): callers
    pass the known part of the map plus a margin, which is all a frontier goal can need.
    """
    h, w = ok.shape
    r, c = start_rc
    if not (0 <= r < h and 0 <= c < w) or not ok[r, c]:
        return np.full(ok.shape, np.inf)
    r0, r1, c0, c1 = window if window is not None else (0, h, 0, w)
    r0, c0 = min(r0, r), min(c0, c)
    r1, c1 = max(r1, r + 1), max(c1, c + 1)
    sub = ok[r0:r1, c0:c1]
    costs = np.where(sub, 1.0, np.inf)
    mcp = MCP_Geometric(costs)
    local, _ = mcp.find_costs([(r - r0, c - c0)])
    dist = np.full(ok.shape, np.inf)
    dist[r0:r1, c0:c1] = np.asarray(local, dtype=float) * resolution
    dist[~ok] = np.inf
    return dist


def known_window(
    grid: OccupancyGrid, margin_m: float = 1.5, include: Sequence[tuple[int, int]] = ()
) -> tuple[int, int, int, int] | None:
    """Bounding box (r0, r1, c0, c1) of the known cells and the ``include`` cells, grown by
    ``margin_m`` and clipped to the grid; None when no cell is known and none is included.

    Searches on a map run on this window: early in an episode most of the grid is unknown, and no
    path or frontier goal needs more than the known part and a margin around it."""
    known = grid.data != UNKNOWN
    rs = [r for r, _ in include]
    cs = [c for _, c in include]
    rows = np.flatnonzero(known.any(axis=1))
    if rows.size:
        cols = np.flatnonzero(known.any(axis=0))
        rs += [int(rows[0]), int(rows[-1])]
        cs += [int(cols[0]), int(cols[-1])]
    if not rs:
        return None
    m = int(math.ceil(margin_m / grid.resolution))
    return (max(0, min(rs) - m), min(grid.height, max(rs) + m + 1),
            max(0, min(cs) - m), min(grid.width, max(cs) + m + 1))


def path_lengths(
    ok: np.ndarray, start_rc: tuple[int, int], targets_rc: list[tuple[int, int]], resolution: float
) -> np.ndarray:
    """Path lengths (metres) from ``start_rc`` to each target over True cells (inf if unreachable).

    Stops the Dijkstra wave as soon as every reachable target is reached.
    """
    out = np.full(len(targets_rc), np.inf)
    h, w = ok.shape
    r, c = start_rc
    if not targets_rc or not (0 <= r < h and 0 <= c < w) or not ok[r, c]:
        return out
    valid = [i for i, (tr, tc) in enumerate(targets_rc) if 0 <= tr < h and 0 <= tc < w and ok[tr, tc]]
    if not valid:
        return out
    costs = np.where(ok, 1.0, np.inf)
    mcp = MCP_Geometric(costs)
    dist, _ = mcp.find_costs([(r, c)], [targets_rc[i] for i in valid], find_all_ends=True)
    for i in valid:
        d = float(dist[targets_rc[i]])
        out[i] = d * resolution if math.isfinite(d) else math.inf
    return out


def nearest_true(mask: np.ndarray, rc: tuple[float, float]) -> tuple[int, int] | None:
    """The True cell of ``mask`` nearest (Euclidean, in cells) to ``rc``; None if there is none."""
    h, w = mask.shape
    r, c = int(round(rc[0])), int(round(rc[1]))
    k = 16
    while True:
        # Search a window first; a hit nearer than the window's half-size is the global nearest.
        r0, r1, c0, c1 = max(0, r - k), min(h, r + k + 1), max(0, c - k), min(w, c + k + 1)
        whole = r0 == 0 and c0 == 0 and r1 == h and c1 == w
        idx = np.argwhere(mask[r0:r1, c0:c1])
        if idx.size:
            idx += (r0, c0)
            d2 = (idx[:, 0] - rc[0]) ** 2 + (idx[:, 1] - rc[1]) ** 2
            i = int(np.argmin(d2))
            if whole or d2[i] <= (k - 1) ** 2:
                return int(idx[i, 0]), int(idx[i, 1])
        elif whole:
            return None
        k *= 4


def unknown_count_map(grid: OccupancyGrid, radius_m: float) -> np.ndarray:
    """For every cell, the number of unknown cells whose centre lies within ``radius_m`` of its centre."""
    k = disk(radius_m / grid.resolution).astype(np.float32)
    unk = grid.unknown.astype(np.float32)
    counts = cv2.filter2D(unk, -1, k, borderType=cv2.BORDER_CONSTANT)
    return np.rint(counts).astype(np.int32)


def unknown_area_at(grid: OccupancyGrid, points_xy: np.ndarray, radius_m: float) -> np.ndarray:
    """Unknown area (m^2) within ``radius_m`` of each world point (rrt_exploration's informationGain).

    Counts unknown cells whose centre is within ``radius_m`` of the point itself (not of the cell
    holding it), like the original's ``norm(point - point_of_index(i)) <= r``.
    """
    pts = np.asarray(points_xy, dtype=float).reshape(-1, 2)
    out = np.zeros(len(pts))
    res = grid.resolution
    rr = int(math.ceil(radius_m / res)) + 1
    unk = grid.unknown
    for i, (x, y) in enumerate(pts):
        r0, c0 = grid.world_to_cell(x, y)
        rs, re = max(0, r0 - rr), min(grid.height, r0 + rr + 1)
        cs, ce = max(0, c0 - rr), min(grid.width, c0 + rr + 1)
        if rs >= re or cs >= ce:
            continue
        rows = np.arange(rs, re)
        cols = np.arange(cs, ce)
        cy = grid.origin[1] + (rows + 0.5) * res
        cx = grid.origin[0] + (cols + 0.5) * res
        d2 = (cy[:, None] - y) ** 2 + (cx[None, :] - x) ** 2
        out[i] = float(np.count_nonzero(unk[rs:re, cs:ce] & (d2 <= radius_m * radius_m))) * res * res
    return out


def robot_cell(grid: OccupancyGrid, pose: Pose) -> tuple[int, int]:
    r, c = grid.world_to_cell(pose.x, pose.y)
    return min(max(r, 0), grid.height - 1), min(max(c, 0), grid.width - 1)


def reachable_field(
    grid: OccupancyGrid, pose: Pose, radius_m: float, allow_unknown: bool = True, lengths: bool = True
) -> tuple[np.ndarray, np.ndarray]:
    """(traversable mask, path-length field from the robot). The robot's own disk counts as traversable.

    With ``lengths=False`` the field only tells reachability (0 where reachable, inf elsewhere),
    from 8-connected components: far cheaper than Dijkstra on a large map.
    """
    ok = traversable(grid, radius_m, allow_unknown)
    rc = robot_cell(grid, pose)
    ok = clear_around(ok, rc, radius_m / grid.resolution)
    if lengths:
        return ok, distance_field(ok, rc, grid.resolution, known_window(grid))
    n, labels = cv2.connectedComponents(ok.astype(np.uint8), connectivity=8)
    field = np.full(ok.shape, np.inf)
    if ok[rc]:
        field[labels == labels[rc]] = 0.0
    return ok, field


def reachable_goal(
    grid: OccupancyGrid, dist: np.ndarray, xy: tuple[float, float], prefer_free: bool = True
) -> tuple[float, float] | None:
    """The cell nearest (Euclidean) to ``xy`` that the robot can reach (finite ``dist``), preferring
    known free cells; its centre in world coordinates, or None when nothing is reachable."""
    reach = np.isfinite(dist)
    r, c = grid.world_to_cell(*xy)
    fr = (xy[1] - grid.origin[1]) / grid.resolution - 0.5
    fc = (xy[0] - grid.origin[0]) / grid.resolution - 0.5
    if prefer_free:
        cand = reach & grid.free
        if grid.in_bounds(r, c) and cand[r, c]:
            return grid.cell_to_world(r, c)
        rc = nearest_true(cand, (fr, fc))
        if rc is not None:
            return grid.cell_to_world(*rc)
    rc = nearest_true(reach, (fr, fc))
    return None if rc is None else grid.cell_to_world(*rc)


def frontier_cells_free_side(grid: OccupancyGrid, connectivity: int = 4) -> np.ndarray:
    """Known free cells with an unknown neighbour (4- or 8-connected)."""
    unk = grid.unknown.astype(np.uint8)
    if connectivity == 8:
        k = np.ones((3, 3), np.uint8)
    else:
        k = np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], np.uint8)
    near_unknown = cv2.dilate(unk, k, borderType=cv2.BORDER_CONSTANT, borderValue=0).astype(bool)
    return grid.free & near_unknown
