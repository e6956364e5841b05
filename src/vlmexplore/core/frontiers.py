"""Frontier detection and filtering, as the paper (Section III-B) and its code do it.

A frontier cell is a free cell with an unknown cell in its 3 x 3 neighbourhood (8-connected).
Frontier cells are grouped with ``cv2.findContours`` (external contours, every point kept); a
contour with ``min_contour_points`` points or fewer is dropped (the code's "more than 20").
A frontier's goal is the moment centroid of its contour, snapped onto the nearest contour point
(the centroid of a curved frontier can fall off it). Filtering keeps goals within
``max_distance_m`` (Euclidean) of the robot, nearest first, minus blacklisted ones, at most
``max_frontiers``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from vlmexplore.core.config import FrontierConfig
from vlmexplore.core.grid import FREE, UNKNOWN, OccupancyGrid
from vlmexplore.core.ports import Frontier
from vlmexplore.util.jit import kernel

_KERNEL = np.ones((3, 3), np.uint8)


@dataclass(frozen=True)
class RawFrontier:
    """A frontier contour before filtering (world coordinates)."""

    goal: tuple[float, float]
    centroid: tuple[float, float]
    points: np.ndarray  # (N, 2) world xy
    size: int  # contour points


def frontier_mask(grid: OccupancyGrid) -> np.ndarray:
    """uint8 mask (255 = frontier): free cells with an unknown cell among their 8 neighbours."""
    unknown = (grid.data == UNKNOWN).astype(np.uint8)
    near_unknown = cv2.dilate(unknown, _KERNEL, borderType=cv2.BORDER_CONSTANT, borderValue=0)
    mask = (grid.data == FREE) & (near_unknown > 0)
    return mask.astype(np.uint8) * 255


def detect_frontiers(grid: OccupancyGrid, min_contour_points: int = 20, snap: bool = True,
                     drop_zero_area: bool = False) -> list[RawFrontier]:
    """All frontiers of the map whose contour has more than ``min_contour_points`` points.

    ``drop_zero_area``: drop contours whose moment area is zero, as the paper's code does (its
    midpoint function returns nothing for them); that is every one-cell-thick frontier line.
    Otherwise their midpoint is the mean of the points.

    A read-only map snapshot (the robot's map, asked about several times per snapshot: the
    candidates, the final sweep, the decision points) gets the same answer again without a search."""
    key = (grid.resolution, tuple(grid.origin), min_contour_points, snap, drop_zero_area)
    if not grid.data.flags.writeable:
        for g, k, kept in _DETECTED:
            if g is grid and k == key:
                return list(kept)
    out = _detect(grid, min_contour_points, snap, drop_zero_area)
    if not grid.data.flags.writeable:
        _DETECTED.insert(0, (grid, key, out))
        del _DETECTED[KEEP_DETECTED:]
    return list(out)


KEEP_DETECTED = 2  # read-only snapshots whose frontiers are kept (the grids are held: no id is reused)
_DETECTED: list[tuple[OccupancyGrid, tuple[Any, ...], list[RawFrontier]]] = []


def _detect(grid: OccupancyGrid, min_contour_points: int, snap: bool, drop_zero_area: bool) -> list[RawFrontier]:
    mask = frontier_mask(grid)
    if not mask.any():
        return []
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    out: list[RawFrontier] = []
    for c in contours:
        n = int(len(c))
        if n <= min_contour_points:
            continue
        pts = c.reshape(-1, 2)  # (col, row)
        m = cv2.moments(c)
        if abs(m["m00"]) <= 1e-9 and drop_zero_area:
            continue
        if abs(m["m00"]) > 1e-9:
            ccol, crow = m["m10"] / m["m00"], m["m01"] / m["m00"]
        else:  # a degenerate (line-like) contour: its point mean
            ccol, crow = float(pts[:, 0].mean()), float(pts[:, 1].mean())
        rc = np.stack([pts[:, 1], pts[:, 0]], axis=1)
        world_pts = grid.cells_to_world(rc)
        world_pts.setflags(write=False)  # shared by the answers kept for a snapshot
        cx, cy = grid.cell_to_world(crow, ccol)
        if snap:
            k = int(np.argmin((world_pts[:, 0] - cx) ** 2 + (world_pts[:, 1] - cy) ** 2))
            goal = (float(world_pts[k, 0]), float(world_pts[k, 1]))
        else:
            goal = (cx, cy)
        out.append(RawFrontier(goal=goal, centroid=(cx, cy), points=world_pts, size=n))
    return out


def filter_frontiers(
    frontiers: list[RawFrontier],
    x: float,
    y: float,
    max_distance_m: float = 3.0,
    max_frontiers: int = 5,
    is_blacklisted: Callable[[tuple[float, float]], bool] | None = None,
    distance_to: str = "goal",
    retarget_min_points: int = 0,
    is_worthless: Callable[[tuple[float, float]], bool] | None = None,
) -> list[Frontier]:
    """Frontiers within ``max_distance_m`` of (x, y), nearest first, minus blacklisted, at most N.

    ``distance_to="goal"`` measures to the goal point (the paper's code: its centroid);
    ``"nearest_point"`` to the nearest point of the frontier, so a frontier that starts at a door
    next to the robot counts as near even when its middle lies beyond the radius.
    ``retarget_min_points`` > 0: a frontier whose goal is blacklisted keeps its place when more
    than that many of its points lie outside the blacklist; its goal becomes the one of them
    nearest its centroid (a long frontier whose goal failed is not lost with it). ``is_worthless``
    drops frontiers by their final goal (e.g. one that can reveal almost nothing).
    The returned frontiers are numbered 0..n-1 in that order (the numbers the selector sees).
    """
    if distance_to not in ("goal", "nearest_point"):
        raise ValueError(f"distance_to must be 'goal' or 'nearest_point', got {distance_to!r}")

    def dist(f: RawFrontier, goal: tuple[float, float]) -> float:
        if distance_to == "goal":
            return math.hypot(goal[0] - x, goal[1] - y)
        return float(np.sqrt(((f.points[:, 0] - x) ** 2 + (f.points[:, 1] - y) ** 2).min()))

    scored = [(d, f) for f in frontiers if (d := dist(f, f.goal)) <= max_distance_m]
    scored.sort(key=lambda t: t[0])
    kept: list[tuple[float, RawFrontier, tuple[float, float]]] = []
    for d, f in scored:
        goal = f.goal
        if is_blacklisted is not None and is_blacklisted(goal):
            if retarget_min_points <= 0:
                continue
            free = [i for i, pt in enumerate(f.points) if not is_blacklisted((float(pt[0]), float(pt[1])))]
            if len(free) <= retarget_min_points:
                continue
            pts = f.points[free]
            k = int(np.argmin((pts[:, 0] - f.centroid[0]) ** 2 + (pts[:, 1] - f.centroid[1]) ** 2))
            goal = (float(pts[k, 0]), float(pts[k, 1]))
            d = dist(f, goal)
            if d > max_distance_m:
                continue
        if is_worthless is not None and is_worthless(goal):
            continue
        kept.append((d, f, goal))
        if retarget_min_points <= 0 and len(kept) >= max_frontiers:
            break
    kept.sort(key=lambda t: t[0])
    return [Frontier(index=i, goal=goal, centroid=f.centroid, points=f.points, size=f.size, distance_m=d)
            for i, (d, f, goal) in enumerate(kept[:max_frontiers])]


def find_frontiers(
    grid: OccupancyGrid,
    x: float,
    y: float,
    cfg: FrontierConfig,
    is_blacklisted: Callable[[tuple[float, float]], bool] | None = None,
    max_distance_m: float | None = None,
    is_worthless: Callable[[tuple[float, float]], bool] | None = None,
) -> tuple[list[Frontier], list[RawFrontier]]:
    """Detect and filter; returns (candidates, all detected frontiers)."""
    raw = detect_frontiers(grid, cfg.min_contour_points, cfg.snap_goal, cfg.drop_zero_area)
    radius = cfg.max_distance_m if max_distance_m is None else max_distance_m
    retarget = cfg.min_contour_points if cfg.retarget_blacklisted else 0
    return filter_frontiers(raw, x, y, radius, cfg.max_frontiers, is_blacklisted, cfg.distance_to,
                            retarget, is_worthless), raw


def sight_box(grid: OccupancyGrid, goal: tuple[float, float], range_m: float,
              reach_m: float = 0.5) -> tuple[int, int, int, int]:
    """The cells (rows r0..r1-1, columns c0..c1-1) of ``walls`` that :func:`visible_unknown_area`
    may read for ``goal``: its reach around the goal, and the rays' range beyond it."""
    gr, gc = grid.world_to_cell(goal[0], goal[1])
    k, steps_n = _sight_cells(grid.resolution, range_m, reach_m)
    m = k + steps_n + 1
    return gr - m, gr + m + 1, gc - m, gc + m + 1


def _sight_cells(res: float, range_m: float, reach_m: float) -> tuple[int, int]:
    """The reach around the goal and the rays' range, in cells."""
    return max(1, int(math.ceil(reach_m / res))), max(1, int(math.ceil(range_m / res)))


def visible_unknown_area(grid: OccupancyGrid, walls: np.ndarray, goal: tuple[float, float], range_m: float,
                         reach_m: float = 0.5) -> float:
    """Unknown area (m^2) a 360-degree sensor could see from where the robot would stand to reach
    ``goal``: unknown cells within ``range_m`` along rays that stop at the first ``walls`` cell.

    ``walls`` is the occupied mask inflated by the robot radius, the cells the robot's centre cannot
    enter: a wall gap narrower than the robot is closed in it, so sight through such a gap, which
    the robot cannot follow, does not count. The rays start at the free cell outside ``walls``
    nearest to the goal, within ``reach_m`` (the navigator's goal snap); with none there the goal
    is out of reach and reveals nothing. A sliver, or an opening through a gap the robot cannot
    pass, reveals almost nothing. Only the cells of ``walls`` in :func:`sight_box` are read.
    """
    res = grid.resolution
    gr, gc = grid.world_to_cell(goal[0], goal[1])
    if not grid.in_bounds(gr, gc):
        return 0.0
    k, steps_n = _sight_cells(res, range_m, reach_m)
    r_lo, r_hi = max(0, gr - k), min(grid.height, gr + k + 1)
    c_lo, c_hi = max(0, gc - k), min(grid.width, gc + k + 1)
    ok = ~walls[r_lo:r_hi, c_lo:c_hi] & (grid.data[r_lo:r_hi, c_lo:c_hi] == FREE)
    if not ok.any():
        return 0.0
    rows, cols = np.nonzero(ok)
    d2 = (rows + r_lo - gr) ** 2 + (cols + c_lo - gc) ** 2
    j = int(np.argmin(d2))
    if d2[j] > k * k:
        return 0.0
    r0, c0 = int(rows[j] + r_lo), int(cols[j] + c_lo)
    n_rays = max(16, int(math.ceil(2 * math.pi * steps_n)))
    ang = np.linspace(0.0, 2.0 * math.pi, n_rays, endpoint=False)
    steps = np.arange(1, steps_n + 1, dtype=np.float64)
    k_area = _unknown_in_sight.compiled()
    if k_area is not None:
        n = k_area(grid.data, walls, r0, c0, np.sin(ang), np.cos(ang), steps, np.int8(UNKNOWN))
        return float(n) * res * res
    rr = np.rint(r0 + np.sin(ang)[:, None] * steps[None, :]).astype(np.int64)
    cc = np.rint(c0 + np.cos(ang)[:, None] * steps[None, :]).astype(np.int64)
    inside = (rr >= 0) & (rr < grid.height) & (cc >= 0) & (cc < grid.width)
    rr_c = np.clip(rr, 0, grid.height - 1)
    cc_c = np.clip(cc, 0, grid.width - 1)
    stop = (~inside) | walls[rr_c, cc_c]
    first = np.where(stop.any(axis=1), stop.argmax(axis=1), steps_n)
    seen = np.arange(steps_n)[None, :] < first[:, None]
    flat = (rr_c * grid.width + cc_c)[seen & (grid.data[rr_c, cc_c] == UNKNOWN)]
    return float(np.unique(flat).size) * res * res


def _warm_sight() -> tuple[Any, ...]:
    data = np.zeros((3, 3), np.int8)
    data.setflags(write=False)  # as the robot's map snapshots
    ones = np.ones(1)
    return data, np.zeros((3, 3), bool), 1, 1, ones, ones, ones, np.int8(UNKNOWN)


@kernel(warm=_warm_sight)
def _unknown_in_sight(data: Any, walls: Any, r0: int, c0: int, sin_a: Any, cos_a: Any, steps: Any,
                      unknown: Any) -> int:
    """:func:`visible_unknown_area`'s rays one step at a time: the number of distinct unknown cells
    seen before each ray's first ``walls`` cell or the grid's edge (same rounding as the NumPy code)."""
    h, w = data.shape
    n = steps.shape[0]
    side = 2 * n + 1
    seen = np.zeros(side * side, dtype=np.bool_)
    count = 0
    for i in range(sin_a.shape[0]):
        for j in range(n):
            r = int(np.rint(r0 + sin_a[i] * steps[j]))
            c = int(np.rint(c0 + cos_a[i] * steps[j]))
            if r < 0 or r >= h or c < 0 or c >= w or walls[r, c]:
                break
            if data[r, c] == unknown:
                k = (r - r0 + n) * side + (c - c0 + n)
                if not seen[k]:
                    seen[k] = True
                    count += 1
    return count
