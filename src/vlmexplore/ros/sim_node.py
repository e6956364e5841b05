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

from vlmexplore.core.errors import UserError
from vlmexplore.core.ports import Pose
from vlmexplore.ros.convert import fill_image, fill_map, fill_odometry, fill_transform, grid_to_fields
from vlmexplore.ros.sim_core import SIM_DEFAULTS, SimCore, SimNodeBase, SimOptions

ROS1_SIM_DEFAULTS: dict[str, Any] = {**SIM_DEFAULTS, "move_base_action": "move_base"}


class SimNode(SimNodeBase):
    def __init__(self, rospy: Any, core: SimCore) -> None:
        super().__init__(core)
        self.rospy = rospy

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
        self.static_tf.sendTransform(fill_transform(TransformStamped(), p["global_frame"], p["odom_frame"],
                                                    Pose(0.0, 0.0, 0.0), self._stamp(0.0)))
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
    def camera_subscribers(self) -> int:
        return int(self.image_pub.get_num_connections())

    def publish_state(self) -> None:
        from geometry_msgs.msg import TransformStamped
        from nav_msgs.msg import Odometry
        from rosgraph_msgs.msg import Clock

        p = self.p
        t, pose, cv = self.core.state()
        stamp = self._stamp(t)
        if p["publish_clock"]:
            self.clock_pub.publish(Clock(clock=stamp))
        self.tf_pub.sendTransform(fill_transform(TransformStamped(), p["odom_frame"], p["base_frame"], pose, stamp))
        self.odom_pub.publish(fill_odometry(Odometry(), p["odom_frame"], p["base_frame"], pose, stamp, cv))

    def publish_map(self, force: bool = False) -> None:
        from nav_msgs.msg import OccupancyGrid as OccupancyGridMsg

        due = self.core.map_due(force)
        if due is not None:
            t, grid = due
            self.map_pub.publish(fill_map(OccupancyGridMsg(), grid, self.p["global_frame"], self._stamp(t),
                                          grid_to_fields(grid)["data"]))

    def publish_image(self) -> None:
        from sensor_msgs.msg import Image

        due = self.core.image_due()
        if due is not None:
            t, img = due
            self.image_pub.publish(fill_image(Image(), img, self.p["camera_frame"], self._stamp(t), img.tobytes()))


def run_sim(sim: SimOptions, flags: dict[str, Any], ros_args: list[str]) -> int:
    """``vlmexplore ros-sim``: ``flags`` are the parameters given as flags (None: not given)."""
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
