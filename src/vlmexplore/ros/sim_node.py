"""``vlmexplore ros-sim``: the package's simulator behind the topics of a real robot.

One physics thread owns a ``SimRobot`` and steps it by ``~step_s`` simulated seconds at
``~speedup`` x wall time, publishing ``/clock`` (and setting ``/use_sim_time`` true), TF
``map -> odom`` (static identity) and ``odom -> base_link``, ``/odom``, ``/map`` from the robot's
mapper (latched; on change at most every ``~map_period_s`` simulated seconds, and at least every
``~map_heartbeat_s``), and camera images at ``~camera_hz`` (simulated) while someone subscribes.
It drives the robot from ``/cmd_vel`` (a command holds for ``~cmd_timeout_s``) and runs a
``move_base`` action server that drives it with our Navigator (the move_base stand-in) and honours
preemption. ``~goal_mode``: ``navigate`` (default), ``reject`` (reject every goal: for tests of the
explorer's handling) or ``abort`` (accept and abort at once).

Time is simulated throughout (the robot's limits are the simulator's own, never scaled): run the
explorer with ``use_sim_time`` true, which this node sets on the parameter server at startup.
On shutdown (and every few seconds) it writes ``sim_result.json`` (privileged coverage, true
distance) and ``trajectory.csv`` (true pose) to ``--out`` when given.
"""

from __future__ import annotations

import json
import math
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from vlmexplore.core.config import Config
from vlmexplore.core.grid import OccupancyGrid
from vlmexplore.core.ports import Pose
from vlmexplore.ros.convert import grid_to_fields, quaternion_from_yaw
from vlmexplore.util.atomic import atomic_write


class _NavBase:
    """The running simulation as a MobileBase for the Navigator (called from the action thread):
    ``drive`` hands a command to the physics thread and blocks until it has been executed."""

    def __init__(self, sim: SimNode) -> None:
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
                if sim.rospy.is_shutdown() or time.monotonic() > deadline:
                    sim.nav_cmd = None
                    return True
                sim.cond.wait(0.05)
            collided = bool(sim.nav_cmd[3]) if sim.nav_cmd is not None else False
            sim.nav_cmd = None
        return not collided


class SimNode:
    def __init__(self, rospy: Any, world: Any, cfg: Config, start: Pose, seed: int, params: dict[str, Any],
                 out_dir: Path | None) -> None:
        from vlmexplore.sim.robot import SimRobot

        self.rospy = rospy
        self.world = world
        self.cfg = cfg
        self.p = params
        self.out_dir = out_dir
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
        self.t_offset = 1.0  # ROS time 0 means "unset": start the clock at 1 s

    # ------------------------------------------------------------------ ROS wiring
    def setup(self) -> None:
        import tf2_ros
        from geometry_msgs.msg import TransformStamped, Twist
        from nav_msgs.msg import OccupancyGrid as OccupancyGridMsg
        from nav_msgs.msg import Odometry
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import Image

        rospy, p = self.rospy, self.p
        if p["publish_clock"]:
            rospy.set_param("/use_sim_time", True)
        self.clock_pub = rospy.Publisher("/clock", Clock, queue_size=10)
        self.map_pub = rospy.Publisher(p["map_topic"], OccupancyGridMsg, queue_size=1, latch=True)
        self.odom_pub = rospy.Publisher(p["odom_topic"], Odometry, queue_size=5)
        self.image_pub = rospy.Publisher(p["camera_topic"], Image, queue_size=1)
        self.tf_pub = tf2_ros.TransformBroadcaster()
        self.static_tf = tf2_ros.StaticTransformBroadcaster()
        st = TransformStamped()
        st.header.stamp = self._stamp(0.0)
        st.header.frame_id = p["global_frame"]
        st.child_frame_id = p["odom_frame"]
        st.transform.rotation.w = 1.0
        self.static_tf.sendTransform(st)
        rospy.Subscriber(p["cmd_vel_topic"], Twist, self._on_cmd_vel, queue_size=1)
        self._start_action_server()

    def _stamp(self, t: float) -> Any:
        return self.rospy.Time.from_sec(self.t_offset + t)

    def _start_action_server(self) -> None:
        import actionlib
        from move_base_msgs.msg import MoveBaseAction

        mode = self.p["goal_mode"]
        name = self.p["move_base_action"]
        if mode == "reject":
            def on_goal(gh: Any) -> None:
                self.goals["received"] += 1
                self.goals["rejected"] += 1
                gh.set_rejected(None, "vlmexplore ros-sim: goal_mode is 'reject'")

            self.server: Any = actionlib.ActionServer(name, MoveBaseAction, goal_cb=on_goal,
                                                      cancel_cb=lambda gh: None, auto_start=False)
        else:
            self.server = actionlib.SimpleActionServer(name, MoveBaseAction, execute_cb=self._execute,
                                                       auto_start=False)
        self.server.start()

    def _on_cmd_vel(self, msg: Any) -> None:
        with self.lock:
            self.cmd_vel = (float(msg.linear.x), float(msg.angular.z), self.robot.now())

    def _execute(self, goal: Any) -> None:
        from vlmexplore.nav.navigator import Navigator
        from vlmexplore.ros.convert import yaw_from_quaternion

        rospy = self.rospy
        self.goals["received"] += 1
        tp = goal.target_pose
        frame = tp.header.frame_id.lstrip("/")
        if frame and frame != self.p["global_frame"].lstrip("/"):
            self.goals["aborted"] += 1
            self.server.set_aborted(None, f"goal frame {frame!r} is not {self.p['global_frame']!r}")
            return
        if self.p["goal_mode"] == "abort":
            self.goals["aborted"] += 1
            self.server.set_aborted(None, "vlmexplore ros-sim: goal_mode is 'abort'")
            return
        q = tp.pose.orientation
        norm = math.sqrt(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w)
        yaw = yaw_from_quaternion(q.x, q.y, q.z, q.w) if norm > 1e-6 else None
        sc = self.cfg.sim
        if not hasattr(self, "_nav_base"):
            self._nav_base = _NavBase(self)
        nav = Navigator(base=self._nav_base, cfg=self.cfg.nav, robot_radius_m=sc.robot_radius_m,
                        max_speed_mps=sc.max_speed_mps, max_yaw_rate_rps=sc.max_yaw_rate_rps,
                        control_dt_s=sc.control_dt_s)
        self.nav_active = True
        try:
            res = nav.go(float(tp.pose.position.x), float(tp.pose.position.y), yaw,
                         lambda: self.server.is_preempt_requested() or rospy.is_shutdown())
        finally:
            self.nav_active = False
            with self.cond:
                self.nav_cmd = None
        if res.success:
            self.goals["succeeded"] += 1
            self.server.set_succeeded(None, "reached")
        elif res.reason == "cancelled":
            self.goals["preempted"] += 1
            self.server.set_preempted(None, "cancelled")
        else:
            self.goals["aborted"] += 1
            self.server.set_aborted(None, res.reason)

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

    def publish_state(self) -> None:
        from geometry_msgs.msg import TransformStamped
        from nav_msgs.msg import Odometry
        from rosgraph_msgs.msg import Clock

        p = self.p
        with self.lock:
            t = self.robot.now()
            pose = self.robot.pose()
            cv = self.cmd_vel
        stamp = self._stamp(t)
        if p["publish_clock"]:
            self.clock_pub.publish(Clock(clock=stamp))
        qx, qy, qz, qw = quaternion_from_yaw(pose.yaw)
        tf = TransformStamped()
        tf.header.stamp = stamp
        tf.header.frame_id = p["odom_frame"]
        tf.child_frame_id = p["base_frame"]
        tf.transform.translation.x, tf.transform.translation.y = pose.x, pose.y
        tf.transform.rotation.x, tf.transform.rotation.y, tf.transform.rotation.z, tf.transform.rotation.w = (
            qx, qy, qz, qw)
        self.tf_pub.sendTransform(tf)
        od = Odometry()
        od.header.stamp = stamp
        od.header.frame_id = p["odom_frame"]
        od.child_frame_id = p["base_frame"]
        od.pose.pose.position.x, od.pose.pose.position.y = pose.x, pose.y
        o = od.pose.pose.orientation
        o.x, o.y, o.z, o.w = qx, qy, qz, qw
        if cv is not None:
            od.twist.twist.linear.x, od.twist.twist.angular.z = cv[0], cv[1]
        self.odom_pub.publish(od)

    def maybe_publish_map(self, force: bool = False) -> None:
        from nav_msgs.msg import OccupancyGrid as OccupancyGridMsg

        p = self.p
        with self.lock:
            t = self.robot.now()
            version = self.robot.map_version()
            changed = version != self._map_version_sent
            due = (changed and t - self._map_sent_t >= p["map_period_s"]) or t - self._map_sent_t >= p["map_heartbeat_s"]
            if not (due or force):
                return
            grid = self.robot.occupancy()
        fields = grid_to_fields(grid)
        msg = OccupancyGridMsg()
        msg.header.stamp = self._stamp(t)
        msg.header.frame_id = p["global_frame"]
        msg.info.map_load_time = msg.header.stamp
        msg.info.resolution = fields["resolution"]
        msg.info.width, msg.info.height = fields["width"], fields["height"]
        msg.info.origin.position.x, msg.info.origin.position.y = fields["origin"][0], fields["origin"][1]
        msg.info.origin.orientation.w = 1.0
        msg.data = fields["data"]
        self.map_pub.publish(msg)
        self._map_version_sent = version
        self._map_sent_t = t

    def maybe_publish_image(self) -> None:
        from sensor_msgs.msg import Image

        p = self.p
        if p["camera_hz"] <= 0 or self.image_pub.get_num_connections() == 0:
            return
        with self.lock:
            t = self.robot.now()
            if t - self._camera_t < 1.0 / p["camera_hz"]:
                return
            pose = self.robot.pose()
            img = self.robot.render(pose.x, pose.y, pose.yaw)
        self._camera_t = t
        msg = Image()
        msg.header.stamp = self._stamp(t)
        msg.header.frame_id = p["camera_frame"]
        msg.height, msg.width = int(img.shape[0]), int(img.shape[1])
        msg.encoding = "rgb8"
        msg.is_bigendian = 0
        msg.step = msg.width * 3
        msg.data = np.ascontiguousarray(img, dtype=np.uint8).tobytes()
        self.image_pub.publish(msg)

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

    def spin(self) -> None:
        rospy = self.rospy
        period = self.step_s / max(self.speedup, 1e-6)
        next_wall = time.perf_counter()
        self.maybe_publish_map(force=True)
        rospy.loginfo(f"ros-sim: {self.p['world']} at {self.speedup:g}x real time, step {self.step_s:g} s, "
                      f"goal mode {self.p['goal_mode']}, start ({self.start.x:.2f}, {self.start.y:.2f})")
        while not rospy.is_shutdown():
            with self.lock:
                self.step()
            self.publish_state()
            self.maybe_publish_map()
            self.maybe_publish_image()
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
        self.write_outputs()


SIM_DEFAULTS: dict[str, Any] = {
    "world": "tb3_sandbox",
    "speedup": 1.0,
    "step_s": 0.05,
    "publish_clock": True,
    "map_topic": "/map",
    "odom_topic": "/odom",
    "camera_topic": "/camera/rgb/image_raw",
    "cmd_vel_topic": "/cmd_vel",
    "move_base_action": "move_base",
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

GOAL_MODES = ("navigate", "reject", "abort")


def run_sim(args: Any) -> int:
    from vlmexplore.core.config import make_config
    from vlmexplore.core.errors import UserError
    from vlmexplore.ros import require_rospy
    from vlmexplore.ros.convert import parse_ros_args, resolve_params
    from vlmexplore.worlds.catalogue import load_world
    from vlmexplore.worlds.resample import resample
    from vlmexplore.worlds.start import parse_start, resolve_start

    rospy = require_rospy()
    try:
        ros_args = parse_ros_args(list(args.ros_args))
    except ValueError as exc:
        raise UserError(str(exc)) from None
    cfg = make_config(args.preset, args.config_file, list(args.overrides))
    import sys

    rospy.init_node(args.node_name, argv=[sys.argv[0], *ros_args])
    flags = {k: getattr(args, k, None) for k in SIM_DEFAULTS}
    try:
        params = resolve_params(SIM_DEFAULTS, flags, lambda n, d: rospy.get_param("~" + n, d))
    except ValueError as exc:
        raise UserError(str(exc)) from None
    if params["goal_mode"] not in GOAL_MODES:
        raise UserError(f"goal_mode must be one of {', '.join(GOAL_MODES)}, got {params['goal_mode']!r}")
    for k in ("speedup", "step_s"):
        if not params[k] > 0:
            raise UserError(f"{k} must be positive, got {params[k]}")
    start_seed = args.seed if getattr(args, "random_start", False) else None  # else the world's start
    world = resample(load_world(params["world"], seed=start_seed), cfg.sim.grid_cell_m)
    start = resolve_start(world, parse_start(args.start) if args.start else None, cfg.sim.robot_radius_m)
    node = SimNode(rospy, world, cfg, Pose(*start), args.seed, params, Path(args.out) if args.out else None)
    node.setup()
    node.spin()
    return 0
