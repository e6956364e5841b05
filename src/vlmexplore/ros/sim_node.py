"""``vlmexplore ros-sim``: the package's simulator behind the topics of a real ROS 1 robot.

The simulation is :class:`~vlmexplore.ros.sim_core.SimCore` (stepping, the Navigator, the
outputs); this node is its ROS 1 plumbing: ``/clock`` (and ``/use_sim_time`` set true at
startup), TF ``map -> odom`` (static identity) and ``odom -> base_link``, ``/odom``, ``/map``
(latched), camera images while someone subscribes, ``/cmd_vel``, and a ``move_base`` action
server that drives the robot with our Navigator and honours preemption. ``~goal_mode``:
``navigate`` (default), ``reject`` (reject every goal: for tests of the explorer's handling) or
``abort`` (accept and abort at once). Run the explorer with ``use_sim_time`` true.
"""

from __future__ import annotations

import math
import sys
from typing import Any

import numpy as np

from vlmexplore.ros.convert import grid_to_fields, quaternion_from_yaw
from vlmexplore.ros.sim_core import SIM_DEFAULTS, SimCore, SimOptions

ROS1_SIM_DEFAULTS: dict[str, Any] = {**SIM_DEFAULTS, "move_base_action": "move_base"}


class SimNode:
    def __init__(self, rospy: Any, core: SimCore) -> None:
        self.rospy = rospy
        self.core = core
        self.p = core.p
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
        rospy.Subscriber(p["cmd_vel_topic"], Twist, lambda m: self.core.set_cmd_vel(m.linear.x, m.angular.z),
                         queue_size=1)
        self._start_action_server()

    def _stamp(self, t: float) -> Any:
        return self.rospy.Time.from_sec(self.t_offset + t)

    def _start_action_server(self) -> None:
        import actionlib
        from move_base_msgs.msg import MoveBaseAction

        goals = self.core.goals
        name = self.p["move_base_action"]
        if self.p["goal_mode"] == "reject":
            def on_goal(gh: Any) -> None:
                goals["received"] += 1
                goals["rejected"] += 1
                gh.set_rejected(None, "vlmexplore ros-sim: goal_mode is 'reject'")

            self.server: Any = actionlib.ActionServer(name, MoveBaseAction, goal_cb=on_goal,
                                                      cancel_cb=lambda gh: None, auto_start=False)
        else:
            self.server = actionlib.SimpleActionServer(name, MoveBaseAction, execute_cb=self._execute,
                                                       auto_start=False)
        self.server.start()

    def _execute(self, goal: Any) -> None:
        from vlmexplore.ros.convert import yaw_from_quaternion

        goals = self.core.goals
        goals["received"] += 1
        tp = goal.target_pose
        frame = tp.header.frame_id.lstrip("/")
        if frame and frame != self.p["global_frame"].lstrip("/"):
            goals["aborted"] += 1
            self.server.set_aborted(None, f"goal frame {frame!r} is not {self.p['global_frame']!r}")
            return
        if self.p["goal_mode"] == "abort":
            goals["aborted"] += 1
            self.server.set_aborted(None, "vlmexplore ros-sim: goal_mode is 'abort'")
            return
        q = tp.pose.orientation
        norm = math.sqrt(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w)
        yaw = yaw_from_quaternion(q.x, q.y, q.z, q.w) if norm > 1e-6 else None
        res = self.core.navigate(tp.pose.position.x, tp.pose.position.y, yaw, self.server.is_preempt_requested)
        if res.success:
            self.server.set_succeeded(None, "reached")
        elif res.reason == "cancelled":
            self.server.set_preempted(None, "cancelled")
        else:
            self.server.set_aborted(None, res.reason)

    # ------------------------------------------------------------------ publishing
    def publish(self, first: bool) -> None:
        self.publish_state()
        self.publish_map(first)
        if self.image_pub.get_num_connections() > 0:
            self.publish_image()

    def publish_state(self) -> None:
        from geometry_msgs.msg import TransformStamped
        from nav_msgs.msg import Odometry
        from rosgraph_msgs.msg import Clock

        p = self.p
        t, pose, cv = self.core.state()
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

    def publish_map(self, force: bool = False) -> None:
        from nav_msgs.msg import OccupancyGrid as OccupancyGridMsg

        due = self.core.map_due(force)
        if due is None:
            return
        t, grid = due
        fields = grid_to_fields(grid)
        msg = OccupancyGridMsg()
        msg.header.stamp = self._stamp(t)
        msg.header.frame_id = self.p["global_frame"]
        msg.info.map_load_time = msg.header.stamp
        msg.info.resolution = fields["resolution"]
        msg.info.width, msg.info.height = fields["width"], fields["height"]
        msg.info.origin.position.x, msg.info.origin.position.y = fields["origin"][0], fields["origin"][1]
        msg.info.origin.orientation.w = 1.0
        msg.data = fields["data"]
        self.map_pub.publish(msg)

    def publish_image(self) -> None:
        from sensor_msgs.msg import Image

        due = self.core.image_due()
        if due is None:
            return
        t, img = due
        msg = Image()
        msg.header.stamp = self._stamp(t)
        msg.header.frame_id = self.p["camera_frame"]
        msg.height, msg.width = int(img.shape[0]), int(img.shape[1])
        msg.encoding = "rgb8"
        msg.is_bigendian = 0
        msg.step = msg.width * 3
        msg.data = np.ascontiguousarray(img).tobytes()
        self.image_pub.publish(msg)


def run_sim(sim: SimOptions, flags: dict[str, Any], ros_args: list[str]) -> int:
    """``vlmexplore ros-sim``: ``flags`` are the parameters given as flags (None: not given)."""
    from vlmexplore.core.errors import UserError
    from vlmexplore.ros import require_rospy
    from vlmexplore.ros.convert import parse_ros_args, resolve_params
    from vlmexplore.ros.sim_core import check_sim_params, load_sim_world

    rospy = require_rospy()
    try:
        ros_args = parse_ros_args(list(ros_args))
    except ValueError as exc:
        raise UserError(str(exc)) from None
    cfg = sim.config()
    rospy.init_node(sim.node_name, argv=[sys.argv[0], *ros_args])
    try:
        params = resolve_params(ROS1_SIM_DEFAULTS, flags, lambda n, d: rospy.get_param("~" + n, d))
    except ValueError as exc:
        raise UserError(str(exc)) from None
    check_sim_params(params)
    world, start = load_sim_world(params["world"], cfg, sim.seed, sim.random_start, sim.start)
    core = SimCore(world, cfg, start, sim.seed, params, sim.out_dir(), rospy.is_shutdown)
    node = SimNode(rospy, core)
    node.setup()
    core.spin(node.publish, lambda text: rospy.loginfo("ros-sim: " + text))
    return 0
