"""The simulated robot behind ROS, without ROS: what ``vlmexplore ros-sim`` (ROS 1) and
``vlmexplore ros2-sim`` (ROS 2) share.

:class:`SimCore` owns a ``SimRobot`` and steps it by ``step_s`` simulated seconds at ``speedup``
x wall time (:meth:`SimCore.spin`, calling the node's ``publish`` after each step). It drives the
robot from the last ``cmd_vel`` command (held for ``cmd_timeout_s``) or, while a navigation goal
runs, from our Navigator (the move_base / Nav2 stand-in, :meth:`SimCore.navigate`, called from the
node's action thread). It says when a map or a camera image is due and writes
``sim_result.json`` (privileged coverage, true distance, goal counts) and ``trajectory.csv`` (true
pose) to the output folder every 2 s and at the end. Time is simulated throughout: the robot's
limits are the simulator's own, never scaled.
"""

from __future__ import annotations

import json
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from vlmexplore.core.config import Config, make_config
from vlmexplore.core.errors import UserError
from vlmexplore.core.grid import OccupancyGrid
from vlmexplore.core.ports import NavResult, Pose
from vlmexplore.util.atomic import atomic_write

GOAL_MODES = ("navigate", "reject", "abort")

# The parameters both simulator nodes take (the ROS 1 node adds move_base_action, the ROS 2 node
# navigate_action and goal_topic).
SIM_DEFAULTS: dict[str, Any] = {
    "world": "tb3_sandbox",
    "speedup": 1.0,
    "step_s": 0.05,
    "publish_clock": True,
    "map_topic": "/map",
    "odom_topic": "/odom",
    "camera_topic": "/camera/rgb/image_raw",
    "cmd_vel_topic": "/cmd_vel",
    "global_frame": "map",
    "odom_frame": "odom",
    "base_frame": "base_link",
    "camera_frame": "camera_link",
    "map_period_s": 0.5,
    "map_heartbeat_s": 1.0,
    "camera_hz": 1.0,
    "cmd_timeout_s": 0.5,
    "goal_mode": "navigate",
}


@dataclass
class SimOptions:
    """What a simulator node runs, from its command line (the rest are node parameters)."""

    preset: str = "default"
    config_file: str | None = None
    overrides: list[str] = field(default_factory=list)
    seed: int = 0
    random_start: bool = False
    start: str | None = None  # "X,Y[,YAW]"
    out: str | None = None
    node_name: str = "vlmexplore_sim"

    def config(self) -> Config:
        return make_config(self.preset, self.config_file, list(self.overrides))

    def out_dir(self) -> Path | None:
        return Path(self.out) if self.out else None


def check_sim_params(params: dict[str, Any]) -> None:
    if params["goal_mode"] not in GOAL_MODES:
        raise UserError(f"goal_mode must be one of {', '.join(GOAL_MODES)}, got {params['goal_mode']!r}")
    for k in ("speedup", "step_s"):
        if not params[k] > 0:
            raise UserError(f"{k} must be positive, got {params[k]}")


def load_sim_world(name: str, cfg: Config, seed: int, random_start: bool, start: str | None) -> tuple[Any, Pose]:
    """The world (resampled to the simulator's cell) and the start pose: ``start`` ("X,Y[,YAW]"),
    else the seed's with ``random_start``, else the world's own."""
    from vlmexplore.worlds.catalogue import load_world
    from vlmexplore.worlds.resample import resample
    from vlmexplore.worlds.start import parse_start, resolve_start

    world = resample(load_world(name, seed=seed if random_start else None), cfg.sim.grid_cell_m)
    pose = resolve_start(world, parse_start(start) if start else None, cfg.sim.robot_radius_m)
    return world, Pose(*pose)


class _NavBase:
    """The running simulation as a MobileBase for the Navigator (called from the action thread):
    ``drive`` hands a command to the physics thread and blocks until it has been executed."""

    def __init__(self, sim: SimCore) -> None:
        self.sim = sim

    def pose(self) -> Pose:
        with self.sim.lock:
            return self.sim.robot.pose()

    def occupancy(self) -> OccupancyGrid:
        with self.sim.lock:
            return self.sim.robot.occupancy()

    def map_version(self) -> int:
        with self.sim.lock:
            return int(self.sim.robot.map_version())

    def now(self) -> float:
        with self.sim.lock:
            return float(self.sim.robot.now())

    def odometer(self) -> float:
        with self.sim.lock:
            return float(self.sim.robot.odometer())

    def drive(self, v: float, w: float, duration: float) -> bool:
        sim = self.sim
        if not (math.isfinite(duration) and duration > 0):
            return True
        with sim.cond:
            sim.nav_cmd = [float(v), float(w), float(duration), False]
            sim.cond.notify_all()
            deadline = time.monotonic() + 5.0 + duration / max(sim.speedup, 1e-3)
            while sim.nav_cmd is not None and sim.nav_cmd[2] > 1e-9:
                if sim.is_shutdown() or time.monotonic() > deadline:
                    sim.nav_cmd = None
                    return True
                sim.cond.wait(0.05)
            collided = bool(sim.nav_cmd[3]) if sim.nav_cmd is not None else False
            sim.nav_cmd = None
        return not collided


class SimCore:
    def __init__(self, world: Any, cfg: Config, start: Pose, seed: int, params: dict[str, Any],
                 out_dir: Path | None, is_shutdown: Callable[[], bool]) -> None:
        from vlmexplore.sim.robot import SimRobot

        self.world = world
        self.cfg = cfg
        self.p = params
        self.out_dir = out_dir
        self.is_shutdown = is_shutdown
        self.robot = SimRobot(world, cfg, np.random.default_rng([seed, 1]), start)
        self.start = start
        self.lock = threading.RLock()
        self.cond = threading.Condition(self.lock)
        self.speedup = float(params["speedup"])
        self.step_s = float(params["step_s"])
        self.nav_cmd: list[Any] | None = None  # [v, w, remaining_s, collided]
        self.nav_active = False
        self.cmd_vel: tuple[float, float, float] | None = None  # v, w, sim time received
        self._moved = False
        self._map_version_sent = -1
        self._map_sent_t = -1e9
        self._camera_t = -1e9
        self.goals = {"received": 0, "succeeded": 0, "aborted": 0, "preempted": 0, "rejected": 0}
        self._last_write = 0.0
        self._nav_base = _NavBase(self)

    def set_cmd_vel(self, v: float, w: float) -> None:
        with self.lock:
            self.cmd_vel = (float(v), float(w), self.robot.now())

    def navigate(self, x: float, y: float, yaw: float | None, cancelled: Callable[[], bool]) -> NavResult:
        """Drive to (x, y[, yaw]) with our Navigator until it ends or ``cancelled()``."""
        from vlmexplore.nav.navigator import Navigator

        sc = self.cfg.sim
        nav = Navigator(base=self._nav_base, cfg=self.cfg.nav, robot_radius_m=sc.robot_radius_m,
                        max_speed_mps=sc.max_speed_mps, max_yaw_rate_rps=sc.max_yaw_rate_rps,
                        control_dt_s=sc.control_dt_s)
        self.nav_active = True
        try:
            res = nav.go(float(x), float(y), yaw, lambda: cancelled() or self.is_shutdown())
        finally:
            self.nav_active = False
            with self.cond:
                self.nav_cmd = None
        self.goals["succeeded" if res.success else "preempted" if res.reason == "cancelled" else "aborted"] += 1
        return res

    # ------------------------------------------------------------------ physics
    def step(self) -> None:
        """Advance the simulation by one step (under the lock)."""
        r = self.robot
        dt = self.step_s
        cmd = self.nav_cmd
        if self.nav_active and (cmd is None or cmd[2] <= 1e-9):
            # The navigator is computing its next command: give it a moment before idling a step.
            self.cond.wait(min(0.8 * dt / max(self.speedup, 1e-3), 0.02))
            cmd = self.nav_cmd
        if cmd is not None and cmd[2] > 1e-9:
            d = min(dt, cmd[2])
            if not r.drive(cmd[0], cmd[1], d):
                cmd[3] = True
            cmd[2] -= d
            if d < dt:
                r.wait(dt - d)
            self._moved = True
            self.cond.notify_all()
            return
        cv = self.cmd_vel
        if (cv is not None and not self.nav_active and r.now() - cv[2] <= self.p["cmd_timeout_s"]
                and (cv[0] != 0.0 or cv[1] != 0.0)):
            r.drive(cv[0], cv[1], dt)
            self._moved = True
            return
        if self._moved:  # the sensors keep sensing when the robot stops
            r.sense()
            self._moved = False
        r.wait(dt)

    def state(self) -> tuple[float, Pose, tuple[float, float, float] | None]:
        """(sim time, true pose, last cmd_vel) for the node's clock, TF and odometry."""
        with self.lock:
            return self.robot.now(), self.robot.pose(), self.cmd_vel

    def map_due(self, force: bool = False) -> tuple[float, OccupancyGrid] | None:
        """(sim time, the robot's map) when a map is due: on change at most every map_period_s, and
        every map_heartbeat_s; marks it sent."""
        p = self.p
        with self.lock:
            t = self.robot.now()
            version = self.robot.map_version()
            changed = version != self._map_version_sent
            due = (changed and t - self._map_sent_t >= p["map_period_s"]) or t - self._map_sent_t >= p["map_heartbeat_s"]
            if not (due or force):
                return None
            self._map_version_sent = version
            self._map_sent_t = t
            return t, self.robot.occupancy()

    def image_due(self) -> tuple[float, np.ndarray] | None:
        """(sim time, an RGB image from the robot's pose) when one is due at camera_hz."""
        p = self.p
        if p["camera_hz"] <= 0:
            return None
        with self.lock:
            t = self.robot.now()
            if t - self._camera_t < 1.0 / p["camera_hz"]:
                return None
            pose = self.robot.pose()
            img = self.robot.render(pose.x, pose.y, pose.yaw)
        self._camera_t = t
        return t, np.ascontiguousarray(img, dtype=np.uint8)

    def write_outputs(self) -> None:
        if self.out_dir is None:
            return
        with self.lock:
            r = self.robot
            result = {
                "world": self.p["world"], "coverage": float(r.coverage()), "distance_m": float(r.odometer()),
                "sim_time_s": float(r.now()), "pose": [r.pose().x, r.pose().y, r.pose().yaw],
                "start": [self.start.x, self.start.y, self.start.yaw], "collisions": int(r.collisions),
                "goals": dict(self.goals), "speedup": self.speedup, "step_s": self.step_s,
            }
            rows = r.trajectory_rows()
        atomic_write(self.out_dir / "sim_result.json", json.dumps(result, indent=1))
        lines = ["t,x,y,yaw"] + [f"{a:.4f},{b:.4f},{c:.4f},{d:.4f}" for a, b, c, d in rows]
        atomic_write(self.out_dir / "trajectory.csv", "\n".join(lines) + "\n")

    def spin(self, publish: Callable[[bool], None], info: Callable[[str], None]) -> None:
        """Step at ``speedup`` x wall time until shutdown, calling ``publish(first)`` after each step."""
        period = self.step_s / max(self.speedup, 1e-6)
        next_wall = time.perf_counter()
        info(f"{self.p['world']} at {self.speedup:g}x real time, step {self.step_s:g} s, goal mode "
             f"{self.p['goal_mode']}, start ({self.start.x:.2f}, {self.start.y:.2f})")
        first = True
        try:
            while not self.is_shutdown():
                with self.lock:
                    self.step()
                publish(first)
                first = False
                now = time.perf_counter()
                if now - self._last_write > 2.0:
                    self._last_write = now
                    self.write_outputs()
                next_wall += period
                delay = next_wall - time.perf_counter()
                if delay > 0:
                    time.sleep(delay)
                elif delay < -0.5:  # fell behind: run slower than asked rather than in bursts
                    next_wall = time.perf_counter()
        finally:
            self.write_outputs()


class SimNodeBase:
    """What both simulator nodes' plumbing shares: the core, its parameters, the stamp offset
    (ROS time 0 means "no clock yet": the clock starts at 1 s), and one publishing round."""

    t_offset = 1.0

    def __init__(self, core: SimCore) -> None:
        self.core = core
        self.p = core.p

    def publish(self, first: bool) -> None:
        """After each step: clock, TF and odometry; the map when due (always the first time); an
        image when due and someone subscribes."""
        self.publish_state()
        self.publish_map(first)
        if self.camera_subscribers() > 0:
            self.publish_image()

    def publish_state(self) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def publish_map(self, force: bool = False) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def publish_image(self) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def camera_subscribers(self) -> int:  # pragma: no cover - abstract
        raise NotImplementedError
