"""Drive a MobileBase to a goal: global plan on the inflated map, a pure-pursuit follower within
the robot's limits, replanning when the map shows the path blocked, and failure with a reason.

Failure reasons (NavResult.reason): ``no_path`` (no plan on the current map), ``no_progress``
(moved less than ``progress_min_m`` in ``progress_window_s``: the paper's stuck check),
``timeout`` (``goal_timeout_s`` on one goal), ``blocked`` (repeated collisions), ``cancelled``
(the monitor asked). Success: ``reached``.
"""

from __future__ import annotations

import math
import weakref
from typing import Any

import cv2
import numpy as np

from vlmexplore.core.config import NavConfig
from vlmexplore.core.grid import OCCUPIED
from vlmexplore.core.ports import MobileBase, NavMonitor, NavReason, NavResult
from vlmexplore.nav.costmap import Costmap
from vlmexplore.nav.planner import Planner
from vlmexplore.util.angles import wrap_angle
from vlmexplore.util.jit import kernel

_CACHE: weakref.WeakKeyDictionary[Any, tuple[int, tuple[Any, ...], Planner]] = weakref.WeakKeyDictionary()
# A bumper layer: where the base reported a collision that its map did not explain, an obstacle
# cell is kept (per base, across goals) and added to the costmap, as move_base's bumper layer does.
_BUMPS: weakref.WeakKeyDictionary[Any, list[tuple[float, float]]] = weakref.WeakKeyDictionary()


def bumps_of(base: MobileBase) -> list[tuple[float, float]]:
    try:
        return _BUMPS.setdefault(base, [])
    except TypeError:  # not weak-referenceable: no persistent bumper layer
        return []


def planner_for(base: MobileBase, cfg: NavConfig, robot_radius_m: float) -> Planner:
    """A planner on the base's current map, rebuilt only when the map version changes."""
    bumps = bumps_of(base)
    key = (robot_radius_m, cfg.inflation_m, cfg.allow_unknown, cfg.cost_near_wall, cfg.inflation_cost, len(bumps))
    version = base.map_version()
    try:
        hit = _CACHE.get(base)
    except TypeError:  # not weak-referenceable
        hit = None
    if hit is not None and hit[0] == version and hit[1] == key:
        return hit[2]
    grid = base.occupancy()
    if bumps:
        grid = grid.copy()
        for bx, by in bumps:
            r, c = grid.world_to_cell(bx, by)
            if grid.in_bounds(r, c):
                grid.data[r, c] = 100
    cm = Costmap.for_nav(grid, robot_radius_m, cfg)
    planner = Planner(cm)
    try:
        _CACHE[base] = (version, key, planner)
    except TypeError:
        pass
    return planner


def path_blocked(grid: Any, path: list[tuple[float, float]], radius_m: float) -> bool:
    """True if an occupied cell of ``grid`` lies within the robot radius of a path waypoint.

    Works on the path's bounding box only (a distance transform of a small window), which is much
    cheaper than rebuilding the whole costmap at every map change.
    """
    if not path:
        return False
    res = grid.resolution
    pts = np.asarray(path, dtype=float)
    cols = np.floor((pts[:, 0] - grid.origin[0]) / res).astype(int)
    rows = np.floor((pts[:, 1] - grid.origin[1]) / res).astype(int)
    k = int(math.ceil(radius_m / res)) + 2
    r0, r1 = max(0, rows.min() - k), min(grid.height, rows.max() + k + 1)
    c0, c1 = max(0, cols.min() - k), min(grid.width, cols.max() + k + 1)
    if r0 >= r1 or c0 >= c1:
        return False
    win = grid.data[r0:r1, c0:c1]
    occ = win == OCCUPIED
    if not occ.any():
        return False
    clr = cv2.distanceTransform(np.where(occ, 0, 255).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    rr = np.clip(rows - r0, 0, r1 - r0 - 1)
    cc = np.clip(cols - c0, 0, c1 - c0 - 1)
    return bool((clr[rr, cc] * res - 0.7072 * res < radius_m - 1e-6).any())


def _segment_traversable(cm: Costmap, x0: float, y0: float, x1: float, y1: float) -> bool:
    """Whether the points every half cell along the segment (the end included) lie on comfortable
    cells (traversable and outside the inflated zone: a shortcut never goes nearer a wall than a
    plan would by choice)."""
    g = cm.grid
    ok = cm.comfortable if cm.comfortable is not None else cm.traversable
    n = max(1, int(math.hypot(x1 - x0, y1 - y0) / (0.5 * g.resolution)))
    kern = _segment_on.compiled()
    if kern is not None:
        return bool(kern(ok, float(g.origin[0]), float(g.origin[1]), float(g.resolution), x0, y0, x1, y1, n))
    k = np.arange(1, n + 1, dtype=np.float64)
    cols = np.floor((x0 + (x1 - x0) * k / n - g.origin[0]) / g.resolution)
    rows = np.floor((y0 + (y1 - y0) * k / n - g.origin[1]) / g.resolution)
    if rows.min() < 0 or cols.min() < 0 or rows.max() >= g.height or cols.max() >= g.width:
        return False
    return bool(ok[rows.astype(np.intp), cols.astype(np.intp)].all())


@kernel(warm=lambda: (np.ones((2, 2), bool), 0.0, 0.0, 0.05, 0.01, 0.01, 0.02, 0.02, 1))
def _segment_on(traversable: Any, ox: float, oy: float, res: float, x0: float, y0: float, x1: float, y1: float,
                n: int) -> bool:
    """:func:`_segment_traversable` one point at a time (same arithmetic)."""
    h, w = traversable.shape
    for i in range(1, n + 1):
        k = float(i)
        c = math.floor((x0 + (x1 - x0) * k / n - ox) / res)
        r = math.floor((y0 + (y1 - y0) * k / n - oy) / res)
        if r < 0 or c < 0 or r >= h or c >= w:
            return False
    for i in range(1, n + 1):
        k = float(i)
        c = math.floor((x0 + (x1 - x0) * k / n - ox) / res)
        r = math.floor((y0 + (y1 - y0) * k / n - oy) / res)
        if not traversable[r, c]:
            return False
    return True


def _waypoints_within(path: list[tuple[float, float]], idx: int, x: float, y: float, within_m: float) -> list[tuple[float, float]]:
    """The path's waypoints from ``idx`` on, up to the first one farther than ``within_m`` from (x, y)."""
    out = []
    for q in path[idx:]:
        if math.hypot(q[0] - x, q[1] - y) > within_m:
            break
        out.append(q)
    return out


def _uphill(cm: Costmap, x: float, y: float) -> float | None:
    """The heading of steepest growth of the map's clearance at (x, y) when the robot's centre
    stands on a cell the costmap forbids (None when it stands on a traversable cell, or no way up)."""
    g = cm.grid
    r, c = g.world_to_cell(x, y)
    if not (1 <= r < g.height - 1 and 1 <= c < g.width - 1) or cm.traversable[r, c]:
        return None
    clr = cm.clearance
    dy = float(clr[r + 1, c]) - float(clr[r - 1, c])
    dx = float(clr[r, c + 1]) - float(clr[r, c - 1])
    if dx == 0.0 and dy == 0.0:
        return None
    return math.atan2(dy, dx)


def _occupied_near(grid: Any, x: float, y: float, within_m: float) -> bool:
    r, c = grid.world_to_cell(x, y)
    k = max(1, int(math.ceil(within_m / grid.resolution)))
    win = grid.data[max(0, r - k):r + k + 1, max(0, c - k):c + k + 1]
    return bool((win == OCCUPIED).any())


MAX_BUMPS_PER_GOAL = 30
TIGHT_SPEED = 0.5  # share of the speed in the inflated margin
MAX_ESCAPE_STEPS = 60  # control steps per goal spent climbing out of forbidden cells (about 0.8 m)
NEAR_CHECK_M = 0.65  # beyond the lookahead, the stretch of path checked at every map change


class Navigator:
    def __init__(self, base: MobileBase, cfg: NavConfig, robot_radius_m: float, max_speed_mps: float = 0.28,
                 max_yaw_rate_rps: float = 0.6, control_dt_s: float = 0.1) -> None:
        self.base = base
        self.cfg = cfg
        self.radius = robot_radius_m
        self.vmax = max_speed_mps
        self.wmax = max_yaw_rate_rps
        self.dt = control_dt_s

    def _snap_goal(self, planner: Planner, x: float, y: float) -> tuple[int, int] | None:
        return planner.cm.nearest_traversable(x, y, max_m=max(self.cfg.goal_tolerance_m, self.cfg.goal_snap_m))

    def go(self, x: float, y: float, yaw: float | None = None, monitor: NavMonitor | None = None) -> NavResult:
        base, cfg = self.base, self.cfg
        t0, d0 = base.now(), base.odometer()

        def result(ok: bool, reason: NavReason) -> NavResult:
            return NavResult(ok, reason, float(base.odometer() - d0), float(base.now() - t0))

        planner = planner_for(base, cfg, self.radius)
        goal_cell = self._snap_goal(planner, x, y)
        if goal_cell is None:
            return result(False, "no_path")
        p = base.pose()
        path = planner.plan((p.x, p.y), goal_cell)
        if path is None:
            return result(False, "no_path")
        # Aim at the requested point when it is traversable, else at the centre of the snapped cell.
        gx, gy = (x, y) if planner.cm.is_traversable_xy(x, y) else planner.cm.grid.cell_to_world(*goal_cell)
        idx = 0
        version = near_version = base.map_version()
        next_check = base.now() + cfg.replan_period_s
        win_t, win_x, win_y = base.now(), p.x, p.y
        collisions = 0
        bumps_total = 0
        escapes = 0
        need_replan_after_escape = False
        replans = 0
        tol = cfg.goal_tolerance_m
        look = cfg.lookahead_m
        while True:
            if monitor is not None and monitor():
                return result(False, "cancelled")
            p = base.pose()
            now = base.now()
            if now - t0 > cfg.goal_timeout_s:
                return result(False, "timeout")
            if now - win_t >= cfg.progress_window_s:
                if math.hypot(p.x - win_x, p.y - win_y) < cfg.progress_min_m:
                    return result(False, "no_progress")
                win_t, win_x, win_y = now, p.x, p.y
            dgoal = math.hypot(gx - p.x, gy - p.y)
            if dgoal <= tol:
                break
            if escapes < MAX_ESCAPE_STEPS:
                away = _uphill(planner.cm, p.x, p.y)
                if away is not None:
                    # Where the map forbids the robot's centre (it drifted off a tight path, or
                    # the map grew around it): step up the map's clearance, away from the
                    # obstacles it knows, until it stands on a traversable cell again.
                    escapes += 1
                    need_replan_after_escape = True
                    err = wrap_angle(away - p.yaw)
                    if abs(err) > 0.1:
                        base.drive(0.0, max(-self.wmax, min(self.wmax, err / self.dt)), self.dt)
                    elif not base.drive(0.5 * self.vmax, 0.0, self.dt):
                        bumps_total += 1
                        if bumps_total > MAX_BUMPS_PER_GOAL:
                            return result(False, "blocked")
                    continue
            need_replan = collisions > 0 or need_replan_after_escape
            need_replan_after_escape = False
            v = base.map_version()
            if v != near_version:
                # a new map: the next metre of the path is checked at once (a sensor that turns
                # toward an obstacle sees it about half a metre ahead, under two seconds away)
                near_version = v
                ahead = _waypoints_within(path, idx, p.x, p.y, look + NEAR_CHECK_M)
                if ahead and path_blocked(base.occupancy(), ahead, self.radius):
                    next_check = now  # the full check, now
            if now >= next_check:
                next_check = now + cfg.replan_period_s
                v = base.map_version()
                if v != version and path_blocked(base.occupancy(), [*path[idx:], (gx, gy)], self.radius):
                    version = v
                    planner = planner_for(base, cfg, self.radius)
                    if not planner.cm.traversable[goal_cell]:
                        goal_cell = self._snap_goal(planner, x, y)
                        if goal_cell is None:
                            return result(False, "no_path")
                        gx, gy = planner.cm.grid.cell_to_world(*goal_cell)
                        need_replan = True
                    elif not all(planner.cm.is_traversable_xy(qx, qy) for qx, qy in path[idx:]):
                        need_replan = True
            if need_replan:
                replans += 1
                if replans > cfg.max_replans:
                    return result(False, "blocked")
                planner = planner_for(base, cfg, self.radius)
                new = planner.plan((p.x, p.y), goal_cell)
                if new is None:
                    return result(False, "no_path")
                path, idx = new, 0
            # Advance along the path: skip waypoints already close.
            n = len(path)
            while idx < n - 1 and math.hypot(path[idx][0] - p.x, path[idx][1] - p.y) < look * 0.5:
                idx += 1
            j = idx
            while j < n - 1 and math.hypot(path[j][0] - p.x, path[j][1] - p.y) < look:
                j += 1
            # No corner cutting: shorten the lookahead until the straight line to it stays on
            # traversable cells of the costmap.
            while j > idx and not _segment_traversable(planner.cm, p.x, p.y, path[j][0], path[j][1]):
                j -= 1
            tx, ty = path[j]
            # In the margin (a passage only the robot's own radius fits): no arcs, half speed, so
            # the body stays on the planned cells.
            # (a shortcut past idx was just checked: only the line to path[idx] itself is left)
            tight = j == idx and not _segment_traversable(planner.cm, p.x, p.y, tx, ty)
            err = wrap_angle(math.atan2(ty - p.y, tx - p.x) - p.yaw)
            if collisions >= 3:
                # Recovery: back off a little along the way we came, then try again.
                base.drive(-0.5 * self.vmax, 0.0, self.dt * 2)
                collisions = 1
                continue
            if abs(err) > (0.5 if collisions == 0 and not tight else 0.08):  # after a bump: face the target first
                v_cmd, w_cmd = 0.0, max(-self.wmax, min(self.wmax, err / self.dt))
            else:
                v_cmd = min(self.vmax * max(0.3, math.cos(err)) * (TIGHT_SPEED if tight else 1.0), dgoal / self.dt)
                w_cmd = max(-self.wmax, min(self.wmax, 1.5 * err / max(self.dt * 5, 1e-3)))
            moved_ok = base.drive(v_cmd, w_cmd, self.dt)
            if moved_ok:
                if v_cmd > 0:
                    collisions = 0
            else:
                collisions += 1
                bumps_total += 1
                if bumps_total > MAX_BUMPS_PER_GOAL:
                    return result(False, "blocked")
                if v_cmd > 0:
                    # Bumper: an obstacle lies just ahead of the motion. Keep it only when the map
                    # does not already show one there (a collision the map does not explain).
                    q = base.pose()
                    heading = q.yaw + w_cmd * self.dt * 0.5
                    reach = self.radius + 0.5 * planner.cm.grid.resolution
                    bx, by = q.x + reach * math.cos(heading), q.y + reach * math.sin(heading)
                    explained = _occupied_near(base.occupancy(), q.x, q.y, self.radius + 2 * planner.cm.grid.resolution)
                    if not explained:
                        bumps_of(base).append((bx, by))
        if yaw is not None:
            err = wrap_angle(yaw - base.pose().yaw)
            for _ in range(int(2 * math.pi / max(self.wmax * self.dt, 1e-3)) + 10):
                if abs(err) <= 1e-3:
                    break
                if monitor is not None and monitor():
                    return result(False, "cancelled")
                w = max(-self.wmax, min(self.wmax, err / self.dt))
                base.drive(0.0, w, min(self.dt, abs(err) / self.wmax) if abs(w) >= self.wmax else self.dt)
                err = wrap_angle(yaw - base.pose().yaw)
        return result(True, "reached")
