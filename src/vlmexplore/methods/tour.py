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
   view); one must see at least ``min_visible_cells``; the best per cluster enters the tour;
3. costs between the robot and viewpoints: FUEL's ``ViewNode::computeCost``,
   ``max(path_length / v_max, |yaw change| / yaw_rate)``, path lengths on the current map;
4. an open ATSP from the robot (FUEL's depot trick: every return to the robot costs 0) solved with
   LKH through ``elkai``, with a nearest-neighbour + 2-opt fallback;
5. the robot drives to the first viewpoint of the tour; it re-plans on arrival, on failure, and
   when the map has observed ``replan_fraction`` of the target cluster's cells (or blocked its
   viewpoint). It stops when no cluster with a viewpoint is left.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from vlmexplore.core.config import Config, TourConfig
from vlmexplore.core.grid import OccupancyGrid
from vlmexplore.core.ports import Frontier, Pose, Robot
from vlmexplore.methods.base import spin
from vlmexplore.nav.gridops import (
    blocked_mask,
    clear_around,
    frontier_cells_free_side,
    known_window,
    robot_cell,
    traversable,
)
from vlmexplore.nav.planner import INT32_MAX, SQRT2_CONVERGENTS, unit_lengths, unit_pathfinder, unit_reach
from vlmexplore.nav.tsp import solve_open_tour, tour_cost
from vlmexplore.runner.record import EpisodeRecorder, StopCheck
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
    rr = np.floor(srcs[:, None, None, 0] + 0.5 + d[..., 0:1] * t).astype(np.int32)
    cc = np.floor(srcs[:, None, None, 1] + 0.5 + d[..., 1:2] * t).astype(np.int32)
    h, w = opaque.shape
    np.clip(rr, 0, h - 1, out=rr)
    np.clip(cc, 0, w - 1, out=cc)
    hit = opaque[rr, cc] & ~((rr == cells[None, :, 0:1]) & (cc == cells[None, :, 1:2]))
    return ok & ~hit.any(axis=2)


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
    valid = grid.free[vr, vc] & ~blocked[vr, vc] & np.isfinite(dist[vr, vc])
    srcs = np.stack([vr[valid], vc[valid]], axis=1)
    best: tuple[int, float, tuple[int, int], float, np.ndarray] | None = None
    if len(srcs):
        sub = cells if len(cells) <= 64 else cells[np.linspace(0, len(cells) - 1, 64).astype(int)]
        vis = _visibility(opaque, srcs, sub, p.view_range_m / res)
        scale = len(cells) / len(sub)
        for k in np.flatnonzero(vis.any(axis=1)):
            r, c = int(srcs[k, 0]), int(srcs[k, 1])
            seen = sub[vis[k]]
            dd = seen - np.array([r, c])
            yaw = math.atan2(float(dd[:, 0].mean()), float(dd[:, 1].mean()))
            ang = np.arctan2(dd[:, 0], dd[:, 1])
            in_fov = np.abs((ang - yaw + np.pi) % (2 * np.pi) - np.pi) <= hfov_rad / 2
            n = int(round(int(in_fov.sum()) * scale))
            # ties go to the earlier sample (inner ring first): the choice does not depend on where
            # the robot is, so an unchanged cluster keeps its viewpoint and its cached path costs
            if n >= need and (best is None or n > best[0]):
                best = (n, 0.0, (r, c), yaw, seen[in_fov])
    if best is None and p.fallback_viewpoint:
        cand = np.isfinite(dist) & grid.free & ~blocked
        idx = np.argwhere(cand)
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
        self.code = ((d == 100).view(np.uint8) | ((d == 0).view(np.uint8) << 1) | (blocked.view(np.uint8) << 2)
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
        ok = clear_around(traversable(grid, radius, self.cfg.nav.allow_unknown), rc, radius / grid.resolution)
        kw = known_window(grid)
        dist = unit_reach(ok, rc, kw)
        blocked = blocked_mask(grid, radius)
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
        to_views = unit_lengths(ok, rc, [cl.view_rc for cl in good if cl.view_rc is not None], grid.resolution, dist, kw)
        for j, cl in enumerate(good, start=1):
            cost[0, j] = view_cost(to_views[j - 1], pose.yaw, cl.yaw, v, yd)
        if n > 2:
            lengths = self._pairwise(ok, [cl.view_rc for cl in good if cl.view_rc is not None], grid.resolution,
                                     known_window(grid))
            for i in range(1, n):
                for j in range(1, n):
                    if i != j:
                        cost[i, j] = view_cost(lengths[i - 1, j - 1], yaws[i], yaws[j], v, yd)
        order = solve_open_tour(cost, p.solver, int(p.elkai_runs))
        self.replans += 1
        return TourPlan(good, [k - 1 for k in order[1:]], tour_cost(order, np.where(np.isfinite(cost), cost, 0.0)))

    def _pairwise(self, ok_full: np.ndarray, rcs_full: list[tuple[int, int]], res: float,
                  window: tuple[int, int, int, int] | None = None) -> np.ndarray:
        """Symmetric path lengths between viewpoints, on a grid of about ``path_cell_m`` cells (a coarse cell is
        traversable when any of its cells is), cached by cell pair between plans (FUEL keeps them
        per cluster and recomputes only for changed clusters)."""
        # Search only the known part of the map (plus a margin): viewpoints lie in it.
        r0, r1, c0, c1 = window if window is not None else (0, ok_full.shape[0], 0, ok_full.shape[1])
        if rcs_full:
            r0 = min(r0, min(r for r, _ in rcs_full))
            c0 = min(c0, min(c for _, c in rcs_full))
            r1 = max(r1, max(r for r, _ in rcs_full) + 1)
            c1 = max(c1, max(c for _, c in rcs_full) + 1)
        ok = ok_full[r0:r1, c0:c1]
        key_rcs = rcs_full  # cache keys stay in full-grid cells
        rcs = [(r - r0, c - c0) for r, c in rcs_full]
        f = max(1, int(round(self.p.path_cell_m / res)))
        if f > 1:
            h, w = ok.shape
            hh, ww = -(-h // f), -(-w // f)
            padded = np.zeros((hh * f, ww * f), bool)
            padded[:h, :w] = ok
            coarse: np.ndarray = np.asarray(padded.reshape(hh, f, ww, f).any(axis=(1, 3)))
        else:
            coarse = np.asarray(ok)
        crc = [(r // f, c // f) for r, c in rcs]
        m = len(rcs)
        out = np.zeros((m, m))
        n_open = int(np.count_nonzero(coarse))
        fits = [(d, k) for d, k in SQRT2_CONVERGENTS if n_open * d < INT32_MAX]
        diag, card = fits[0] if fits else SQRT2_CONVERGENTS[-1]
        open_cells = np.ascontiguousarray(coarse, dtype=bool)
        _, comp = cv2.connectedComponents(open_cells.view(np.uint8), connectivity=8, ltype=cv2.CV_32S)
        # Lengths are symmetric: a search from a viewpoint fills its row and column, so sources
        # with the most missing pairs (new viewpoints) go first and the others mostly find theirs.
        n_missing = [sum(1 for j in range(m) if j != i and (key_rcs[i], key_rcs[j]) not in self._cache) for i in range(m)]
        for i in sorted(range(m), key=lambda i: -n_missing[i]):
            missing = [j for j in range(m) if j != i and (key_rcs[i], key_rcs[j]) not in self._cache]
            if missing:
                d = np.full(len(missing), np.inf)
                if coarse[crc[i]]:
                    ends = [crc[j] for j in missing if coarse[crc[j]] and comp[crc[j]] == comp[crc[i]]]
                    if ends:
                        # libtcod's Dijkstra (whole-number weights p/q of sqrt(2)), nearest end first
                        pf = unit_pathfinder(open_cells, diag, card, len(set(ends)))
                        pf.add_root(crc[i])
                        si, sj = crc[i]
                        for e in sorted(set(ends), key=lambda e: (e[0] - si) ** 2 + (e[1] - sj) ** 2):
                            pf.resolve(e)
                        dist = pf.distance
                        unreached = np.iinfo(dist.dtype).max
                        d = np.array([float(dist[crc[j]]) / card * res * f
                                      if coarse[crc[j]] and dist[crc[j]] != unreached else np.inf for j in missing])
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
            r = spin(robot, rec, self.cfg.loop.scan_turns, math.radians(self.cfg.loop.scan_step_deg), stop)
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
                rec.event({"event": "stop", "method": self.name, "reason": "no frontier cluster with a viewpoint left"})
                return "complete"
            target = tp.clusters[tp.order[0]]
            assert target.viewpoint is not None
            self._record(rec, pose, tp, why)
            tcells = {(int(a), int(b)) for a, b in target.cells}
            state: dict[str, Any] = {"next": robot.now() + self.p.replan_period_s, "replan": False, "stop": None}

            def monitor(state: dict[str, Any] = state, target: Cluster = target, shape: tuple[int, ...] = grid.data.shape) -> bool:
                s = stop()
                if s is not None:
                    state["stop"] = s
                    return True
                if robot.now() >= state["next"]:
                    state["next"] = robot.now() + self.p.replan_period_s
                    g = robot.occupancy()
                    fc = frontier_cells_free_side(g, 4)
                    still = fc[target.cells[:, 0], target.cells[:, 1]].mean() if g.data.shape == shape else 0.0
                    vr, vc = target.view_rc if target.view_rc else (0, 0)
                    vp_blocked = g.data.shape == shape and g.data[vr, vc] == 100
                    if still <= 1.0 - self.p.replan_fraction or vp_blocked:
                        state["replan"] = True
                        return True
                return False

            vx, vy = target.viewpoint
            result = robot.navigate(vx, vy, target.yaw, monitor)
            if state["stop"] is not None:
                return str(state["stop"])
            if state["replan"]:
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
                rec.blacklist.append(target.viewpoint)
                rec.event({"event": "blacklist", "method": self.name, "point": list(target.viewpoint), "reason": f"failed:{result.reason}"})
                why = "after_failure"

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
        rec.decision(
            {
                "method": self.name,
                "selector": self.name,
                "pose": [pose.x, pose.y, pose.yaw],
                "candidates": [
                    {"index": int(k), "cluster_mean": list(tp.clusters[k].mean_xy), "viewpoint": list(tp.clusters[k].viewpoint or ()),
                     "yaw": tp.clusters[k].yaw, "visible": tp.clusters[k].visible, "cells": len(tp.clusters[k].cells)}
                    for k in tp.order[:10]
                ],
                "n_clusters": len(tp.clusters),
                "tour": [int(k) for k in tp.order],
                "tour_cost_s": tp.cost_s,
                "choice": int(tp.order[0]),
                "goal": list(first.viewpoint or ()),
                "reason": why,
            }
        )


def make_method(cfg: Config, rng: np.random.Generator, out_dir: Path | None = None) -> Tour:
    return Tour(cfg, rng, out_dir)


__all__ = ["Tour", "solve_open_tour", "frontier_clusters", "split_cluster", "sample_viewpoints", "robot_cell"]
