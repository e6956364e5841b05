"""``nbv``: rrt_exploration's "OpenCV + NBV" (hasauino/rrt_exploration), the paper's NBV baseline.

Four nodes of the original, as one strategy:
- ``scripts/getfrontier.py`` (:func:`opencv_frontier_points`): the map as an image (occupied 0,
  free 255, unknown 205), ``Canny(img, 0, 255)``, obstacle contours drawn with thickness 5 as a
  dilation mask, inverted and ANDed with the edges, the contours redrawn with thickness 2 to merge
  fragments, and each contour's moment centroid becomes one world point (``c * res + origin``, no
  half-cell offset, as the original). No size filter.
- ``src/global_rrt_detector.cpp`` and ``src/local_rrt_detector.cpp`` (:class:`RrtDetector`,
  ``rrt_detectors``): RRTs whose extensions stop at the first unknown cell, which is a frontier
  point (``ObstacleFree`` in ``src/functions.cpp``, :func:`segment_check`); the global tree is
  never reset, the local one restarts at the robot after each detection. Seeded by the episode.
- ``scripts/filter.py`` (:func:`filter_points`): the stored points plus the new detections are
  clustered by mean shift with a flat kernel (bandwidth 0.3 m; sklearn's ``MeanShift`` is not a
  dependency, :func:`mean_shift` implements the same flat-kernel iteration and the same
  merging of centres closer than the bandwidth). A centre is dropped when it lies where the
  costmap is above its clearing threshold (we use: within the robot's radius of an obstacle) or
  when its information gain at ``info_radius * 0.5`` is below 0.2 m^2. The clustered points are
  the stored points of the next round (``keep_points``).
- ``scripts/assigner.py`` (:func:`revenues`): ``info_multiplier * IG - ||robot - centroid||``, IG the
  unknown area (m^2) within ``info_radius``, multiplied by ``hysteresis_gain`` within
  ``hysteresis_radius`` of the robot; ``discount`` removes the unknown cells shared with the
  assigned point; while the robot is busy, centres near its assigned point get the undiscounted
  IG times the hysteresis gain (the original's busy-robot branch). The best is sent as the goal.

Departures (docs/baselines.md): the assigner re-evaluates every ``reassign_period_s`` (the map's
update period) instead of at 100 Hz, a winner within ``switch_tolerance_m`` of the current goal
does not resend it, points within ``blacklist_radius_m`` of a reached or failed goal are
dropped (the original has no stopping rule and would re-pick them forever), a progress watch
(``no_progress_timeout_s``, :class:`~vlmexplore.methods.base.ProgressWatch`) blacklists the
targets pursued for that long while the map did not grow and the robot came no nearer to any of
them (the assigner's switches can keep it from ever reaching one), and goals come from
the planner's own costmap. It stops when no frontier point has passed the filter for
``idle_timeout_s`` (the original's assigner idles for ever), or when its map has not grown for
``no_growth_stop_s`` however it drove (points beside unknown cells no pose sees come and go, and
the assigner switches between them for ever).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from scipy.spatial import cKDTree

from vlmexplore.core.config import Config
from vlmexplore.core.grid import FREE, OCCUPIED, UNKNOWN, OccupancyGrid
from vlmexplore.core.ports import Frontier, Pose, Robot
from vlmexplore.methods.base import PeriodicReplan, ProgressWatch, StallReport, initial_spin, record_blacklist
from vlmexplore.nav.gridops import blocked_mask, reachable_goal, unknown_area_at
from vlmexplore.nav.planner import plannable_field
from vlmexplore.runner.events import BaselineDecision, Stopped
from vlmexplore.runner.record import EpisodeRecorder, StopCheck
from vlmexplore.runner.terminations import COMPLETE, STUCK
from vlmexplore.util.jit import kernel

RRT_CATCH_UP_S = 10.0  # the detectors sample at most this much robot time's worth in one round


def grid_to_image(grid: OccupancyGrid) -> np.ndarray:
    """getfrontier.py's image: occupied 0, free 255, unknown 205 (row 0 = grid row 0)."""
    if grid.data.dtype == np.int8:
        out: np.ndarray = cv2.LUT(grid.data.view(np.uint8), _IMAGE_LUT)
        return out
    img = np.full(grid.data.shape, 205, np.uint8)
    img[grid.data == OCCUPIED] = 0
    img[grid.data == FREE] = 255
    return img


_IMAGE_LUT = np.full(256, 205, np.uint8)  # cell value (as uint8) -> getfrontier.py's pixel
_IMAGE_LUT[np.uint8(OCCUPIED)] = 0
_IMAGE_LUT[np.uint8(FREE)] = 255


def opencv_frontier_points(
    grid: OccupancyGrid, obstacle_thickness: int = 5, merge_thickness: int = 2, snap: bool = False
) -> np.ndarray:
    """getfrontier.py: (N, 2) world points, one per merged frontier-edge contour.

    The moment centroid of a curved contour lies off it, inside the free space on the concave
    side, where the filter then finds no unknown: ``snap`` (not in the original) moves it to the
    nearest point of its contour."""
    img = grid_to_image(grid)
    obstacles = cv2.inRange(img, 0, 1)
    edges = cv2.Canny(img, 0, 255)
    contours, _ = cv2.findContours(obstacles.copy(), cv2.RETR_TREE, cv2.CHAIN_APPROX_SIMPLE)
    cv2.drawContours(obstacles, contours, -1, 255, obstacle_thickness)
    mask = cv2.bitwise_not(obstacles)
    frontier = cv2.bitwise_and(mask, edges)
    contours, _ = cv2.findContours(frontier.copy(), cv2.RETR_TREE, cv2.CHAIN_APPROX_SIMPLE)
    cv2.drawContours(frontier, contours, -1, 255, merge_thickness)
    contours, _ = cv2.findContours(frontier, cv2.RETR_TREE, cv2.CHAIN_APPROX_SIMPLE)
    pts = []
    for cnt in contours:
        m = cv2.moments(cnt)
        if m["m00"] == 0:
            continue  # the original divides by zero here; such contours are degenerate lines
        cx = int(m["m10"] / m["m00"])
        cy = int(m["m01"] / m["m00"])
        if snap:
            q = cnt.reshape(-1, 2)
            k = int(np.argmin((q[:, 0] - cx) ** 2 + (q[:, 1] - cy) ** 2))
            cx, cy = int(q[k, 0]), int(q[k, 1])
        pts.append((cx * grid.resolution + grid.origin[0], cy * grid.resolution + grid.origin[1]))
    return np.asarray(pts, dtype=float).reshape(-1, 2)


def segment_check(grid: OccupancyGrid, near: np.ndarray, new: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """rrt_exploration's ``ObstacleFree`` for each segment ``near[i] -> new[i]``: (status, end).

    The walk steps one resolution at a time from ``near`` toward ``new`` and reads the map at each
    step (outside the map counts as occupied, as ``gridValue`` in functions.py); it stops at the
    first unknown cell. Status 1: every step free (``end`` = ``new``, a new tree node); -1: an
    unknown cell reached with no occupied cell before it (``end`` = that step, a frontier point);
    0: an occupied cell on the way."""
    near = np.asarray(near, dtype=float).reshape(-1, 2)
    new = np.asarray(new, dtype=float).reshape(-1, 2)
    status = np.ones(len(near), np.int8)
    end = new.copy()
    if len(near) == 0:
        return status, end
    res = grid.resolution
    delta = new - near
    d = np.hypot(delta[:, 0], delta[:, 1])
    steps = int(math.ceil(float(d.max()) / res)) if float(d.max()) > 0 else 0
    if steps == 0:
        return status, end
    u = np.divide(delta, d[:, None], out=np.zeros_like(delta), where=d[:, None] > 0)
    k = np.arange(1, steps + 1, dtype=float) * res
    walk = _walk_segments.compiled()
    if walk is not None:
        walk(grid.data, float(grid.origin[0]), float(grid.origin[1]), float(res), near, u, d, k, status, end)
        return status, end
    along = np.minimum(k[None, :], d[:, None])  # steps past ``new`` stay on it, as Steer() does
    px = near[:, 0, None] + u[:, 0, None] * along
    py = near[:, 1, None] + u[:, 1, None] * along
    cols = np.floor((px - grid.origin[0]) / res).astype(np.int64)
    rows = np.floor((py - grid.origin[1]) / res).astype(np.int64)
    inside = (rows >= 0) & (rows < grid.height) & (cols >= 0) & (cols < grid.width)
    val = np.full(px.shape, OCCUPIED, np.int16)
    val[inside] = grid.data[rows[inside], cols[inside]]
    unk = val == UNKNOWN
    occ = val == OCCUPIED
    has_unk = unk.any(axis=1)
    first = np.argmax(unk, axis=1)
    occ_before = np.cumsum(occ, axis=1)
    idx = np.arange(len(near))
    blocked_before = np.where(first > 0, occ_before[idx, np.maximum(first - 1, 0)] > 0, False)
    status[:] = np.where(has_unk, np.where(blocked_before, 0, -1), np.where(occ.any(axis=1), 0, 1))
    hit = has_unk & ~blocked_before
    end[hit, 0] = px[idx[hit], first[hit]]
    end[hit, 1] = py[idx[hit], first[hit]]
    return status, end


def _warm_walk() -> tuple[Any, ...]:
    data = np.zeros((2, 2), np.int8)
    data.setflags(write=False)  # as the robot's map snapshots
    pts = np.zeros((1, 2))
    return data, 0.0, 0.0, 0.05, pts, pts, np.ones(1), np.ones(1), np.ones(1, np.int8), pts.copy()


@kernel(warm=_warm_walk)
def _walk_segments(data: Any, ox: float, oy: float, res: float, near: Any, u: Any, d: Any, k: Any,
                   status: Any, end: Any) -> None:
    """:func:`segment_check`'s walk one segment at a time, to its first unknown cell (same
    arithmetic); fills ``status`` (all 1 on entry) and ``end`` (the new points on entry)."""
    h, w = data.shape
    for i in range(near.shape[0]):
        occ_before = False
        any_occ = False
        for j in range(k.shape[0]):
            along = min(k[j], d[i])
            px = near[i, 0] + u[i, 0] * along
            py = near[i, 1] + u[i, 1] * along
            c = math.floor((px - ox) / res)
            r = math.floor((py - oy) / res)
            v = data[r, c] if 0 <= r < h and 0 <= c < w else OCCUPIED
            if v == UNKNOWN:
                status[i] = 0 if occ_before else -1
                if not occ_before:
                    end[i, 0] = px
                    end[i, 1] = py
                break
            if v == OCCUPIED:
                any_occ = True
                occ_before = True
        else:
            if any_occ:
                status[i] = 0


def _warm_scan() -> tuple[Any, ...]:
    return np.zeros((1, 2)), np.zeros((1, 2)), np.zeros((1, 2)), np.full(1, np.inf)


@kernel(warm=_warm_scan)
def _nearest_scan(q: Any, fresh: Any, best: Any, d_best: Any) -> None:
    """:meth:`RrtDetector._nearest`'s search of the nodes not yet in a k-d tree (same
    arithmetic): ``best[k]`` becomes the first nearest fresh node where it is nearer than
    ``d_best[k]`` (squared)."""
    for k in range(q.shape[0]):
        jbest = 0
        dmin = np.inf
        for j in range(fresh.shape[0]):
            dx = q[k, 0] - fresh[j, 0]
            dy = q[k, 1] - fresh[j, 1]
            d2 = dx * dx + dy * dy
            if d2 < dmin:
                dmin = d2
                jbest = j
        if dmin < d_best[k]:
            best[k, 0] = fresh[jbest, 0]
            best[k, 1] = fresh[jbest, 1]


def steer(near: np.ndarray, target: np.ndarray, eta: float) -> np.ndarray:
    """rrt_exploration's ``Steer``: ``target`` when within ``eta`` of ``near``, else the point
    ``eta`` from ``near`` toward it."""
    delta = target - near
    d = np.hypot(delta[:, 0], delta[:, 1])
    scale = np.where(d > eta, eta / np.maximum(d, 1e-12), 1.0)
    out: np.ndarray = near + delta * scale[:, None]
    return out


class RrtDetector:
    """One of rrt_exploration's RRT frontier detectors (``global_rrt_detector.cpp``,
    ``local_rrt_detector.cpp``), as a seeded sampler.

    Each iteration samples a point uniformly in ``bounds``, steers from its nearest tree node by at
    most ``eta`` and walks that segment on the map (:func:`segment_check`): a free segment adds a
    node, one that reaches unknown space first detects a frontier point there. The global tree is
    never reset; the local one restarts at the robot after each detection. Iterations run in
    batches against the tree as it was at the batch's start (the nodes a batch adds serve the next
    batch); a local batch ends at its first detection, as the tree restarts there.
    """

    def __init__(self, root: tuple[float, float], eta: float, local: bool, batch: int = 50) -> None:
        self.eta = eta
        self.local = local
        self.batch = max(1, batch)
        self.reset(root)

    @property
    def nodes(self) -> np.ndarray:
        return self._nodes[: self._n]

    def reset(self, root: tuple[float, float]) -> None:
        self._nodes = np.zeros((64, 2))
        self._nodes[0] = root
        self._n = 1
        # k-d trees over consecutive runs of nodes, halving in size (a logarithmic method: each
        # node is re-indexed O(log n) times); the nodes after the last run are searched directly
        self._levels: list[tuple[cKDTree, int, int]] = []
        self._indexed = 0

    def _index(self) -> None:
        if self._n - self._indexed <= 256:
            return
        self._levels.append((cKDTree(self._nodes[self._indexed : self._n]), self._indexed, self._n))
        self._indexed = self._n
        while len(self._levels) >= 2 and self._levels[-2][2] - self._levels[-2][1] <= 2 * (self._levels[-1][2] - self._levels[-1][1]):
            _, a, _ = self._levels[-2]
            _, _, b = self._levels.pop()
            self._levels[-1] = (cKDTree(self._nodes[a:b]), a, b)

    def _nearest(self, q: np.ndarray) -> np.ndarray:
        self._index()
        best = np.zeros_like(q)
        d_best = np.full(len(q), np.inf)
        for kd, a, _ in self._levels:
            d, i = kd.query(q)
            closer = d * d < d_best
            best[closer] = self._nodes[a + i[closer]]
            d_best[closer] = d[closer] ** 2
        fresh = self._nodes[self._indexed : self._n]
        scan = _nearest_scan.compiled()
        if len(fresh) and scan is not None:
            scan(q, fresh, best, d_best)
        elif len(fresh):
            d2 = ((q[:, None, :] - fresh[None, :, :]) ** 2).sum(axis=2)
            j = np.argmin(d2, axis=1)
            dj = d2[np.arange(len(q)), j]
            closer = dj < d_best
            best[closer] = fresh[j[closer]]
        return best

    def _add(self, pts: np.ndarray) -> None:
        if len(pts) == 0:
            return
        if self._n + len(pts) > len(self._nodes):
            grown = np.zeros((max(2 * len(self._nodes), self._n + len(pts)), 2))
            grown[: self._n] = self._nodes[: self._n]
            self._nodes = grown
        self._nodes[self._n : self._n + len(pts)] = pts
        self._n += len(pts)

    def run(self, grid: OccupancyGrid, rng: np.random.Generator, iterations: int, bounds: tuple[float, float, float, float],
            robot_xy: tuple[float, float]) -> np.ndarray:
        """``iterations`` RRT iterations on ``grid``; returns the frontier points detected, (N, 2)."""
        x0, x1, y0, y1 = bounds
        found: list[np.ndarray] = []
        left = int(iterations)
        while left > 0:
            n = min(self.batch, left)
            q = np.column_stack([rng.uniform(x0, x1, n), rng.uniform(y0, y1, n)])
            near = self._nearest(q)
            new = steer(near, q, self.eta)
            status, end = segment_check(grid, near, new)
            if self.local and (status == -1).any():
                j = int(np.argmax(status == -1))
                left -= j + 1  # the samples after the detection were drawn for the old tree: not used
                self._add(end[:j][status[:j] == 1])
                found.append(end[j : j + 1])
                self.reset(robot_xy)
                continue
            left -= n
            self._add(end[status == 1])
            found.append(end[status == -1])
        return np.vstack(found) if found else np.zeros((0, 2))


def information_gain(grid: OccupancyGrid, points_xy: np.ndarray, radius_m: float) -> np.ndarray:
    """rrt_exploration's ``informationGain`` for each point: what
    :func:`~vlmexplore.nav.gridops.unknown_area_at` gives (unknown m^2 whose cell centres lie within
    ``radius_m`` of the point), one compiled pass over each point's window where numba runs."""
    pts = np.ascontiguousarray(np.asarray(points_xy, dtype=float).reshape(-1, 2))
    fn = _unknown_area.compiled()
    if fn is None:
        return unknown_area_at(grid, pts, radius_m)
    out = np.zeros(len(pts))
    fn(grid.data, float(grid.origin[0]), float(grid.origin[1]), float(grid.resolution), pts, float(radius_m), out)
    return out


def _warm_area() -> tuple[Any, ...]:
    data = np.zeros((2, 2), np.int8)
    data.setflags(write=False)
    return data, 0.0, 0.0, 0.05, np.zeros((1, 2)), 0.1, np.zeros(1)


@kernel(warm=_warm_area)
def _unknown_area(data: Any, ox: float, oy: float, res: float, pts: Any, radius: float, out: Any) -> None:
    """:func:`~vlmexplore.nav.gridops.unknown_area_at`'s count, cell by cell (same arithmetic)."""
    h, w = data.shape
    rr = int(math.ceil(radius / res)) + 1
    r2 = radius * radius
    for i in range(pts.shape[0]):
        x = pts[i, 0]
        y = pts[i, 1]
        r0 = math.floor((y - oy) / res)
        c0 = math.floor((x - ox) / res)
        rs, re = max(0, r0 - rr), min(h, r0 + rr + 1)
        cs, ce = max(0, c0 - rr), min(w, c0 + rr + 1)
        n = 0
        for r in range(rs, re):
            dy = oy + (r + 0.5) * res - y
            dy2 = dy * dy
            for c in range(cs, ce):
                if data[r, c] == UNKNOWN:
                    dx = ox + (c + 0.5) * res - x
                    if dy2 + dx * dx <= r2:
                        n += 1
        out[i] = float(n) * res * res


def mean_shift(points: np.ndarray, bandwidth: float, max_iter: int = 300) -> np.ndarray:
    """Flat-kernel mean shift seeded at every point (sklearn MeanShift's algorithm with
    ``bin_seeding=False``): each seed moves to the mean of the points within ``bandwidth`` until it
    stops; centres are ranked by how many points they hold and those within ``bandwidth`` of a
    stronger one are dropped. Returns (K, 2) centres."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(pts) <= 1:
        return pts.copy()
    tree = cKDTree(pts)
    stop_thresh = 1e-3 * bandwidth
    c = pts.copy()
    n = np.zeros(len(pts), np.int64)
    active = np.ones(len(pts), bool)
    for _ in range(max_iter):  # every seed at once; a seed stops moving once its shift is tiny
        idx = np.flatnonzero(active)
        if len(idx) == 0:
            break
        near = tree.query_ball_point(c[idx], bandwidth)
        lens = np.fromiter((len(x) for x in near), np.int64, len(idx))
        empty = lens == 0
        active[idx[empty]] = False
        idx, lens = idx[~empty], lens[~empty]
        if len(idx) == 0:
            break
        flat = np.fromiter(itertools.chain.from_iterable(x for x in near if x), np.int64, int(lens.sum()))
        starts = np.concatenate([[0], np.cumsum(lens)[:-1]])
        new = np.add.reduceat(pts[flat], starts, axis=0) / lens[:, None]
        shift = np.hypot(new[:, 0] - c[idx, 0], new[:, 1] - c[idx, 1])
        c[idx] = new
        n[idx] = lens
        active[idx[shift < stop_thresh]] = False
    found: dict[tuple[float, float], int] = {}
    for (x, y), k in zip(c.tolist(), n.tolist(), strict=True):
        if k:
            found[(x, y)] = max(found.get((x, y), 0), k)
    if not found:
        return np.zeros((0, 2))
    ranked = sorted(found.items(), key=lambda kv: (-kv[1], kv[0]))
    centres = np.array([k for k, _ in ranked])
    keep = np.ones(len(centres), bool)
    for i in range(len(centres)):
        if not keep[i]:
            continue
        diff = centres[i + 1 :] - centres[i]
        sq = diff * diff
        d = np.sqrt(sq[:, 0] + sq[:, 1])  # np.linalg.norm(diff, axis=1), without its checks
        keep[i + 1 :][d < bandwidth] = False
    return centres[keep]


def filter_points(
    grid: OccupancyGrid,
    points: np.ndarray,
    *,
    bandwidth: float = 0.3,
    info_radius: float = 1.0,
    min_gain_m2: float = 0.2,
    blocked: np.ndarray | None = None,
) -> np.ndarray:
    """filter.py: cluster, then drop centres on the (inflated) obstacles or with too little gain."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(pts) == 0:
        return pts
    centres = mean_shift(pts, bandwidth) if len(pts) > 1 else pts
    keep = np.ones(len(centres), bool)
    if blocked is not None:
        for i, (x, y) in enumerate(centres):
            r, c = grid.world_to_cell(x, y)
            if not grid.in_bounds(r, c) or blocked[r, c]:
                keep[i] = False
    gains = information_gain(grid, centres, info_radius * 0.5)
    keep &= gains >= min_gain_m2
    return centres[keep]


def discount(grid: OccupancyGrid, assigned: tuple[float, float], centres: np.ndarray, gains: np.ndarray, radius: float) -> np.ndarray:
    """assigner/functions.py discount(): subtract the unknown area a centre shares with the assigned point."""
    out = gains.copy()
    res = grid.resolution
    r0, c0 = grid.world_to_cell(*assigned)
    rr = int(math.ceil(radius / res)) + 1
    rs, re = max(0, r0 - rr), min(grid.height, r0 + rr + 1)
    cs, ce = max(0, c0 - rr), min(grid.width, c0 + rr + 1)
    if rs >= re or cs >= ce:
        return out
    rows, cols = np.mgrid[rs:re, cs:ce]
    cx = grid.origin[0] + (cols + 0.5) * res
    cy = grid.origin[1] + (rows + 0.5) * res
    near_a = ((cx - assigned[0]) ** 2 + (cy - assigned[1]) ** 2 <= radius * radius) & grid.unknown[rs:re, cs:ce]
    if not near_a.any():
        return out
    ux, uy = cx[near_a], cy[near_a]
    c = np.asarray(centres, dtype=float).reshape(-1, 2)
    for s in range(0, len(c), 64):  # 64 centres at a time against every shared cell
        x, y = c[s : s + 64, 0, None], c[s : s + 64, 1, None]
        shared = np.count_nonzero((ux[None, :] - x) ** 2 + (uy[None, :] - y) ** 2 <= radius * radius, axis=1)
        left = out[s : s + 64] - shared * res * res
        out[s : s + 64] = np.where(left > 0.0, left, 0.0)  # max(0.0, left), as the original
    return out


def revenues(
    robot_xy: tuple[float, float],
    centres: np.ndarray,
    gains: np.ndarray,
    *,
    info_multiplier: float = 3.0,
    hysteresis_radius: float = 3.0,
    hysteresis_gain: float = 2.0,
    assigned: tuple[float, float] | None = None,
    raw_gains: np.ndarray | None = None,
) -> np.ndarray:
    """assigner.py revenue for each centre: ``info_multiplier * IG - distance``, IG boosted within
    ``hysteresis_radius`` of the robot. With ``assigned`` (a busy robot), centres within
    ``hysteresis_radius`` of the assigned point take ``raw_gains * hysteresis_gain`` instead."""
    c = np.asarray(centres, dtype=float).reshape(-1, 2)
    cost = np.hypot(c[:, 0] - robot_xy[0], c[:, 1] - robot_xy[1])
    ig = np.asarray(gains, dtype=float).copy()
    ig[cost <= hysteresis_radius] *= hysteresis_gain
    if assigned is not None:
        near = np.hypot(c[:, 0] - assigned[0], c[:, 1] - assigned[1]) < hysteresis_radius
        base = raw_gains if raw_gains is not None else gains
        ig[near] = np.asarray(base, dtype=float)[near] * hysteresis_gain
    return ig * info_multiplier - cost


@dataclass
class _Round:
    centres: np.ndarray
    gains: np.ndarray
    revenue: np.ndarray
    best: int = -1
    candidates: list[dict[str, Any]] = field(default_factory=list)


_Switch = tuple[tuple[float, float], _Round, OccupancyGrid, Pose]  # a new target, its round, map and pose
_GIVE_UP = "give_up"  # the reassign round blacklisted the current target: stop driving to it
_STALE = "stale"  # the map has not grown for no_growth_stop_s: stop exploring


class Nbv:
    """rrt_exploration's OpenCV detector + filter + assigner on one robot."""

    name = "nbv"

    def __init__(self, cfg: Config, rng: np.random.Generator, out_dir: Path | None = None) -> None:
        self.cfg = cfg
        self.p = cfg.nbv
        self.rng = rng
        self.points = np.zeros((0, 2))
        self.blacklist: list[tuple[float, float]] = []
        self.assigned: tuple[float, float] | None = None
        self.switches = 0
        self.detectors: list[RrtDetector] = []
        self.sampled_at = 0.0
        self.detected = {"opencv": 0, "global_rrt": 0, "local_rrt": 0}
        self.stall = StallReport(self.name, cfg.limits.stall_s)
        self.watch = ProgressWatch(self.p.no_progress_timeout_s, stale_s=self.p.no_growth_stop_s)
        self.state = "starting"

    def _detect(self, grid: OccupancyGrid, pose: Pose, now: float) -> np.ndarray:
        """This round's new points: getfrontier.py's, and the RRT detectors' since the last round."""
        p = self.p
        found = [opencv_frontier_points(grid, p.obstacle_thickness_px, p.merge_thickness_px, p.snap_points)]
        self.detected["opencv"] += len(found[0])
        if p.rrt_detectors:
            if not self.detectors:
                root = (pose.x, pose.y)
                self.detectors = [RrtDetector(root, p.rrt_global_eta, local=False), RrtDetector(root, p.rrt_local_eta, local=True)]
            n = int(round(p.rrt_iterations_per_s * min(max(0.0, now - self.sampled_at), RRT_CATCH_UP_S)))
            self.sampled_at = now
            ox, oy = grid.origin[0], grid.origin[1]
            bounds = (ox, ox + grid.width * grid.resolution, oy, oy + grid.height * grid.resolution)
            for name, det in zip(("global_rrt", "local_rrt"), self.detectors, strict=True):
                pts = det.run(grid, self.rng, n, bounds, (pose.x, pose.y))
                self.detected[name] += len(pts)
                found.append(pts)
        return np.vstack(found)

    def _round(self, grid: OccupancyGrid, pose: Pose, busy: bool, now: float) -> _Round:
        p = self.p
        new = self._detect(grid, pose, now)
        stored = self.points if p.keep_points else np.zeros((0, 2))
        pts = np.vstack([stored, new]) if len(stored) else new
        blocked = blocked_mask(grid, self.cfg.sim.robot_radius_m) if p.use_clearing_threshold else None
        centres = filter_points(grid, pts, bandwidth=p.bandwidth, info_radius=p.info_radius, min_gain_m2=p.min_gain_m2, blocked=blocked)
        if self.blacklist and len(centres):
            bl = np.asarray(self.blacklist)
            d = np.min(np.hypot(centres[:, None, 0] - bl[None, :, 0], centres[:, None, 1] - bl[None, :, 1]), axis=1)
            centres = centres[d >= p.blacklist_radius_m]
        self.points = centres
        raw = information_gain(grid, centres, p.info_radius)
        gains = raw
        if p.discount and self.assigned is not None and len(centres):
            gains = discount(grid, self.assigned, centres, raw, p.info_radius)
        rev = revenues(
            (pose.x, pose.y), centres, gains,
            info_multiplier=p.info_multiplier, hysteresis_radius=p.hysteresis_radius, hysteresis_gain=p.hysteresis_gain,
            assigned=self.assigned if busy else None, raw_gains=raw,
        )
        best = int(np.argmax(rev)) if len(rev) else -1
        cands: list[dict[str, Any]] = [
            {"index": i, "point": [float(c[0]), float(c[1])], "gain_m2": float(gains[i]), "revenue": float(rev[i])}
            for i, c in enumerate(centres)
        ]
        cands.sort(key=lambda d: -d["revenue"])
        return _Round(centres, gains, rev, best, cands[:10])

    def _blacklist(self, rec: EpisodeRecorder, point: tuple[float, float], why: str) -> None:
        self.blacklist.append(point)
        record_blacklist(rec, self.name, point, why)

    def _give_up(self, rec: EpisodeRecorder, robot: Robot, grid: OccupancyGrid, pose: Pose, target: tuple[float, float]) -> bool:
        """The progress watch (:class:`~vlmexplore.methods.base.ProgressWatch`): blacklist the
        targets pursued without progress for ``no_progress_timeout_s``; True when ``target`` is one."""
        dropped = self.watch.update(robot.now(), grid, pose, target)
        for p in dropped:
            self._blacklist(rec, p, "no_progress")
        return any(math.hypot(p[0] - target[0], p[1] - target[1]) < self.watch.same_m for p in dropped)

    def run(self, robot: Robot, rec: EpisodeRecorder, stop: StopCheck) -> str:
        reason = self._run(robot, rec, stop)
        rec.extra["nbv_detected_points"] = dict(self.detected)
        if reason == STUCK:
            self.stall.write(rec, robot.now(), self.state)
        return reason

    def _run(self, robot: Robot, rec: EpisodeRecorder, stop: StopCheck) -> str:
        self.sampled_at = robot.now()  # the detectors sample from the start, the spin included
        if self.p.initial_scan:
            r = initial_spin(robot, rec, self.cfg, stop)
            if r is not None:
                return r
        self.watch.start(robot.now(), robot.occupancy())
        why = "idle"
        idle_since: float | None = None
        while True:
            r = stop()
            if r is not None:
                return r
            grid = robot.occupancy()
            pose = robot.pose()
            now = robot.now()
            if self.watch.stale(now, grid):
                return self._stop_stale(rec, now)
            rnd = self._round(grid, pose, busy=False, now=now)
            if rnd.best < 0:
                idle_since = now if idle_since is None else idle_since
                if not self.p.rrt_detectors or now - idle_since >= self.p.idle_timeout_s:
                    rec.write(Stopped(method=self.name, reason="no frontier point left",
                                      detail={"idle_s": now - idle_since, "blacklist": len(self.blacklist),
                                              "given_up": self.watch.given_up,
                                              "detected": dict(self.detected)}))
                    return COMPLETE
                # the assigner idles; the RRT detectors keep sampling
                self.state = f"idle for {now - idle_since:.0f} s: no frontier point passed the filter"
                robot.wait(self.p.reassign_period_s)
                continue
            idle_since = None
            target = (float(rnd.centres[rnd.best, 0]), float(rnd.centres[rnd.best, 1]))
            if self._give_up(rec, robot, grid, pose, target):
                why = "after_no_progress"
                continue
            why, stopped = self._drive(robot, rec, stop, grid, pose, rnd, target, why)
            if stopped is not None:
                return stopped

    def _stop_stale(self, rec: EpisodeRecorder, now: float) -> str:
        """The map has not grown for ``no_growth_stop_s``: the points left are given up."""
        rec.write(Stopped(method=self.name, reason=f"the map did not grow for {self.p.no_growth_stop_s:g} s",
                          detail={"stale_s": now - self.watch.grown_at, "points_given_up": int(len(self.points)),
                                  "blacklist": len(self.blacklist), "given_up": self.watch.given_up,
                                  "detected": dict(self.detected)}))
        return COMPLETE

    def _drive(
        self, robot: Robot, rec: EpisodeRecorder, stop: StopCheck, grid: OccupancyGrid, pose: Pose, rnd: _Round,
        target: tuple[float, float], why: str,
    ) -> tuple[str, str | None]:
        """Send ``target`` (and any target a later round switches to) until the robot is idle again.
        Returns (the reason for the next decision, a stop reason or None)."""
        period = self.p.reassign_period_s
        while True:
            goal = reachable_goal(grid, plannable_field(grid, pose, self.cfg), target, prefer_free=False)
            self.assigned = target
            self._record(rec, pose, rnd, target, goal, why)
            self.stall.note(robot.now(), target, why)
            if goal is None:
                self._blacklist(rec, target, "no_path")
                self.assigned = None
                return "after_failure", None
            monitor = PeriodicReplan(robot, stop, period, partial(self._reassign, robot, rec, target))
            self.state = f"driving to ({goal[0]:.2f}, {goal[1]:.2f}) for the point at ({target[0]:.2f}, {target[1]:.2f})"
            result = robot.navigate(goal[0], goal[1], None, monitor)
            if monitor.stopped is not None:
                return why, monitor.stopped
            if monitor.switch == _STALE:
                self.assigned = None
                return why, self._stop_stale(rec, robot.now())
            if isinstance(monitor.switch, str):  # _GIVE_UP
                self.assigned = None
                return "after_no_progress", None
            if monitor.switch is not None:
                target, rnd, grid, pose = monitor.switch
                self.switches += 1
                rec.extra["nbv_goal_switches"] = self.switches
                why = "reassign_switch"
                continue
            if result.success:
                self._blacklist(rec, target, "reached")
                self.assigned = None
                return "after_reached", None
            self._blacklist(rec, target, f"failed:{result.reason}")
            self.assigned = None
            return "after_failure", None

    def _reassign(self, robot: Robot, rec: EpisodeRecorder, current: tuple[float, float]) -> _Switch | str | None:
        """The assigner's round while the robot drives to ``current``: a winner at least
        ``switch_tolerance_m`` away from it replaces it (None: keep driving); ``_GIVE_UP`` when
        the progress watch blacklisted ``current``, ``_STALE`` when the map has not grown for
        ``no_growth_stop_s``."""
        grid = robot.occupancy()
        pose = robot.pose()
        if self.watch.stale(robot.now(), grid):
            return _STALE
        if self._give_up(rec, robot, grid, pose, current):
            return _GIVE_UP
        rnd = self._round(grid, pose, busy=True, now=robot.now())
        if rnd.best < 0:
            return None
        w = (float(rnd.centres[rnd.best, 0]), float(rnd.centres[rnd.best, 1]))
        if math.hypot(w[0] - current[0], w[1] - current[1]) < self.p.switch_tolerance_m:
            return None
        return w, rnd, grid, pose

    def _record(self, rec: EpisodeRecorder, pose: Pose, rnd: _Round, target: tuple[float, float], goal: tuple[float, float] | None, why: str) -> None:
        rec.frontiers = [
            Frontier(index=i, goal=(c["point"][0], c["point"][1]), centroid=(c["point"][0], c["point"][1]),
                     points=np.asarray([c["point"]]), size=1, distance_m=pose.dist(c["point"][0], c["point"][1]))
            for i, c in enumerate(rnd.candidates[:5])
        ]
        rec.goal = goal
        rec.write(BaselineDecision(
            method=self.name, pose=[pose.x, pose.y, pose.yaw], candidates=rnd.candidates,
            fields={"n_points": int(len(rnd.centres)), "choice": rnd.best, "target": list(target),
                    "goal": list(goal) if goal else None, "reason": why}))


def make_method(cfg: Config, rng: np.random.Generator, out_dir: Path | None = None) -> Nbv:
    return Nbv(cfg, rng, out_dir)
