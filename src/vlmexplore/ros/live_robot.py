"""The Robot port of a live ROS robot, without the ROS client library: what the ROS 1 robot
(:mod:`vlmexplore.ros.robot`) and the ROS 2 robot (:mod:`vlmexplore.ros2.robot`) share.

A subclass supplies the message plumbing (the clock, TF, publishing a turn rate, sending,
polling and cancelling a navigation goal, subscribing the camera); this class holds the rest:

- the bounded waits for the clock, the map, a pose and the navigation server at ``connect()``,
  each failing with one line that names what is missing and the parameter to check;
- the map (thresholded to -1/0/100), with a wait after each motion for a map stamped after it;
- the pose from TF, with the odometry fallback; the pose sampler behind ``odometer()`` and the
  trajectory;
- ``rotate`` (closed loop on the measured yaw, the paper's rotate_deg), ``capture_rgb`` (turn,
  then the first image stamped after the turn), ``navigate`` (send, poll calling the monitor, the
  paper's stuck checks on ROS time, cancel; terminal states mapped to NavResult reasons), and the
  pause gate before each goal.

All waits are bounded in wall-clock time (a stopped simulator clock cannot hang the node); under
``use_sim_time`` every duration the robot measures is simulated time.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from vlmexplore.core.grid import OccupancyGrid
from vlmexplore.core.ports import NavMonitor, NavReason, NavResult, Pose
from vlmexplore.ros import RosSetupError
from vlmexplore.ros.convert import ProgressWatch, RotateController, grid_from_fields, image_from_fields
from vlmexplore.util.angles import wrap_angle


class Shutdown(Exception):
    """The node is shutting down (Ctrl-C, SIGTERM, rosnode kill): the explorer ends ``interrupted``."""


class RosTimeout(Exception):
    """A bounded wait ran out while the node was running (the message says what to check)."""


@dataclass
class GoalState:
    """What a subclass reports about the goal it sent: ``reason`` is None while it runs."""

    reason: NavReason | None
    state: str = ""  # the navigation server's name for it (SUCCEEDED, ABORTED, ...)
    text: str = ""


class PauseGate:
    """Pause/resume from the resume topic: ``pause()`` holds the robot before its next goal,
    ``resume()`` lets it go and calls each ``on_resume`` listener (the stop rule's stall clock)."""

    def __init__(self) -> None:
        self.paused = threading.Event()
        self.on_resume: list[Callable[[], None]] = []

    def set(self, run: bool) -> bool:
        """Apply a resume-topic message; True when it changed the state."""
        if run:
            if not self.paused.is_set():
                return False
            for listener in self.on_resume:
                listener()
            self.paused.clear()
            return True
        if self.paused.is_set():
            return False
        self.paused.set()
        return True


@dataclass
class LiveRobotParams:
    """The parameters of an explorer node, the one system both ROS nodes declare (each field a
    parameter of that name; see docs/ros.md): the robot's, then the node's own (last four)."""

    map_topic: str = "/map"
    odom_topic: str = "/odom"
    camera_topic: str = "/camera/rgb/image_raw"
    cmd_vel_topic: str = "/cmd_vel"
    global_frame: str = "map"
    base_frame: str = "base_link"
    map_timeout_s: float = 30.0  # wall seconds to wait for the first map
    tf_timeout_s: float = 10.0  # wall seconds to wait for the first pose (TF, then odometry)
    server_timeout_s: float = 30.0  # wall seconds to wait for the navigation action server
    clock_timeout_s: float = 10.0  # wall seconds without /clock progress under use_sim_time
    image_timeout_s: float = 5.0  # wall seconds to wait for a camera image after a turn
    map_settle_s: float = 1.5  # after a motion, wait up to this (ROS time) for a map stamped after it
    odom_fallback: bool = True
    occupied_threshold: int = 65
    free_threshold: int = 25
    max_yaw_rate: float = 0.6  # rad/s
    min_yaw_rate: float = 0.1
    slow_zone_deg: float = 10.0
    rotate_tolerance_deg: float = 0.5
    control_hz: float = 20.0
    nav_poll_hz: float = 10.0
    pose_hz: float = 20.0  # pose sampling for odometer() and the trajectory
    progress_window_s: float = 60.0
    progress_min_m: float = 0.1
    goal_timeout_s: float = 300.0
    max_rejections: int = 5  # this many goals rejected in a row ends the run (RosTimeout)
    marker_topic: str = "~markers"
    resume_topic: str = "~resume"
    return_to_start: bool = False
    start_paused: bool = False


class LiveRobotBase:
    """The Robot port over a ROS client library; see the module docstring for what a subclass adds."""

    server_label = "navigation"  # how log lines name the navigation server ("move_base", "navigate_to_pose")
    server_param = "server"  # the parameter that names it

    def __init__(self, params: LiveRobotParams, gate: PauseGate | None = None) -> None:
        self.p = params
        self.gate = gate or PauseGate()
        self._lock = threading.Lock()
        self._grid: OccupancyGrid | None = None
        self._map_stamp = -1.0
        self._map_count = 0
        self._odom_pose: Pose | None = None
        self._image: tuple[float, Any] | None = None
        self._using_odom = False
        self._warned: set[str] = set()
        self._t0 = 0.0
        self._odo = 0.0
        self._last_sample: Pose | None = None
        self._traj: list[tuple[float, float, float, float]] = []
        self._last_row: tuple[float, float, float] | None = None
        self._need_fresh_after: float | None = None
        self._sampler: threading.Thread | None = None
        self._stop_sampler = threading.Event()
        self.goals_sent = 0
        self.goals_rejected = 0
        self.goals_aborted = 0  # ended by the server without reaching the goal (ABORTED, LOST)
        self._rejected_in_row = 0

    @property
    def paused(self) -> threading.Event:
        return self.gate.paused

    # ------------------------------------------------------------------ what a subclass supplies
    def _ros_now(self) -> float:  # pragma: no cover - abstract
        raise NotImplementedError

    def _is_shutdown(self) -> bool:  # pragma: no cover - abstract
        raise NotImplementedError

    def _tf_pose(self) -> Pose | None:  # pragma: no cover - abstract
        raise NotImplementedError

    def _publish_w(self, w: float) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def _subscribe_camera(self) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def _use_sim_time(self) -> bool:  # pragma: no cover - abstract
        raise NotImplementedError

    def _server_ready(self, timeout_s: float) -> bool:  # pragma: no cover - abstract
        """Wait up to ``timeout_s`` (wall) for the navigation server; True when it is there."""
        raise NotImplementedError

    def _send_goal(self, x: float, y: float, yaw: float) -> Any:  # pragma: no cover - abstract
        raise NotImplementedError

    def _goal_state(self, handle: Any) -> GoalState:  # pragma: no cover - abstract
        raise NotImplementedError

    def _cancel_goal(self, handle: Any) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def _resolve(self, name: str) -> str:
        return name

    def _hint(self, param: str) -> str:
        """How a log line tells the user which parameter to check."""
        return param

    def info(self, text: str) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def warn(self, text: str) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    # ------------------------------------------------------------------ setup
    def _warn_once(self, key: str, msg: str) -> None:
        if key not in self._warned:
            self._warned.add(key)
            self.warn(msg)

    def connect(self) -> None:
        """Wait (bounded) for the clock, the map, a pose and the navigation server (subscribed
        already); raise RosSetupError with a one-line hint for the first thing missing."""
        p, h = self.p, self._hint
        if self._use_sim_time():
            if not self._wait_wall(lambda: self._ros_now() > 0, p.clock_timeout_s):
                raise RosSetupError(
                    f"use_sim_time is true but no /clock arrived in {p.clock_timeout_s:g} s; is the simulator "
                    "running? (or set use_sim_time false)")
        if not self._wait_wall(lambda: self._grid is not None, p.map_timeout_s):
            raise RosSetupError(
                f"no map received on {self._resolve(p.map_topic)} in {p.map_timeout_s:g} s; is the mapper "
                f"running? check {h('map_topic')}")
        g = self._grid
        assert g is not None
        self.info(f"map {g.width} x {g.height} at {g.resolution:g} m from {p.map_topic}")
        pose = self._wait_pose(p.tf_timeout_s)
        if pose is None:
            raise RosSetupError(
                f"no TF {p.global_frame} -> {p.base_frame} and no odometry on {self._resolve(p.odom_topic)} in "
                f"{p.tf_timeout_s:g} s; is the localisation running? check {h('global_frame')}, "
                f"{h('base_frame')}, {h('odom_topic')}")
        source = ("odometry " + p.odom_topic) if self._using_odom else f"TF {p.global_frame} -> {p.base_frame}"
        self.info(f"pose ({pose.x:.2f}, {pose.y:.2f}, {math.degrees(pose.yaw):.0f} deg) from {source}")
        ok = self._server_ready(p.server_timeout_s)
        self._check_shutdown()
        name = self._resolve(self.server_name())
        if not ok:
            raise RosSetupError(
                f"{self.server_label} action server {name} not available after {p.server_timeout_s:g} s; is "
                f"{self.server_label} running? check {h(self.server_param)}")
        self.info(f"{self.server_label} action server {name} connected")
        self._t0 = self._ros_now()
        self._last_sample = pose
        self._traj.append((0.0, pose.x, pose.y, pose.yaw))
        self._last_row = (pose.x, pose.y, pose.yaw)
        self._sampler = threading.Thread(target=self._sample_loop, name="pose-sampler", daemon=True)
        self._sampler.start()

    def server_name(self) -> str:
        return str(getattr(self.p, self.server_param, ""))

    def close(self) -> None:
        self._stop_sampler.set()
        if self._sampler is not None:
            self._sampler.join(timeout=2.0)
        try:
            self._stop_base()
        except Exception:
            pass

    # ------------------------------------------------------------------ callbacks (from the subclass)
    def _take_map(self, width: int, height: int, resolution: float, origin: tuple[float, float, float], data: Any,
                  frame_id: str, stamp_s: float) -> None:
        p = self.p
        try:
            grid = grid_from_fields(width, height, resolution, origin, data, p.occupied_threshold, p.free_threshold)
        except ValueError as exc:
            self._warn_once("badmap", f"ignoring a bad map on {p.map_topic}: {exc}")
            return
        if abs(origin[2]) > 1e-3:
            self._warn_once("mapyaw", f"map origin has a yaw of {origin[2]:.3f} rad; treated as axis-aligned")
        if frame_id and frame_id.lstrip("/") != p.global_frame.lstrip("/"):
            self._warn_once("mapframe", f"map frame {frame_id!r} differs from {self._hint('global_frame')} "
                                        f"{p.global_frame!r}; poses are taken in {p.global_frame!r}")
        with self._lock:
            self._grid = grid
            self._map_stamp = stamp_s
            self._map_count += 1

    def _take_odom(self, pose: Pose) -> None:
        self._odom_pose = pose

    def _take_image(self, width: int, height: int, encoding: str, step: int, data: bytes, stamp_s: float) -> None:
        try:
            img = image_from_fields(width, height, encoding, step, data)
        except ValueError as exc:
            self._warn_once("badimage", f"ignoring an image on {self.p.camera_topic}: {exc}")
            return
        self._image = (stamp_s, img)

    # ------------------------------------------------------------------ time helpers
    def _check_shutdown(self) -> None:
        if self._is_shutdown():
            raise Shutdown()

    def _wait_wall(self, cond: Callable[[], bool], timeout_s: float, poll_s: float = 0.02) -> bool:
        deadline = time.monotonic() + timeout_s
        while True:
            if cond():
                return True
            self._check_shutdown()
            if time.monotonic() >= deadline:
                return False
            time.sleep(poll_s)

    def _sleep(self, seconds: float) -> None:
        """Sleep ``seconds`` of ROS time; raise RosTimeout when the clock stops for clock_timeout_s."""
        end = self._ros_now() + seconds
        last, last_wall = self._ros_now(), time.monotonic()
        while True:
            self._check_shutdown()
            now = self._ros_now()
            if now >= end:
                return
            if now != last:
                last, last_wall = now, time.monotonic()
            elif time.monotonic() - last_wall > self.p.clock_timeout_s:
                raise RosTimeout(f"ROS time stopped for {self.p.clock_timeout_s:g} s; is /clock still published?")
            time.sleep(min(0.002, max(0.0005, (end - now) / 10)))

    # ------------------------------------------------------------------ pose
    def _wait_pose(self, timeout_s: float) -> Pose | None:
        found: list[Pose] = []

        def got() -> bool:
            pz = self._tf_pose()
            if pz is not None:
                found.append(pz)
                return True
            return False

        if self._wait_wall(got, timeout_s):
            return found[-1]
        if self.p.odom_fallback and self._odom_pose is not None:
            self._using_odom = True
            self.warn(f"no TF {self.p.global_frame} -> {self.p.base_frame}; using odometry on "
                      f"{self.p.odom_topic} as the map pose")
            return self._odom_pose
        return None

    def pose(self) -> Pose:
        if not self._using_odom:
            pz = self._tf_pose()
            if pz is not None:
                return pz
            if self.p.odom_fallback and self._odom_pose is not None:
                self._warn_once("tflost", f"TF {self.p.global_frame} -> {self.p.base_frame} lost; using odometry")
                return self._odom_pose
            pz = self._wait_pose(self.p.tf_timeout_s)
            if pz is None:
                raise RosTimeout(f"TF {self.p.global_frame} -> {self.p.base_frame} lost for {self.p.tf_timeout_s:g} s")
            return pz
        if self._odom_pose is None:
            raise RosTimeout(f"no odometry on {self.p.odom_topic}")
        return self._odom_pose

    def _sample_loop(self) -> None:
        period = 1.0 / max(self.p.pose_hz, 1.0)
        while not self._stop_sampler.is_set() and not self._is_shutdown():
            try:
                self._sample()
                self._sleep(period)
            except (Shutdown, RosTimeout):
                time.sleep(0.05)
            except Exception as exc:  # keep sampling; say so once
                self._warn_once("sampler", f"pose sampling failed: {exc}")
                time.sleep(0.05)

    def _sample(self) -> None:
        try:
            pz = self.pose()
        except RosTimeout:
            return
        with self._lock:
            last = self._last_sample
            if last is not None:
                d = math.hypot(pz.x - last.x, pz.y - last.y)
                if d < 5.0:  # ignore a localisation jump
                    self._odo += d
            self._last_sample = pz
            lr = self._last_row
            if lr is None or math.hypot(pz.x - lr[0], pz.y - lr[1]) >= 0.05 or abs(wrap_angle(pz.yaw - lr[2])) > 0.17:
                self._traj.append((self.now(), pz.x, pz.y, pz.yaw))
                self._last_row = (pz.x, pz.y, pz.yaw)

    def trajectory_rows(self) -> list[tuple[float, float, float, float]]:
        """(t, x, y, yaw) in the map frame: at least one row per 0.05 m (as the pose was sampled)."""
        with self._lock:
            rows = list(self._traj)
        try:
            pz = self.pose()
            rows.append((self.now(), pz.x, pz.y, pz.yaw))
        except Exception:
            pass
        return rows

    # ------------------------------------------------------------------ the Robot port
    def occupancy(self) -> OccupancyGrid:
        after = self._need_fresh_after
        if after is not None:
            self._need_fresh_after = None
            end = self._ros_now() + self.p.map_settle_s
            self._wait_wall(lambda: self._map_stamp >= after or self._ros_now() >= end,
                            max(self.p.map_settle_s * 2, self.p.clock_timeout_s))
        with self._lock:
            g = self._grid
        if g is None:
            raise RosTimeout(f"no map on {self.p.map_topic}")
        return g

    def last_map(self) -> OccupancyGrid | None:
        """The latest map received, without waiting."""
        with self._lock:
            return self._grid

    def map_count(self) -> int:
        return self._map_count

    def now(self) -> float:
        return self._ros_now() - self._t0

    def odometer(self) -> float:
        with self._lock:
            return self._odo

    def wait(self, seconds: float) -> None:
        """A real robot's clock already ran while the selector thought: return at once."""
        return

    def _stop_base(self) -> None:
        for _ in range(2):
            self._publish_w(0.0)

    def rotate(self, angle_rad: float) -> None:
        if not math.isfinite(angle_rad) or abs(angle_rad) < 1e-6:
            return
        p = self.p
        ctl = RotateController(angle_rad, p.max_yaw_rate, p.min_yaw_rate, math.radians(p.slow_zone_deg),
                               math.radians(p.rotate_tolerance_deg))
        budget = abs(angle_rad) / max(p.min_yaw_rate, 1e-3) + 5.0
        t_end = self._ros_now() + budget
        period = 1.0 / max(p.control_hz, 1.0)
        try:
            while True:
                w = ctl.update(self.pose().yaw)
                if w is None:
                    break
                if self._ros_now() > t_end:
                    self.warn(f"rotate: turned {math.degrees(ctl.turned):.1f} of {math.degrees(angle_rad):.1f} deg "
                              f"in {budget:.0f} s; giving up (is {p.cmd_vel_topic} reaching the base?)")
                    break
                self._publish_w(w)
                self._sleep(period)
        finally:
            self._stop_base()
        self._need_fresh_after = self._ros_now()

    def capture_rgb(self, yaw: float) -> np.ndarray:
        self._subscribe_camera()
        self.rotate(wrap_angle(yaw - self.pose().yaw))
        after = self._ros_now()
        if not self._wait_wall(lambda: self._image is not None and self._image[0] >= after, self.p.image_timeout_s):
            img = self._image
            if img is None:
                raise RosTimeout(f"no image on {self.p.camera_topic} in {self.p.image_timeout_s:g} s; is the camera "
                                 f"running? check {self._hint('camera_topic')}")
            self._warn_once("oldimage", f"no fresh image on {self.p.camera_topic}; using an older one")
        assert self._image is not None
        return self._image[1]

    def _wait_unpaused(self) -> None:
        if self.paused.is_set():
            self.info("paused: waiting for True on the resume topic before the next goal")
            while self.paused.is_set():
                self._check_shutdown()
                time.sleep(0.05)
            self.info("resumed")

    def navigate(self, x: float, y: float, yaw: float | None = None,
                 monitor: NavMonitor | None = None) -> NavResult:
        p = self.p
        self._wait_unpaused()
        start = self.pose()
        t0, d0 = self.now(), self.odometer()
        if yaw is None:  # no yaw asked for: arrive facing the way we drove, no spin at the end
            yaw = math.atan2(y - start.y, x - start.x)

        def result(ok: bool, reason: NavReason) -> NavResult:
            self._need_fresh_after = self._ros_now()
            return NavResult(ok, reason, self.odometer() - d0, self.now() - t0)

        handle = self._send_goal(float(x), float(y), float(yaw))
        self.goals_sent += 1
        watch = ProgressWatch(t0, start.x, start.y, p.progress_window_s, p.progress_min_m, p.goal_timeout_s)
        period = 1.0 / max(p.nav_poll_hz, 1.0)
        while True:
            st = self._goal_state(handle)
            if st.reason is not None:
                break
            why: NavReason | None
            if monitor is not None and monitor():
                why = "cancelled"
            else:
                pz = self.pose()
                why = watch.check(self.now(), pz.x, pz.y)
            if why is not None:
                self._cancel_goal(handle)
                self._wait_wall(lambda: self._goal_state(handle).reason is not None, 5.0)
                if why != "cancelled":
                    self.warn(f"goal ({x:.2f}, {y:.2f}) cancelled: {why}")
                return result(False, why)
            self._sleep(period)
        reason = st.reason
        if reason == "rejected":
            self.goals_rejected += 1
            self._rejected_in_row += 1
            self.warn(f"{self.server_label} rejected the goal ({x:.2f}, {y:.2f}) in {p.global_frame}: "
                      f"{st.text or 'no reason'} ({self.goals_rejected} of {self.goals_sent} goals rejected)")
            if self._rejected_in_row >= p.max_rejections > 0:
                raise RosTimeout(f"{self.server_label} rejected {self._rejected_in_row} goals in a row; check its "
                                 f"configuration (global frame {p.global_frame!r}, costmap) and "
                                 f"{self._hint(self.server_param)}")
        else:
            self._rejected_in_row = 0
            self.goals_aborted += int(reason == "no_path")
            if reason != "reached":
                self.info(f"goal ({x:.2f}, {y:.2f}) ended {st.state}: {st.text} -> {reason}")
        return result(reason == "reached", reason)
