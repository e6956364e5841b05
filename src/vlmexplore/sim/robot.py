"""The simulated robot: the simulator's implementation of ``ports.Robot`` and ``ports.MobileBase``.

Time is simulated: a drive of ``duration`` seconds advances the clock by ``duration`` (also when
a collision stopped the motion early: the robot pushes against the obstacle until the command
ends, so time always moves on), a turn by ``angle / max_yaw_rate_rps``, ``wait`` by its argument.
A *sensing step* (depth scan -> mapper update -> coverage update) runs at construction, then
every ``sense_every_m`` metres driven and every ``sense_every_rad`` radians turned, and at the end
of every in-place turn.
"""

from __future__ import annotations

import copy
import math
from typing import TYPE_CHECKING

import numpy as np

from vlmexplore.core.config import Config
from vlmexplore.core.grid import OccupancyGrid
from vlmexplore.core.ports import NavMonitor, NavResult, Pose
from vlmexplore.nav.navigator import Navigator, bumps_of
from vlmexplore.sim.coverage import CoverageTracker
from vlmexplore.sim.depth import DepthScanner, Scan
from vlmexplore.sim.geometry import Geometry
from vlmexplore.sim.kinematics import Kinematics
from vlmexplore.sim.mapper import OccupancyMapper
from vlmexplore.sim.raycast import PaddedGrid
from vlmexplore.util.angles import wrap_angle
from vlmexplore.worlds.world import World

if TYPE_CHECKING:
    from vlmexplore.sim.render import Renderer


class SimRobot:
    """A disc robot with a forward depth camera, an RGB camera, a mapper and privileged coverage."""

    def __init__(self, world: World, cfg: Config, rng: np.random.Generator, start: Pose) -> None:
        self.world = world
        self.cfg = cfg
        self.rng = rng
        sc = cfg.sim
        self.geom = Geometry.build(world, sc.robot_radius_m)
        self.geom.check_start(start.x, start.y)
        self.radius_m = float(sc.robot_radius_m)
        self.kin = Kinematics(self.geom, sc.max_speed_mps, sc.max_yaw_rate_rps,
                              max_step_m=min(sc.trajectory_log_every_m, sc.sense_every_m),
                              max_step_rad=min(math.radians(5.0), sc.sense_every_rad))
        depth_reach = sc.depth_range_m / math.cos(math.radians(sc.camera_hfov_deg) / 2.0)
        pad = int(math.ceil(max(depth_reach, sc.coverage_radius_m) / world.resolution * math.sqrt(2.0))) + 8
        self._padded = PaddedGrid(self.geom.blocked, pad)
        self.depth = DepthScanner(self.geom, sc, self._padded)
        self.mapper = OccupancyMapper(world.cells.shape, world.resolution, world.origin, sc, self._padded)
        self._navigable = self.geom.navigable(start.x, start.y)
        self.coverage_tracker = CoverageTracker(self._padded, world.resolution, world.origin, self._navigable,
                                                sc.coverage_radius_m, sc.coverage_fov_deg)
        self._renderer: Renderer | None = None
        self._pose = Pose(float(start.x), float(start.y), wrap_angle(float(start.yaw)))
        self._t = 0.0
        self._odo = 0.0
        self._since_sense_m = 0.0
        self._since_sense_rad = 0.0
        self.sensing_steps = 0
        self._traj: list[tuple[float, float, float, float]] = []
        self._last_row_odo = 0.0
        self._cov_log: list[tuple[float, float]] = []
        self._next_cov_log = float(sc.coverage_log_every_m)
        self.last_scan: Scan | None = None
        self.collisions = 0
        self.sense()
        self._cov_log.append((0.0, self.coverage()))

    # ------------------------------------------------------------------ Robot / MobileBase ports
    def pose(self) -> Pose:
        return self._pose

    def occupancy(self) -> OccupancyGrid:
        """The mapper's grid: a read-only snapshot, copied only when the map changed (``.copy()`` it to edit)."""
        return self.mapper.grid()

    def map_version(self) -> int:
        return self.mapper.version

    def now(self) -> float:
        return self._t

    def odometer(self) -> float:
        return self._odo

    def wait(self, seconds: float) -> None:
        if math.isfinite(seconds) and seconds > 0:
            self._t += float(seconds)

    def rotate(self, angle_rad: float) -> None:
        angle_rad = float(angle_rad)
        if not math.isfinite(angle_rad) or abs(angle_rad) < 1e-9:
            return
        w = math.copysign(self.kin.max_w, angle_rad)
        self._move(0.0, w, abs(angle_rad) / self.kin.max_w)
        if self._since_sense_rad > 1e-9:
            self.sense()
        self._row(force=True)

    def drive(self, v: float, w: float, duration: float) -> bool:
        v, w, duration = float(v), float(w), float(duration)
        if not (math.isfinite(duration) and duration > 0):
            return True
        return not self._move(v, w, duration)

    def capture_rgb(self, yaw: float) -> np.ndarray:
        self.rotate(wrap_angle(yaw - self._pose.yaw))
        return self.render(self._pose.x, self._pose.y, self._pose.yaw)

    def navigate(self, x: float, y: float, yaw: float | None = None,
                 monitor: NavMonitor | None = None) -> NavResult:
        sc = self.cfg.sim
        nav = Navigator(base=self, cfg=self.cfg.nav, robot_radius_m=sc.robot_radius_m, max_speed_mps=sc.max_speed_mps,
                        max_yaw_rate_rps=sc.max_yaw_rate_rps, control_dt_s=sc.control_dt_s)
        result: NavResult = nav.go(x, y, yaw, monitor)
        return result

    def fork(self) -> SimRobot:
        """An independent copy of the whole robot (pose, map, coverage, clock, logs, random state,
        bumper layer) for privileged look-ahead (the ``rollout`` selector). The ground truth, the
        geometry and the renderer are shared: they never change."""
        new = copy.copy(self)
        new.mapper = self.mapper.fork()
        new.coverage_tracker = self.coverage_tracker.fork()
        new.rng = copy.deepcopy(self.rng)
        new._traj = list(self._traj)
        new._cov_log = list(self._cov_log)
        bumps_of(new).extend(bumps_of(self))
        return new

    # ------------------------------------------------------------------ sensing and rendering
    def sense(self) -> None:
        """One sensing step at the current pose: depth scan, mapper update, coverage update."""
        p = self._pose
        scan = self.depth.cast(p.x, p.y, p.yaw, self.rng)
        self.mapper.update(scan)
        self.coverage_tracker.update(p.x, p.y, p.yaw)
        self.last_scan = scan
        self.sensing_steps += 1
        self._since_sense_m = 0.0
        self._since_sense_rad = 0.0
        self._row(force=True)

    def render(self, x: float, y: float, yaw: float) -> np.ndarray:
        """RGB view from any pose (the robot does not move)."""
        if self._renderer is None:
            # imported on the first view: the renderer needs SciPy, which an episode without a
            # camera (no VLM) never loads (a few hundred ms of every explore's start-up)
            from vlmexplore.sim.render import Renderer

            self._renderer = Renderer(self.geom, self.cfg.sim)
        return self._renderer.render(x, y, yaw)

    # ------------------------------------------------------------------ records
    def coverage(self) -> float:
        return self.coverage_tracker.coverage

    def trajectory_rows(self) -> list[tuple[float, float, float, float]]:
        """(t, x, y, yaw) of the true pose: the first pose, every sensing step, every turn end, at
        least one row per ``trajectory_log_every_m`` driven, and the current pose last."""
        rows = list(self._traj)
        p = self._pose
        cur = (self._t, p.x, p.y, p.yaw)
        if not rows or rows[-1][1:] != cur[1:]:
            rows.append(cur)
        return rows

    def coverage_log(self) -> list[tuple[float, float]]:
        """(distance_m, coverage): the start, one row per ``coverage_log_every_m``, and the final state."""
        rows = list(self._cov_log)
        cur = (self._odo, self.coverage())
        if rows[-1] != cur:
            rows.append(cur)
        return rows

    def revealed_mask(self) -> np.ndarray:
        return self.coverage_tracker.revealed_mask()

    def navigable_mask(self) -> np.ndarray:
        return self._navigable.copy()

    # ------------------------------------------------------------------ internals
    def _row(self, force: bool = False, next_step_m: float = 0.0) -> None:
        """Log the pose when forced, or when the next sample would leave a gap over the spacing."""
        p = self._pose
        if self._traj:
            last = self._traj[-1]
            if last[1] == p.x and last[2] == p.y and last[3] == p.yaw:
                return
        gap = self._odo - self._last_row_odo
        if force or gap + next_step_m > self.cfg.sim.trajectory_log_every_m + 1e-9:
            self._traj.append((self._t, p.x, p.y, p.yaw))
            self._last_row_odo = self._odo

    def _move(self, v: float, w: float, duration: float) -> bool:
        """Integrate a command; returns True when a collision stopped it."""
        t0 = self._t
        sc = self.cfg.sim
        prev = [self._pose.x, self._pose.y, self._pose.yaw]

        def on_sample(t: float, pose: Pose) -> None:
            x, y, yaw = pose.x, pose.y, pose.yaw
            d = math.hypot(x - prev[0], y - prev[1])
            dth = abs(wrap_angle(yaw - prev[2]))
            if self._odo + d - self._last_row_odo > sc.trajectory_log_every_m + 1e-9:
                self._row(force=True)  # log the pose before this step so no gap exceeds the spacing
            prev[0], prev[1], prev[2] = x, y, yaw
            self._pose = pose
            self._t = t0 + t
            self._odo += d
            self._since_sense_m += d
            self._since_sense_rad += dth
            while self._odo >= self._next_cov_log - 1e-9:
                self._next_cov_log += sc.coverage_log_every_m
                self._cov_log.append((self._odo, self.coverage()))
            if self._since_sense_m >= sc.sense_every_m - 1e-9 or self._since_sense_rad >= sc.sense_every_rad - 1e-9:
                self.sense()
            else:
                self._row(next_step_m=d)

        _, collided = self.kin.integrate(self._pose, v, w, duration, on_sample)
        self._t = t0 + duration
        if collided:
            self.collisions += 1
        return collided
