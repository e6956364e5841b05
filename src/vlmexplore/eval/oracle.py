"""The oracle: a short coverage tour planned with the whole map known. A reference, not an explorer.

Given a :class:`~vlmexplore.worlds.world.World` and a start pose it:
1. samples candidate viewpoints on the navigable cells (those the simulated robot can reach from
   the start, the same cells coverage is measured over) on a square lattice of ``spacing_m``;
2. computes what each reveals under the paper's rule (5 m, 360 degrees, line of sight; the
   simulator's own disc walks from :mod:`vlmexplore.sim.raycast`, as its coverage tracker);
3. picks viewpoints by greedy set cover (lazy evaluation) until ``target`` of the navigable cells
   is covered, the start always included (the robot sees from there anyway);
4. orders them by an open TSP from the start over shortest-path distances (elkai / LKH, the
   depot trick of :func:`vlmexplore.nav.tsp.solve_open_tour`), and joins them by shortest paths;
5. replays the joined path through the simulator's coverage tracker (everything seen on the way
   counts, as for an explorer) and reports the distance at which ``target`` was first reached.

How close to optimal it is: greedy set cover is within a factor ln(n) + 1 of the fewest viewpoints,
LKH is near-optimal for the order of the chosen viewpoints, but a different choice of viewpoints
(or seeing on the way) could give a shorter tour. So it is a *reference*: short, achievable with
the robot's own geometry, but not a lower bound. :class:`OracleResult` carries two numbers that
bracket the ordering: ``mst_m`` (the minimum spanning tree of the chosen viewpoints: no path that
visits them all is shorter) and ``lower_bound_m``, an approximate bound on *any* tour (the
``target`` quantile of the shortest-path distance from the start to the navigable cells, minus the
5 m view radius: to see that many cells one must come within 5 m of one that far away).
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.sparse.csgraph import minimum_spanning_tree
from skimage.graph import MCP_Geometric

from vlmexplore.core.errors import UserError
from vlmexplore.nav.tsp import solve_open_tour
from vlmexplore.worlds.render import world_image
from vlmexplore.worlds.world import World


@dataclass
class OracleResult:
    world: str
    start: tuple[float, float, float]
    target: float
    distance_m: float  # path length until the target coverage is first reached
    full_tour_m: float  # length of the whole joined tour
    n_viewpoints: int
    coverage: float  # coverage reached along the full tour (the simulator's rule)
    coverage_viewpoints: float  # coverage of the chosen viewpoints alone (sampled cells)
    mst_m: float
    lower_bound_m: float
    n_candidates: int
    viewpoints: list[tuple[float, float]] = field(default_factory=list)  # in tour order, start first
    path: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))  # (N, 2) world xy

    def to_dict(self) -> dict[str, Any]:
        return {
            "world": self.world,
            "start": [round(v, 4) for v in self.start],
            "target": self.target,
            "distance_m": round(self.distance_m, 3),
            "full_tour_m": round(self.full_tour_m, 3),
            "n_viewpoints": self.n_viewpoints,
            "coverage": round(self.coverage, 5),
            "coverage_viewpoints": round(self.coverage_viewpoints, 5),
            "mst_m": round(self.mst_m, 3),
            "lower_bound_m": round(self.lower_bound_m, 3),
            "n_candidates": self.n_candidates,
            "viewpoints": [[round(x, 3), round(y, 3)] for x, y in self.viewpoints],
        }


class OracleError(UserError):
    pass


def _visible_sets(
    world: World, cand_rc: np.ndarray, radius_m: float, fov_pad: int, sample: np.ndarray
) -> list[np.ndarray]:
    """For each candidate cell, the ids (into ``sample``'s True cells) of sampled cells it reveals."""
    from vlmexplore.sim.raycast import PaddedGrid, disc_table, first_blocked

    res = world.resolution
    pad = int(math.ceil(radius_m / res)) + fov_pad
    padded = PaddedGrid(np.asarray(world.cells != 0), pad)
    table = disc_table(radius_m / res)
    off = padded.flat_offsets(table.dr, table.dc)
    rows_all = np.arange(off.shape[0])
    cols = np.arange(off.shape[1])
    id_map = np.full(padded.hp * padded.wp, -1, dtype=np.int32)
    sr, sc = np.nonzero(sample)
    id_map[(sr + pad) * padded.wp + (sc + pad)] = np.arange(sr.size, dtype=np.int32)
    out = []
    for r, c in cand_rc:
        base = padded.flat(int(r), int(c))
        first = first_blocked(padded.blocked, off, rows_all, base)
        first = np.where(first < 0, off.shape[1] - 1, first)
        m = int(first.max()) + 1
        idx = off[:, :m] + np.int32(base)
        cells = idx[cols[:m] <= first[:, None]]
        ids = id_map[cells]
        out.append(np.unique(ids[ids >= 0]))
    return out


def greedy_set_cover(sets: list[np.ndarray], n_elements: int, need: int, forced: list[int] | None = None) -> tuple[list[int], int]:
    """Lazy greedy set cover: pick sets by most new elements until ``need`` are covered.

    Returns (chosen set indices in pick order, elements covered)."""
    covered = np.zeros(n_elements, dtype=bool)
    chosen: list[int] = []
    n_cov = 0
    for f in forced or []:
        chosen.append(f)
        new = sets[f][~covered[sets[f]]]
        covered[new] = True
        n_cov += int(new.size)
    heap = [(-int(s.size), i) for i, s in enumerate(sets) if i not in set(chosen) and s.size]
    heapq.heapify(heap)
    while n_cov < need and heap:
        neg, i = heapq.heappop(heap)
        gain = int(np.count_nonzero(~covered[sets[i]]))
        if gain == 0:
            continue
        if heap and gain < -heap[0][0]:
            heapq.heappush(heap, (-gain, i))  # stale: re-queue with its true gain
            continue
        chosen.append(i)
        covered[sets[i]] = True
        n_cov += gain
    return chosen, n_cov


def _field(costs: np.ndarray, src: tuple[int, int]) -> tuple[MCP_Geometric, np.ndarray]:
    mcp = MCP_Geometric(costs, fully_connected=True)
    dist, _ = mcp.find_costs([src])
    return mcp, np.asarray(dist, dtype=float)


def plan_oracle(
    world: World,
    start: tuple[float, float, float],
    *,
    robot_radius_m: float = 0.18,
    radius_m: float = 5.0,
    target: float = 0.99,
    spacing_m: float = 0.75,
    sample_m: float = 0.1,
    solver: str = "elkai",
    label: str | None = None,
) -> OracleResult:
    """Plan the oracle tour (see the module docstring). ``label`` names the world in the result
    (``world_label`` of what the user typed, as bench and report name it; default ``world.name``)."""
    from vlmexplore.sim.coverage import CoverageTracker
    from vlmexplore.sim.geometry import Geometry
    from vlmexplore.sim.raycast import PaddedGrid

    if not (0.0 < target <= 1.0):
        raise OracleError(f"coverage target must be in (0, 1], got {target}")
    if not (spacing_m > 0 and math.isfinite(spacing_m)):
        raise OracleError(f"viewpoint spacing must be a positive number of metres, got {spacing_m}")
    res = world.resolution
    geom = Geometry.build(world, robot_radius_m)
    geom.check_start(start[0], start[1])
    nav = geom.navigable(start[0], start[1])
    total = int(nav.sum())
    if total == 0:
        raise OracleError(f"{world.name}: no navigable cell around the start")
    sr, sc = geom.cell_of(start[0], start[1])
    # sampled target cells (a sub-lattice of the navigable cells, for the set cover)
    stride = max(1, int(round(sample_m / res)))
    sample = np.zeros_like(nav)
    sample[::stride, ::stride] = nav[::stride, ::stride]
    n_el = int(sample.sum())
    # candidates on a lattice of spacing_m, plus the start
    step = max(1, int(round(spacing_m / res)))
    lat = np.zeros_like(nav)
    lat[step // 2 :: step, step // 2 :: step] = True
    cand = np.argwhere(nav & lat)
    cand = np.vstack([[sr, sc], cand]) if len(cand) else np.array([[sr, sc]])
    sets = _visible_sets(world, cand, radius_m, 4, sample)
    need = int(math.ceil(target * n_el - 1e-9))
    chosen, n_cov = greedy_set_cover(sets, n_el, need, forced=[0])
    pts = cand[chosen]
    # pairwise shortest paths over navigable cells (8-connected)
    costs = np.where(nav, 1.0, np.inf)
    k = len(pts)
    D = np.zeros((k, k))
    for i in range(k):
        _, dist = _field(costs, (int(pts[i, 0]), int(pts[i, 1])))
        D[i] = dist[pts[:, 0], pts[:, 1]] * res
    D = np.minimum(D, D.T)
    order = solve_open_tour(D, solver=solver) if k > 1 else [0]
    # join by shortest paths
    path_cells: list[np.ndarray] = [pts[order[0]][None, :].astype(float)]
    for a, b in zip(order[:-1], order[1:], strict=False):
        mcp, _ = _field(costs, (int(pts[a, 0]), int(pts[a, 1])))
        tb = np.asarray(mcp.traceback((int(pts[b, 0]), int(pts[b, 1]))), dtype=float)
        path_cells.append(tb[1:])
    cells = np.vstack(path_cells)
    xy = np.empty_like(cells)
    xy[:, 0] = world.origin[0] + (cells[:, 1] + 0.5) * res
    xy[:, 1] = world.origin[1] + (cells[:, 0] + 0.5) * res
    xy[0] = (start[0], start[1])
    seg = np.hypot(np.diff(xy[:, 0]), np.diff(xy[:, 1]))
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    # replay through the simulator's coverage tracker
    pad = int(math.ceil(radius_m / res)) + 4
    tracker = CoverageTracker(PaddedGrid(np.asarray(world.cells != 0), pad), res, world.origin, nav, radius_m, 360.0)
    reached_at = math.nan
    need_cov = target - 1e-12
    for i in range(len(xy)):
        tracker.update(float(xy[i, 0]), float(xy[i, 1]), 0.0)
        if math.isnan(reached_at) and tracker.coverage >= need_cov:
            reached_at = float(cum[i])
    full = float(cum[-1])
    # bounds
    mst = float(minimum_spanning_tree(np.where(np.isfinite(D), D, 0.0)).sum()) if k > 1 else 0.0
    _, dstart = _field(costs, (sr, sc))
    geo = dstart[nav] * res
    geo = geo[np.isfinite(geo)]
    lb = max(0.0, float(np.quantile(geo, target)) - radius_m) if geo.size else 0.0
    vps = [(float(world.origin[0] + (pts[i, 1] + 0.5) * res), float(world.origin[1] + (pts[i, 0] + 0.5) * res)) for i in order]
    return OracleResult(
        world=label or world.name,
        start=(float(start[0]), float(start[1]), float(start[2])),
        target=float(target),
        distance_m=reached_at if math.isfinite(reached_at) else full,
        full_tour_m=full,
        n_viewpoints=k,
        coverage=float(tracker.coverage),
        coverage_viewpoints=n_cov / n_el if n_el else 0.0,
        mst_m=mst,
        lower_bound_m=lb,
        n_candidates=len(cand),
        viewpoints=vps,
        path=xy,
    )


def draw_oracle(world: World, result: OracleResult, scale: int = 2) -> np.ndarray:
    """RGB image (+y up) of the world with the oracle's tour (blue) and numbered viewpoints (red)."""
    import cv2

    img = np.ascontiguousarray(world_image(world, start=result.start, scale=scale))
    h = img.shape[0]

    def px(x: float, y: float) -> tuple[int, int]:
        cx = (x - world.origin[0]) / world.resolution * scale
        cy = (y - world.origin[1]) / world.resolution * scale
        return int(round(cx)), int(round(h - 1 - cy))

    pts = np.array([px(x, y) for x, y in result.path], dtype=np.int32)
    if len(pts) > 1:
        cv2.polylines(img, [pts.reshape(-1, 1, 2)], False, (40, 90, 230), max(1, scale), lineType=cv2.LINE_AA)
    for i, (x, y) in enumerate(result.viewpoints):
        p = px(x, y)
        cv2.circle(img, p, max(3, 2 * scale), (220, 30, 30), -1, lineType=cv2.LINE_AA)
        cv2.putText(img, str(i), (p[0] + 4, p[1] - 4), cv2.FONT_HERSHEY_SIMPLEX, 0.35 * scale, (0, 0, 0), 3, cv2.LINE_AA)
        cv2.putText(img, str(i), (p[0] + 4, p[1] - 4), cv2.FONT_HERSHEY_SIMPLEX, 0.35 * scale, (255, 255, 255), 1, cv2.LINE_AA)
    text = f"oracle: {result.distance_m:.1f} m to {100 * result.target:.0f}% coverage, {result.n_viewpoints} viewpoints"
    band = np.full((22, img.shape[1], 3), 255, np.uint8)
    cv2.putText(band, text, (6, 15), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
    img = np.vstack([img, band])
    return img
