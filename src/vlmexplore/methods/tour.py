"""``tour``: a frontier-tour planner in the manner of FUEL's global tour and TARE's global layer.

It stands in for TARE and DSVP, the paper's hierarchical 3D planners, which need their own 3D
stacks (CMU's development environment); see docs/baselines.md.

Each plan (FUEL, ``frontier_finder`` + ``fast_exploration_manager``):
1. frontier cells: known free cells with a 4-neighbour unknown cell, minus cells the method has
   given up on; clusters are their 8-connected components, small ones dropped (``cluster_min_m``),
   large ones split in two along their principal axis until every cell lies within
   ``cluster_size_m / 2`` of the mean (FUEL ``splitHorizontally``, ``cluster_size_xy`` 2 m);
2. viewpoints on rings around each cluster's mean (``ring_min_m`` .. ``ring_max_m``, 3 rings, 15
   degree steps), on known free cells clear of obstacles and reachable, facing the mean direction
   of the cluster cells, each scored by the cluster cells it sees (line of sight, range, field of
   view; with ``view_unknown_side`` the line of sight must reach two cells into a cell's unknown
   side, so a viewpoint where the edge of a shadow was cast does not count the edge as seen);
   one must see at least ``min_visible_cells``; the best per cluster enters the tour;
3. costs between the robot and viewpoints: FUEL's ``ViewNode::computeCost``,
   ``max(path_length / v_max, |yaw change| / yaw_rate)``, path lengths on the current map, on a
   grid of ``path_cell_m`` cells (``robot_path_cell_m`` for the robot's; 0 = the map's cells);
4. an open ATSP from the robot (FUEL's depot trick: every return to the robot costs 0) solved with
   LKH through ``elkai``, with a nearest-neighbour + 2-opt fallback;
5. the robot drives to the first viewpoint of the tour; it re-plans on arrival, on failure, when
   the map blocks the viewpoint, and when the map has observed ``replan_fraction`` of the target
   cluster's cells, unless the viewpoint still sees ``replan_view_cells`` frontier cells within
   ``replan_view_radius_m`` of that cluster (the frontier moved on, but not away from the
   viewpoint). It stops when no cluster with a viewpoint is left.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import tcod.path

from vlmexplore.core.config import Config, TourConfig
from vlmexplore.core.grid import FREE, OCCUPIED, OccupancyGrid
from vlmexplore.core.ports import Frontier, Pose, Robot
from vlmexplore.methods.base import PeriodicReplan, initial_spin, record_blacklist
from vlmexplore.nav.gridops import (
    blocked_mask,
    clear_around,
    frontier_cells_free_side,
    known_window,
    robot_cell,
)
from vlmexplore.nav.planner import (
    ASTAR_MAX_GOALS,
    INT32_MAX,
    SQRT2_CONVERGENTS,
    unit_lengths,
    unit_pathfinder,
    unit_reach,
)
from vlmexplore.nav.tsp import solve_open_tour, tour_cost
from vlmexplore.runner.events import BaselineDecision, Stopped
from vlmexplore.runner.record import EpisodeRecorder, StopCheck
from vlmexplore.runner.terminations import COMPLETE
from vlmexplore.util.angles import wrap_angle


@dataclass
class Cluster:
    cells: np.ndarray  # (N, 2) row, col
    mean_xy: tuple[float, float]
    viewpoint: tuple[float, float] | None = None
    view_rc: tuple[int, int] | None = None
    yaw: float = 0.0
    visible: int = 0
    visible_cells: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), int))


def split_cluster(cells: np.ndarray, max_radius_cells: float) -> list[np.ndarray]:
    """Split along the principal axis until every cell lies within ``max_radius_cells`` of the mean."""
    out: list[np.ndarray] = []
    stack = [cells]
    while stack:
        c = stack.pop()
        mean = c.mean(axis=0)
        if len(c) < 2 or np.max(np.hypot(*(c - mean).T)) <= max_radius_cells:
            out.append(c)
            continue
        cov = np.cov((c - mean).T)
        w, v = np.linalg.eigh(cov)
        axis = v[:, int(np.argmax(w))]
        proj = (c - mean) @ axis
        a, b = c[proj >= 0], c[proj < 0]
        if len(a) == 0 or len(b) == 0:
            out.append(c)
            continue
        stack.extend([a, b])
    return out


def frontier_clusters(
    grid: OccupancyGrid, ignored: np.ndarray | None, cluster_size_m: float, cluster_min_m: float
) -> list[Cluster]:
    """Frontier cells (free side, 4-neighbour unknown) grouped 8-connected, filtered and split."""
    fc = frontier_cells_free_side(grid, 4)
    if ignored is not None:
        fc &= ~ignored
    n, lab = cv2.connectedComponents(fc.astype(np.uint8), connectivity=8)
    min_cells = max(1, int(math.ceil(cluster_min_m / grid.resolution)))
    out: list[Cluster] = []
    if n <= 1:
        return out
    rows, cols = np.nonzero(lab)
    labels = lab[rows, cols]
    order = np.argsort(labels, kind="stable")
    rows, cols, labels = rows[order], cols[order], labels[order]
    bounds = np.searchsorted(labels, np.arange(1, n + 1))
    for k in range(1, n):
        cells = np.stack([rows[bounds[k - 1] : bounds[k]], cols[bounds[k - 1] : bounds[k]]], axis=1)
        if len(cells) < min_cells:
            continue
        for part in split_cluster(cells, 0.5 * cluster_size_m / grid.resolution):
            if len(part) < max(1, min_cells // 2):
                continue
            m = grid.cells_to_world(part.mean(axis=0, keepdims=True))[0]
            out.append(Cluster(cells=part, mean_xy=(float(m[0]), float(m[1]))))
    return out


def visible_mask(
    opaque: np.ndarray, src_rc: tuple[float, float], cells: np.ndarray, max_range_cells: float
) -> np.ndarray:
    """Which ``cells`` (row, col) have a clear line of sight from ``src_rc`` (no opaque cell between)."""
    src = np.asarray(src_rc, dtype=float)
    d = cells.astype(float) - src
    length = np.hypot(d[:, 0], d[:, 1])
    ok = length <= max_range_cells
    if not ok.any():
        return ok
    steps = int(math.ceil(float(length[ok].max()) * 2)) + 1
    t = np.linspace(0.0, 1.0, steps)[None, :]
    rr = np.floor(src[0] + 0.5 + d[:, 0:1] * t).astype(int)
    cc = np.floor(src[1] + 0.5 + d[:, 1:2] * t).astype(int)
    h, w = opaque.shape
    np.clip(rr, 0, h - 1, out=rr)
    np.clip(cc, 0, w - 1, out=cc)
    hit = opaque[rr, cc]
    # the target cell itself may be the boundary; ignore samples at the target cell
    at_target = (rr == cells[:, 0:1]) & (cc == cells[:, 1:2])
    blocked = np.any(hit & ~at_target, axis=1)
    return ok & ~blocked


def _visibility(opaque: np.ndarray, srcs: np.ndarray, cells: np.ndarray, max_range_cells: float) -> np.ndarray:
    """(S, N) bool: which ``cells`` each source cell sees (line of sight through non-opaque cells)."""
    d = cells[None, :, :].astype(float) - srcs[:, None, :].astype(float)  # (S, N, 2)
    length = np.hypot(d[..., 0], d[..., 1])
    ok = length <= max_range_cells
    if not ok.any():
        return ok
    steps = int(math.ceil(float(length[ok].max()) * 2)) + 1
    t = np.linspace(0.0, 1.0, steps)
    # Samples lie between two cells of the grid, so they need no clipping; one flat index per
    # sample (row * width + col) reads the grid and recognises the target cell.
    w = opaque.shape[1]
    flat = np.floor(srcs[:, None, None, 0] + 0.5 + d[..., 0:1] * t).astype(np.int32)
    flat *= w
    flat += np.floor(srcs[:, None, None, 1] + 0.5 + d[..., 1:2] * t).astype(np.int32)
    target = (cells[:, 0].astype(np.int32) * w + cells[:, 1].astype(np.int32))[None, :, None]
    hit = opaque.ravel()[flat] & (flat != target)
    return ok & ~hit.any(axis=2)


def unknown_side(grid: OccupancyGrid, cells: np.ndarray, depth: int = 2) -> np.ndarray:
    """For each frontier cell (row, col), the cell ``depth`` steps from it toward its first unknown
    4-neighbour (up, down, right, left), clipped to the grid: a point inside the unknown space the
    frontier cell borders (the cell itself when no neighbour is unknown). On a frontier that is
    the edge of a shadow, one step lies on the edge and may still pass a line-of-sight test from
    where the shadow was cast; two steps lie inside it."""
    unknown = grid.unknown
    h, w = unknown.shape
    step = np.zeros_like(cells)
    todo = np.ones(len(cells), bool)
    for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1)):
        r = np.clip(cells[:, 0] + dr, 0, h - 1)
        c = np.clip(cells[:, 1] + dc, 0, w - 1)
        hit = todo & unknown[r, c]
        step[hit] = (dr, dc)
        todo &= ~hit
    out = cells + depth * step
    np.clip(out[:, 0], 0, h - 1, out=out[:, 0])
    np.clip(out[:, 1], 0, w - 1, out=out[:, 1])
    return out


def sample_viewpoints(
    grid: OccupancyGrid,
    cluster: Cluster,
    dist: np.ndarray,
    blocked: np.ndarray,
    p: TourConfig,
    hfov_rad: float,
) -> None:
    """Fill ``cluster``'s best viewpoint (ring samples, FUEL ``sampleViewpoints``)."""
    res = grid.resolution
    opaque = grid.occupied
    cells = cluster.cells
    mean_rc = cells.mean(axis=0)
    need = max(1, min(int(p.min_visible_cells), int(math.ceil(0.5 * len(cells)))))
    radii = np.linspace(p.ring_min_m, p.ring_max_m, max(1, int(p.rings)))
    angles = np.deg2rad(np.arange(0.0, 360.0, p.ring_step_deg))
    rad_g, ang_g = np.meshgrid(radii, angles, indexing="ij")
    vr = np.rint(mean_rc[0] + rad_g.ravel() / res * np.sin(ang_g.ravel())).astype(int)
    vc = np.rint(mean_rc[1] + rad_g.ravel() / res * np.cos(ang_g.ravel())).astype(int)
    inside = (vr >= 0) & (vr < grid.height) & (vc >= 0) & (vc < grid.width)
    vr, vc = vr[inside], vc[inside]
    valid = (grid.data[vr, vc] == FREE) & ~blocked[vr, vc] & np.isfinite(dist[vr, vc])
    srcs = np.stack([vr[valid], vc[valid]], axis=1)
    best: tuple[int, float, tuple[int, int], float, np.ndarray] | None = None
    if len(srcs):
        sub = cells if len(cells) <= 64 else cells[np.linspace(0, len(cells) - 1, 64).astype(int)]
        # a frontier cell counts as seen when the line of sight reaches past it into its unknown
        # side (view_unknown_side), else when it reaches the cell itself
        vis = _visibility(opaque, srcs, unknown_side(grid, sub) if p.view_unknown_side else sub, p.view_range_m / res)
        scale = len(cells) / len(sub)
        # per source: the yaw toward the mean of the cells it sees, and how many of those lie in
        # its field of view. All sources at once; the offsets are whole numbers, so their sums
        # and means are exact, and each angle is the same arctan2 of the same offsets.
        dd = sub[None, :, :] - srcs[:, None, :]  # (S, N, 2)
        n_seen = vis.sum(axis=1)
        mean0 = np.where(vis, dd[..., 0], 0).sum(axis=1) / np.maximum(n_seen, 1)
        mean1 = np.where(vis, dd[..., 1], 0).sum(axis=1) / np.maximum(n_seen, 1)
        ang = np.arctan2(dd[..., 0], dd[..., 1])
        for k in np.flatnonzero(n_seen):
            r, c = int(srcs[k, 0]), int(srcs[k, 1])
            yaw = math.atan2(float(mean0[k]), float(mean1[k]))
            in_fov = vis[k] & (np.abs((ang[k] - yaw + np.pi) % (2 * np.pi) - np.pi) <= hfov_rad / 2)
            n = int(round(int(in_fov.sum()) * scale))
            # ties go to the earlier sample (inner ring first): the choice does not depend on where
            # the robot is, so an unchanged cluster keeps its viewpoint and its cached path costs
            if n >= need and (best is None or n > best[0]):
                best = (n, 0.0, (r, c), yaw, sub[in_fov])
    if best is None and p.fallback_viewpoint:
        # the nearest candidate, if it lies within ring_max_m, lies in this box (the same cell as
        # the nearest over the whole map: row-major order is kept)
        half = int(math.ceil(p.ring_max_m / res)) + 1
        r0, c0 = max(0, int(mean_rc[0]) - half), max(0, int(mean_rc[1]) - half)
        r1, c1 = int(mean_rc[0]) + half + 1, int(mean_rc[1]) + half + 1
        cand = np.isfinite(dist[r0:r1, c0:c1]) & (grid.data[r0:r1, c0:c1] == FREE) & ~blocked[r0:r1, c0:c1]
        idx = np.argwhere(cand) + np.array([r0, c0])
        if len(idx):
            d2 = (idx[:, 0] - mean_rc[0]) ** 2 + (idx[:, 1] - mean_rc[1]) ** 2
            kk = int(np.argmin(d2))
            r, c = int(idx[kk, 0]), int(idx[kk, 1])
            if math.sqrt(float(d2[kk])) * res <= p.ring_max_m:
                vis1 = visible_mask(opaque, (r, c), cells, p.view_range_m / res)
                if vis1.any():
                    dd = cells[vis1] - np.array([r, c])
                    yaw = math.atan2(float(dd[:, 0].mean()), float(dd[:, 1].mean()))
                    best = (int(vis1.sum()), -float(dist[r, c]), (r, c), yaw, cells[vis1])
    if best is None:
        return
    n, _, (r, c), yaw, seen_cells = best
    cluster.view_rc = (r, c)
    cluster.viewpoint = grid.cell_to_world(r, c)
    cluster.yaw = yaw
    cluster.visible = n
    cluster.visible_cells = seen_cells


def view_cost(path_m: float, yaw_from: float, yaw_to: float, v_max: float, yaw_rate: float) -> float:
    """FUEL ViewNode::computeCost without the current-velocity term: seconds."""
    if not math.isfinite(path_m):
        return math.inf
    return max(path_m / v_max, abs(wrap_angle(yaw_to - yaw_from)) / yaw_rate)


@dataclass
class TourPlan:
    clusters: list[Cluster]
    order: list[int]  # indices into clusters, in tour order
    cost_s: float


class _ViewInputs:
    """What a cluster's viewpoint depends on (:func:`sample_viewpoints`): its cells and, around
    them, the occupied, free, blocked and reachable cells within the rings and the view lines (a
    box of ``ring_max_m`` plus the cluster's extent). A cluster whose key has not changed since
    the last plan gets the same viewpoint again without sampling (viewpoints never depend on
    where the robot is, only on whether it can reach them)."""

    def __init__(self, grid: OccupancyGrid, dist: np.ndarray, blocked: np.ndarray, p: TourConfig) -> None:
        d = grid.data
        self.code = ((d == OCCUPIED).view(np.uint8) | ((d == FREE).view(np.uint8) << 1) | (blocked.view(np.uint8) << 2)
                     | (np.isfinite(dist).view(np.uint8) << 3))
        self.reach = int(math.ceil(p.ring_max_m / grid.resolution)) + 2

    def key(self, cl: Cluster) -> bytes:
        cells = np.ascontiguousarray(cl.cells, dtype=np.int64)
        k = self.reach
        h, w = self.code.shape
        r0, r1 = max(0, int(cells[:, 0].min()) - k), min(h, int(cells[:, 0].max()) + k + 1)
        c0, c1 = max(0, int(cells[:, 1].min()) - k), min(w, int(cells[:, 1].max()) + k + 1)
        box = np.array([r0, r1, c0, c1, len(cells)], dtype=np.int64)
        return box.tobytes() + cells.tobytes() + np.ascontiguousarray(self.code[r0:r1, c0:c1]).tobytes()


class CoarseGrid:
    """The traversable cells on a grid of about ``cell_m`` cells (a coarse cell is traversable when
    any of its cells is), over the known part of the map plus a margin, grown to hold ``rcs``;
    8-connected path lengths on it by libtcod (whole-number weights p/q of sqrt(2))."""

    def __init__(self, ok_full: np.ndarray, rcs: list[tuple[int, int]], res: float, cell_m: float,
                 window: tuple[int, int, int, int] | None) -> None:
        r0, r1, c0, c1 = window if window is not None else (0, ok_full.shape[0], 0, ok_full.shape[1])
        if rcs:
            r0 = min(r0, min(r for r, _ in rcs))
            c0 = min(c0, min(c for _, c in rcs))
            r1 = max(r1, max(r for r, _ in rcs) + 1)
            c1 = max(c1, max(c for _, c in rcs) + 1)
        self.r0, self.r1, self.c0, self.c1 = r0, r1, c0, c1
        self.res = res
        ok = ok_full[r0:r1, c0:c1]
        f = self.f = max(1, int(round(cell_m / res)))
        if f > 1:
            h, w = ok.shape
            hh, ww = -(-h // f), -(-w // f)
            padded = np.zeros((hh * f, ww * f), bool)
            padded[:h, :w] = ok
            coarse: np.ndarray = np.asarray(padded.reshape(hh, f, ww, f).any(axis=(1, 3)))
        else:
            coarse = np.asarray(ok)
        self.open = np.ascontiguousarray(coarse, dtype=bool)
        n_open = int(np.count_nonzero(self.open))
        fits = [(d, k) for d, k in SQRT2_CONVERGENTS if n_open * d < INT32_MAX]
        self.diag, self.card = fits[0] if fits else SQRT2_CONVERGENTS[-1]
        self._comp: np.ndarray | None = None

    def holds(self, rc: tuple[int, int]) -> bool:
        return self.r0 <= rc[0] < self.r1 and self.c0 <= rc[1] < self.c1

    def cell(self, rc: tuple[int, int]) -> tuple[int, int]:
        return (rc[0] - self.r0) // self.f, (rc[1] - self.c0) // self.f

    @property
    def comp(self) -> np.ndarray:
        if self._comp is None:
            _, self._comp = cv2.connectedComponents(self.open.view(np.uint8), connectivity=8, ltype=cv2.CV_32S)
        return self._comp

    def lengths(self, src_rc: tuple[int, int], dst_rcs: list[tuple[int, int]]) -> np.ndarray:
        """Metres from ``src_rc`` to each of ``dst_rcs`` (full-grid cells inside the window; inf
        where no path joins their coarse cells), one search stopping at the last of them."""
        d = np.full(len(dst_rcs), np.inf)
        src = self.cell(src_rc)
        dst = [self.cell(t) for t in dst_rcs]
        coarse, comp = self.open, self.comp
        if not coarse[src]:
            return d
        ends = [e for e in dst if coarse[e] and comp[e] == comp[src]]
        if not ends:
            return d
        goals = set(ends)
        if len(goals) > ASTAR_MAX_GOALS:
            # the ends lie all over the known map: libtcod's Dijkstra over the whole window (the
            # same lengths as a search stopped at the last end, without building a graph)
            dist = np.full(self.open.shape, INT32_MAX, np.int32)
            dist[src] = 0
            tcod.path.dijkstra2d(dist, self.open.view(np.int8), self.card, self.diag, out=dist)
        else:
            # libtcod's A*, nearest end first
            pf = unit_pathfinder(self.open, self.diag, self.card, len(goals))
            pf.add_root(src)
            si, sj = src
            for e in sorted(goals, key=lambda e: (e[0] - si) ** 2 + (e[1] - sj) ** 2):
                pf.resolve(e)
            dist = pf.distance
        unreached = np.iinfo(dist.dtype).max
        scale = self.res * self.f / self.card
        return np.array([float(dist[e]) * scale if coarse[e] and dist[e] != unreached else np.inf for e in dst])


class Tour:
    """FUEL-style global frontier tour on the 2D map."""

    name = "tour"

    def __init__(self, cfg: Config, rng: np.random.Generator, out_dir: Path | None = None) -> None:
        self.cfg = cfg
        self.p = cfg.tour
        self.ignored: np.ndarray | None = None
        self._cache: dict[tuple[tuple[int, int], tuple[int, int]], float] = {}
        # viewpoints of the last plan's clusters, by everything their choice depends on
        self._views: dict[bytes, tuple[Any, ...]] = {}
        self.replans = 0

    def _ignored_for(self, grid: OccupancyGrid) -> np.ndarray:
        if self.ignored is None or self.ignored.shape != grid.data.shape:
            self.ignored = np.zeros(grid.data.shape, bool)
        return self.ignored

    def plan(self, grid: OccupancyGrid, pose: Pose) -> TourPlan:
        p = self.p
        radius = self.cfg.sim.robot_radius_m
        # the robot's reachable cells (gridops.reachable_field's finite cells, from components);
        # path lengths are searched below for the chosen viewpoints only
        rc = robot_cell(grid, pose)
        blocked = blocked_mask(grid, radius)
        # gridops.traversable, from the same blocked mask
        passable = ~blocked & ((grid.free | grid.unknown) if self.cfg.nav.allow_unknown else grid.free)
        ok = clear_around(passable, rc, radius / grid.resolution)
        kw = known_window(grid)
        dist = unit_reach(ok, rc, kw)
        clusters = frontier_clusters(grid, self._ignored_for(grid), p.cluster_size_m, p.cluster_min_m)
        hfov = math.radians(self.cfg.sim.camera_hfov_deg)
        good: list[Cluster] = []
        views = _ViewInputs(grid, dist, blocked, p)
        kept: dict[bytes, tuple[Any, ...]] = {}
        for cl in clusters:
            key = views.key(cl)
            hit = self._views.get(key)
            if hit is None:
                sample_viewpoints(grid, cl, dist, blocked, p, hfov)
                hit = (cl.viewpoint, cl.view_rc, cl.yaw, cl.visible, cl.visible_cells)
            else:
                cl.viewpoint, cl.view_rc, cl.yaw, cl.visible, cl.visible_cells = hit
            kept[key] = hit
            if cl.viewpoint is not None:
                good.append(cl)
        self._views = kept
        if not good:
            return TourPlan([], [], 0.0)
        n = len(good) + 1
        v, yd = self.cfg.sim.max_speed_mps, self.cfg.sim.max_yaw_rate_rps
        cost = np.zeros((n, n))
        yaws = [pose.yaw] + [cl.yaw for cl in good]
        rcs = [cl.view_rc for cl in good if cl.view_rc is not None]
        coarse = CoarseGrid(ok, rcs, grid.resolution, p.path_cell_m, kw)
        to_views = self.robot_lengths(ok, rc, rcs, grid.resolution, dist, kw, coarse)
        for j, cl in enumerate(good, start=1):
            cost[0, j] = view_cost(to_views[j - 1], pose.yaw, cl.yaw, v, yd)
        if n > 2:
            lengths = self._pairwise(coarse, rcs)
            for i in range(1, n):
                for j in range(1, n):
                    if i != j:
                        cost[i, j] = view_cost(lengths[i - 1, j - 1], yaws[i], yaws[j], v, yd)
        order = solve_open_tour(cost, p.solver, int(p.elkai_runs))
        self.replans += 1
        return TourPlan(good, [k - 1 for k in order[1:]], tour_cost(order, np.where(np.isfinite(cost), cost, 0.0)))

    def robot_lengths(self, ok: np.ndarray, rc: tuple[int, int], rcs: list[tuple[int, int]], res: float,
                       reach: np.ndarray, window: tuple[int, int, int, int] | None, coarse: CoarseGrid) -> list[float]:
        """Path lengths from the robot to each viewpoint: exact on the map's cells when
        ``robot_path_cell_m`` is 0, else on a grid of about that cell size (the pairwise grid when
        the sizes agree: the same search as one more viewpoint's row)."""
        cell_m = self.p.robot_path_cell_m
        if cell_m <= 0 or not rcs:
            return unit_lengths(ok, rc, rcs, res, reach, window)
        grid = coarse if coarse.f == max(1, int(round(cell_m / res))) else CoarseGrid(ok, rcs, res, cell_m, window)
        if not grid.holds(rc):
            return unit_lengths(ok, rc, rcs, res, reach, window)
        live = [j for j, t in enumerate(rcs) if math.isfinite(reach[t])]
        out = [math.inf] * len(rcs)
        for j, d in zip(live, grid.lengths(rc, [rcs[j] for j in live]), strict=True):
            out[j] = d
        return out

    def _pairwise(self, coarse: CoarseGrid, key_rcs: list[tuple[int, int]]) -> np.ndarray:
        """Symmetric path lengths between viewpoints on ``coarse`` (a grid of about ``path_cell_m``
        cells), cached by cell pair between plans (FUEL keeps them per cluster and recomputes only
        for changed clusters)."""
        m = len(key_rcs)
        out = np.zeros((m, m))
        # Lengths are symmetric: a search from a viewpoint fills its row and column, so sources
        # with the most missing pairs (new viewpoints) go first and the others mostly find theirs.
        n_missing = [sum(1 for j in range(m) if j != i and (key_rcs[i], key_rcs[j]) not in self._cache) for i in range(m)]
        for i in sorted(range(m), key=lambda i: -n_missing[i]):
            missing = [j for j in range(m) if j != i and (key_rcs[i], key_rcs[j]) not in self._cache]
            if missing:
                d = coarse.lengths(key_rcs[i], [key_rcs[j] for j in missing])
                for j, dj in zip(missing, d, strict=True):
                    self._cache[(key_rcs[i], key_rcs[j])] = float(dj)
                    self._cache[(key_rcs[j], key_rcs[i])] = float(dj)
        for i in range(m):
            for j in range(m):
                if j != i:
                    out[i, j] = self._cache[(key_rcs[i], key_rcs[j])]
        if len(self._cache) > 200000:
            self._cache.clear()
        return out

    def run(self, robot: Robot, rec: EpisodeRecorder, stop: StopCheck) -> str:
        if self.p.initial_scan:
            r = initial_spin(robot, rec, self.cfg, stop)
            if r is not None:
                return r
        why = "initial"
        last_cells: set[tuple[int, int]] = set()
        while True:
            r = stop()
            if r is not None:
                return r
            grid = robot.occupancy()
            pose = robot.pose()
            tp = self.plan(grid, pose)
            if not tp.order:
                rec.write(Stopped(method=self.name, reason="no frontier cluster with a viewpoint left"))
                return COMPLETE
            target = tp.clusters[tp.order[0]]
            assert target.viewpoint is not None
            self._record(rec, pose, tp, why)
            tcells = {(int(a), int(b)) for a, b in target.cells}
            changed = partial(self._target_changed, robot, target, grid.data.shape, robot.odometer())
            monitor = PeriodicReplan(robot, stop, self.p.replan_period_s, changed)
            vx, vy = target.viewpoint
            result = robot.navigate(vx, vy, target.yaw, monitor)
            if monitor.stopped is not None:
                return monitor.stopped
            if monitor.switch:
                why = "target_changed"
                continue
            g = robot.occupancy()
            ign = self._ignored_for(g)
            if result.success:
                # give up on cells the viewpoint should have seen but did not (guarantees progress)
                fc = frontier_cells_free_side(g, 4)
                vis = target.visible_cells
                if len(vis):
                    left = fc[vis[:, 0], vis[:, 1]]
                    ign[vis[left, 0], vis[left, 1]] = True
                why = "arrived"
                if tcells == last_cells:
                    ign[target.cells[:, 0], target.cells[:, 1]] = True
                last_cells = tcells
            else:
                ign[target.cells[:, 0], target.cells[:, 1]] = True
                record_blacklist(rec, self.name, target.viewpoint, f"failed:{result.reason}")
                why = "after_failure"

    def _target_changed(self, robot: Robot, target: Cluster, shape: tuple[int, ...], odometer0: float) -> bool | None:
        """Asked every ``replan_period_s`` of the drive to ``target``: True to re-plan now, None
        to drive on."""
        g = robot.occupancy()
        if g.data.shape != shape:
            return True
        vr, vc = target.view_rc if target.view_rc else (0, 0)
        if g.data[vr, vc] == OCCUPIED:  # the viewpoint is blocked: re-plan at once
            return True
        fc = frontier_cells_free_side(g, 4)
        if fc[target.cells[:, 0], target.cells[:, 1]].mean() > 1.0 - self.p.replan_fraction:
            return None  # the target cluster is still there
        if robot.odometer() - odometer0 < self.p.replan_min_m:
            return None  # asked again at the next check
        if self.p.replan_view_cells > 0 and self._frontier_in_view(g, fc, target) >= self.p.replan_view_cells:
            return None  # the frontier moved on, but the viewpoint still looks at it
        return True

    def _frontier_in_view(self, grid: OccupancyGrid, fc: np.ndarray, target: Cluster) -> int:
        """How many frontier cells (``fc``, less those given up on) ``target``'s viewpoint sees, as
        :func:`sample_viewpoints` counts them (line of sight, ``view_range_m``, the camera's field
        of view around the viewpoint's yaw, ``view_unknown_side``), among those within
        ``replan_view_radius_m`` of the target cluster's mean when that is set."""
        if target.view_rc is None:
            return 0
        r, c = target.view_rc
        res = grid.resolution
        k = int(math.ceil(self.p.view_range_m / res))
        r0, c0 = max(0, r - k), max(0, c - k)
        box = fc[r0 : r + k + 1, c0 : c + k + 1]
        if self.ignored is not None and self.ignored.shape == fc.shape:
            box = box & ~self.ignored[r0 : r + k + 1, c0 : c + k + 1]
        cells = np.argwhere(box) + np.array([r0, c0])
        if len(cells) and self.p.replan_view_radius_m > 0:
            m = grid.world_to_cell(*target.mean_xy)
            near = np.hypot(cells[:, 0] - m[0], cells[:, 1] - m[1]) <= self.p.replan_view_radius_m / res
            cells = cells[near]
        if not len(cells):
            return 0
        d = cells - np.array([r, c])
        ang = np.arctan2(d[:, 0], d[:, 1])
        hfov = math.radians(self.cfg.sim.camera_hfov_deg)
        cells = cells[np.abs((ang - target.yaw + np.pi) % (2 * np.pi) - np.pi) <= hfov / 2]
        if not len(cells):
            return 0
        ends = unknown_side(grid, cells) if self.p.view_unknown_side else cells
        return int(np.count_nonzero(visible_mask(grid.occupied, (r, c), ends, self.p.view_range_m / res)))

    def _record(self, rec: EpisodeRecorder, pose: Pose, tp: TourPlan, why: str) -> None:
        first = tp.clusters[tp.order[0]]
        rec.goal = first.viewpoint
        grid_pts = [tp.clusters[k] for k in tp.order[:5]]
        rec.frontiers = [
            Frontier(index=i, goal=cl.viewpoint or cl.mean_xy, centroid=cl.mean_xy,
                     points=np.asarray([cl.mean_xy]), size=len(cl.cells), distance_m=pose.dist(*cl.mean_xy))
            for i, cl in enumerate(grid_pts)
        ]
        rec.extra["tour_replans"] = self.replans
        rec.write(BaselineDecision(
            method=self.name, pose=[pose.x, pose.y, pose.yaw],
            candidates=[{"index": int(k), "cluster_mean": list(tp.clusters[k].mean_xy),
                         "viewpoint": list(tp.clusters[k].viewpoint or ()), "yaw": tp.clusters[k].yaw,
                         "visible": tp.clusters[k].visible, "cells": len(tp.clusters[k].cells)} for k in tp.order[:10]],
            fields={"n_clusters": len(tp.clusters), "tour": [int(k) for k in tp.order], "tour_cost_s": tp.cost_s,
                    "choice": int(tp.order[0]), "goal": list(first.viewpoint or ()), "reason": why}))


def make_method(cfg: Config, rng: np.random.Generator, out_dir: Path | None = None) -> Tour:
    return Tour(cfg, rng, out_dir)


__all__ = ["CoarseGrid", "Tour", "solve_open_tour", "frontier_clusters", "split_cluster", "sample_viewpoints", "robot_cell",
           "unknown_side", "visible_mask"]
