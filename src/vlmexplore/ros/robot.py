"""``RosRobot``: the Robot port (ports.Robot) over ROS 1 topics, TF and the move_base action.

- map: ``nav_msgs/OccupancyGrid`` on ``map_topic`` (values thresholded to -1/0/100, see convert);
- pose: TF ``global_frame`` -> ``base_frame`` (tf2_ros), falling back to ``nav_msgs/Odometry`` on
  ``odom_topic`` (its pose taken as the map pose) when TF is missing;
- images: ``sensor_msgs/Image`` (rgb8/bgr8) on ``camera_topic``, subscribed on first use;
- rotate: ``geometry_msgs/Twist`` on ``cmd_vel_topic``, closed loop on the measured yaw, slowing
  down near the end (the paper's rotate_deg);
- navigate: ``move_base_msgs/MoveBaseAction`` through actionlib's SimpleActionClient; polled at
  ``nav_poll_hz`` calling the monitor (cancel on True), with the paper's stuck checks (less than
  0.1 m in 60 s; 300 s per goal) on ROS time; terminal states mapped to NavResult reasons.

All waits are bounded in wall-clock time (so a dead simulator clock cannot hang the node) and
report what to check on one line. Under ``use_sim_time`` every duration is simulated time.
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
from vlmexplore.ros.convert import (
    REJECTED,
    STATE_NAMES,
    TERMINAL_STATES,
    ProgressWatch,
    RotateController,
    grid_from_fields,
    image_from_fields,
    nav_reason,
    quaternion_from_yaw,
    yaw_from_quaternion,
)
from vlmexplore.util.angles import wrap_angle


class Shutdown(Exception):
    """rospy is shutting down (Ctrl-C, rosnode kill): the explorer ends with ``interrupted``."""


class RosTimeout(Exception):
    """A bounded wait ran out while the node was running (the message says what to check)."""


@dataclass
class RosRobotParams:
    map_topic: str = "/map"
    odom_topic: str = "/odom"
    camera_topic: str = "/camera/rgb/image_raw"
    cmd_vel_topic: str = "/cmd_vel"
    move_base_action: str = "move_base"
    global_frame: str = "map"
    base_frame: str = "base_link"
    map_timeout_s: float = 30.0  # wall seconds to wait for the first map
    tf_timeout_s: float = 10.0  # wall seconds to wait for the first pose (TF, then odometry)
    server_timeout_s: float = 30.0  # wall seconds to wait for the move_base action server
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


class RosRobot:
    """The Robot port over ROS 1. Call ``connect()`` after ``rospy.init_node``."""

    def __init__(self, params: RosRobotParams | None = None, log: Callable[[str], None] | None = None) -> None:
        import rospy

        self.rospy = rospy
        self.p = params or RosRobotParams()
        self._log = log or rospy.loginfo
        self._lock = threading.Lock()
        self._grid: OccupancyGrid | None = None
        self._map_stamp = -1.0
        self._map_count = 0
        self._odom_pose: Pose | None = None
        self._image: tuple[float, Any] | None = None
        self._image_sub: Any = None
        self._tf_buffer: Any = None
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
        self.paused = threading.Event()  # set: hold before the next goal (the ~resume topic)
        self.client: Any = None
        self.cmd_pub: Any = None
        self.goals_sent = 0
        self.goals_rejected = 0
        self._rejected_in_row = 0

    # ------------------------------------------------------------------ setup
    def _warn_once(self, key: str, msg: str) -> None:
        if key not in self._warned:
            self._warned.add(key)
            self.rospy.logwarn(msg)

    def connect(self) -> None:
        """Subscribe and wait (bounded) for the clock, the map, a pose and move_base; raise
        RosSetupError with a one-line hint for the first thing missing."""
        import actionlib
        import tf2_ros
        from geometry_msgs.msg import Twist
        from move_base_msgs.msg import MoveBaseAction
        from nav_msgs.msg import OccupancyGrid as OccupancyGridMsg
        from nav_msgs.msg import Odometry

        rospy, p = self.rospy, self.p
        self.cmd_pub = rospy.Publisher(p.cmd_vel_topic, Twist, queue_size=1)
        rospy.Subscriber(p.map_topic, OccupancyGridMsg, self._on_map, queue_size=1, buff_size=2**24)
        rospy.Subscriber(p.odom_topic, Odometry, self._on_odom, queue_size=1)
        self._tf_buffer = tf2_ros.Buffer(cache_time=rospy.Duration(30.0))
        self._tf_listener = tf2_ros.TransformListener(self._tf_buffer)
        self.client = actionlib.SimpleActionClient(p.move_base_action, MoveBaseAction)

        if rospy.get_param("/use_sim_time", False):
            if not self._wait_wall(lambda: rospy.get_rostime().to_sec() > 0, p.clock_timeout_s):
                raise RosSetupError(
                    f"use_sim_time is true but no /clock arrived in {p.clock_timeout_s:g} s; is the simulator "
                    "running? (or set use_sim_time false)")
        if not self._wait_wall(lambda: self._grid is not None, p.map_timeout_s):
            raise RosSetupError(
                f"no map received on {rospy.resolve_name(p.map_topic)} in {p.map_timeout_s:g} s; is the mapper "
                "running? check ~map_topic")
        g = self._grid
        assert g is not None
        self._log(f"map {g.width} x {g.height} at {g.resolution:g} m from {p.map_topic}")
        pose = self._wait_pose(p.tf_timeout_s)
        if pose is None:
            raise RosSetupError(
                f"no TF {p.global_frame} -> {p.base_frame} and no odometry on {rospy.resolve_name(p.odom_topic)} in "
                f"{p.tf_timeout_s:g} s; is the localisation running? check ~global_frame, ~base_frame, ~odom_topic")
        self._log(f"pose ({pose.x:.2f}, {pose.y:.2f}, {math.degrees(pose.yaw):.0f} deg) from "
                  f"{'odometry ' + p.odom_topic if self._using_odom else 'TF ' + p.global_frame + ' -> ' + p.base_frame}")
        deadline = time.monotonic() + p.server_timeout_s
        ok = False
        while time.monotonic() < deadline and not rospy.is_shutdown():
            if self.client.wait_for_server(rospy.Duration(0.2)):
                ok = True
                break
            time.sleep(0.05)
        self._check_shutdown()
        if not ok:
            raise RosSetupError(
                f"move_base action server {rospy.resolve_name(p.move_base_action)} not available after "
                f"{p.server_timeout_s:g} s; is move_base running? check ~move_base_action")
        self._log(f"move_base action server {rospy.resolve_name(p.move_base_action)} connected")
        self._t0 = rospy.get_rostime().to_sec()
        self._last_sample = pose
        self._traj.append((0.0, pose.x, pose.y, pose.yaw))
        self._last_row = (pose.x, pose.y, pose.yaw)
        self._sampler = threading.Thread(target=self._sample_loop, name="pose-sampler", daemon=True)
        self._sampler.start()

    def close(self) -> None:
        self._stop_sampler.set()
        if self._sampler is not None:
            self._sampler.join(timeout=2.0)
        try:
            self._stop_base()
        except Exception:
            pass

    # ------------------------------------------------------------------ callbacks
    def _on_map(self, msg: Any) -> None:
        p = self.p
        o = msg.info.origin
        oyaw = yaw_from_quaternion(o.orientation.x, o.orientation.y, o.orientation.z, o.orientation.w)
        try:
            grid = grid_from_fields(msg.info.width, msg.info.height, msg.info.resolution,
                                    (o.position.x, o.position.y, oyaw), msg.data,
                                    p.occupied_threshold, p.free_threshold)
        except ValueError as exc:
            self._warn_once("badmap", f"ignoring a bad map on {p.map_topic}: {exc}")
            return
        if abs(oyaw) > 1e-3:
            self._warn_once("mapyaw", f"map origin has a yaw of {oyaw:.3f} rad; treated as axis-aligned")
        if msg.header.frame_id and msg.header.frame_id.lstrip("/") != p.global_frame.lstrip("/"):
            self._warn_once("mapframe", f"map frame {msg.header.frame_id!r} differs from ~global_frame "
                                        f"{p.global_frame!r}; poses are taken in {p.global_frame!r}")
        with self._lock:
            self._grid = grid
            self._map_stamp = msg.header.stamp.to_sec()
            self._map_count += 1

    def _on_odom(self, msg: Any) -> None:
        q = msg.pose.pose.orientation
        self._odom_pose = Pose(msg.pose.pose.position.x, msg.pose.pose.position.y,
                               yaw_from_quaternion(q.x, q.y, q.z, q.w))

    def _on_image(self, msg: Any) -> None:
        try:
            img = image_from_fields(msg.width, msg.height, msg.encoding, msg.step, msg.data)
        except ValueError as exc:
            self._warn_once("badimage", f"ignoring an image on {self.p.camera_topic}: {exc}")
            return
        self._image = (msg.header.stamp.to_sec(), img)

    # ------------------------------------------------------------------ time helpers
    def _check_shutdown(self) -> None:
        if self.rospy.is_shutdown():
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

    def _ros_now(self) -> float:
        return float(self.rospy.get_rostime().to_sec())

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
    def _tf_pose(self) -> Pose | None:
        import rospy
        import tf2_ros

        try:
            t = self._tf_buffer.lookup_transform(self.p.global_frame, self.p.base_frame, rospy.Time(0))
        except (tf2_ros.LookupException, tf2_ros.ConnectivityException, tf2_ros.ExtrapolationException):
            return None
        tr, q = t.transform.translation, t.transform.rotation
        return Pose(float(tr.x), float(tr.y), yaw_from_quaternion(q.x, q.y, q.z, q.w))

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
            self.rospy.logwarn(f"no TF {self.p.global_frame} -> {self.p.base_frame}; using odometry on "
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
        while not self._stop_sampler.is_set() and not self.rospy.is_shutdown():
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

    def _publish_w(self, w: float) -> None:
        from geometry_msgs.msg import Twist

        t = Twist()
        t.angular.z = float(w)
        self.cmd_pub.publish(t)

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
                    self.rospy.logwarn(f"rotate: turned {math.degrees(ctl.turned):.1f} of "
                                       f"{math.degrees(angle_rad):.1f} deg in {budget:.0f} s; giving up (is "
                                       f"{p.cmd_vel_topic} reaching the base?)")
                    break
                self._publish_w(w)
                self._sleep(period)
        finally:
            self._stop_base()
        self._need_fresh_after = self._ros_now()

    def capture_rgb(self, yaw: float) -> np.ndarray:
        from sensor_msgs.msg import Image

        if self._image_sub is None:
            self._image_sub = self.rospy.Subscriber(self.p.camera_topic, Image, self._on_image, queue_size=1,
                                                    buff_size=2**24)
        self.rotate(wrap_angle(yaw - self.pose().yaw))
        after = self._ros_now()
        if not self._wait_wall(lambda: self._image is not None and self._image[0] >= after, self.p.image_timeout_s):
            img = self._image
            if img is None:
                raise RosTimeout(f"no image on {self.p.camera_topic} in {self.p.image_timeout_s:g} s; is the camera "
                                 "running? check ~camera_topic")
            self._warn_once("oldimage", f"no fresh image on {self.p.camera_topic}; using an older one")
        assert self._image is not None
        return self._image[1]

    def _wait_unpaused(self) -> None:
        if self.paused.is_set():
            self._log("paused: waiting for True on the resume topic before the next goal")
            while self.paused.is_set():
                self._check_shutdown()
                time.sleep(0.05)
            self._log("resumed")

    def navigate(self, x: float, y: float, yaw: float | None = None,
                 monitor: NavMonitor | None = None) -> NavResult:
        from move_base_msgs.msg import MoveBaseGoal

        rospy, p = self.rospy, self.p
        self._wait_unpaused()
        start = self.pose()
        t0, d0 = self.now(), self.odometer()
        if yaw is None:  # no yaw asked for: arrive facing the way we drove, no spin at the end
            yaw = math.atan2(y - start.y, x - start.x)

        def result(ok: bool, reason: NavReason) -> NavResult:
            self._need_fresh_after = self._ros_now()
            return NavResult(ok, reason, self.odometer() - d0, self.now() - t0)

        goal = MoveBaseGoal()
        goal.target_pose.header.frame_id = p.global_frame
        goal.target_pose.header.stamp = rospy.get_rostime()
        goal.target_pose.pose.position.x = float(x)
        goal.target_pose.pose.position.y = float(y)
        qx, qy, qz, qw = quaternion_from_yaw(float(yaw))
        o = goal.target_pose.pose.orientation
        o.x, o.y, o.z, o.w = qx, qy, qz, qw
        self.client.send_goal(goal)
        self.goals_sent += 1
        watch = ProgressWatch(t0, start.x, start.y, p.progress_window_s, p.progress_min_m, p.goal_timeout_s)
        period = 1.0 / max(p.nav_poll_hz, 1.0)
        why: NavReason | None = None
        while True:
            state = self.client.get_state()
            if state in TERMINAL_STATES:
                break
            if monitor is not None and monitor():
                why = "cancelled"
            else:
                pz = self.pose()
                why = watch.check(self.now(), pz.x, pz.y)
            if why is not None:
                self.client.cancel_goal()
                self._wait_wall(lambda: self.client.get_state() in TERMINAL_STATES, 5.0)
                if why != "cancelled":
                    rospy.logwarn(f"goal ({x:.2f}, {y:.2f}) cancelled: {why}")
                return result(False, why)
            self._sleep(period)
        text = self.client.get_goal_status_text()
        reason = nav_reason(state)
        if state == REJECTED:
            self.goals_rejected += 1
            self._rejected_in_row += 1
            rospy.logwarn(f"move_base rejected the goal ({x:.2f}, {y:.2f}) in {p.global_frame}: {text or 'no reason'}"
                          f" ({self.goals_rejected} of {self.goals_sent} goals rejected)")
            if self._rejected_in_row >= p.max_rejections > 0:
                raise RosTimeout(f"move_base rejected {self._rejected_in_row} goals in a row; check its "
                                 f"configuration (global frame {p.global_frame!r}, costmap) and ~move_base_action")
        else:
            self._rejected_in_row = 0
            if reason != "reached":
                self._log(f"goal ({x:.2f}, {y:.2f}) ended {STATE_NAMES.get(state, state)}: {text} -> {reason}")
        return result(reason == "reached", reason)
