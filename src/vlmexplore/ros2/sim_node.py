"""``vlmexplore ros2-sim``: the package's simulator behind the interfaces of a ROS 2 robot with Nav2.

The simulation is :class:`~vlmexplore.ros.sim_core.SimCore` (stepping, our Navigator, the
outputs), as in ``ros-sim``; this node is its ROS 2 plumbing: ``/clock``, TF ``map -> odom``
(static, on ``/tf_static``) and ``odom -> base_link`` (``/tf``), ``/odom``, the map (TRANSIENT_LOCAL,
as Nav2's map_server and slam_toolbox publish it), camera images while someone subscribes,
``cmd_vel``, and a ``navigate_to_pose`` action server (``nav2_msgs/NavigateToPose``, with feedback
and cancel) that drives the robot with our Navigator. Like Nav2's bt_navigator it also takes goals
as ``geometry_msgs/PoseStamped`` on ``goal_pose`` and runs them through its own action.
``goal_mode``: ``navigate`` (default), ``reject`` (reject every goal) or ``abort`` (accept and abort
at once), for tests of the explorer's failure handling. Run the explorer with
``use_sim_time:=true``.
"""

from __future__ import annotations

import array
import math
from typing import Any

from vlmexplore.core.ports import Pose
from vlmexplore.ros.convert import fill_image, fill_map, fill_odometry, fill_transform
from vlmexplore.ros.sim_core import SIM_DEFAULTS, SimCore, SimNodeBase, SimOptions

ROS2_SIM_DEFAULTS: dict[str, Any] = {**SIM_DEFAULTS, "navigate_action": "navigate_to_pose",
                                     "goal_topic": "goal_pose", "feedback_hz": 2.0}


def time_msg(t: float) -> Any:
    from builtin_interfaces.msg import Time

    sec, nanosec = divmod(int(round(t * 1e9)), 1_000_000_000)
    return Time(sec=sec, nanosec=nanosec)


def duration_msg(t: float) -> Any:
    from builtin_interfaces.msg import Duration

    sec, nanosec = divmod(int(round(max(t, 0.0) * 1e9)), 1_000_000_000)
    return Duration(sec=sec, nanosec=nanosec)


class Sim2Node(SimNodeBase):
    def __init__(self, node: Any, core: SimCore) -> None:
        super().__init__(core)
        self.node = node

    def setup(self) -> None:
        from geometry_msgs.msg import PoseStamped, TransformStamped, Twist
        from nav_msgs.msg import OccupancyGrid as OccupancyGridMsg
        from nav_msgs.msg import Odometry
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import Image
        from tf2_msgs.msg import TFMessage

        node, p = self.node, self.p
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                             reliability=ReliabilityPolicy.RELIABLE)
        self.clock_pub = node.create_publisher(Clock, "/clock", 10)
        self.map_pub = node.create_publisher(OccupancyGridMsg, p["map_topic"], latched)
        self.odom_pub = node.create_publisher(Odometry, p["odom_topic"], 10)
        self.image_pub = node.create_publisher(Image, p["camera_topic"], 1)
        self.tf_pub = node.create_publisher(TFMessage, "/tf", 100)
        self.tf_static_pub = node.create_publisher(TFMessage, "/tf_static", latched)
        st = fill_transform(TransformStamped(), p["global_frame"], p["odom_frame"], Pose(0.0, 0.0, 0.0),
                            self._stamp(0.0))
        self.tf_static_pub.publish(TFMessage(transforms=[st]))
        node.create_subscription(Twist, p["cmd_vel_topic"], lambda m: self.core.set_cmd_vel(m.linear.x, m.angular.z),
                                 10)
        self._start_action_server()
        node.create_subscription(PoseStamped, p["goal_topic"], self._on_goal_pose, 10)

    def _stamp(self, t: float) -> Any:
        return time_msg(self.t_offset + t)

    def _start_action_server(self) -> None:
        from nav2_msgs.action import NavigateToPose
        from rclpy.action import ActionClient, ActionServer, CancelResponse, GoalResponse
        from rclpy.callback_groups import ReentrantCallbackGroup

        goals = self.core.goals

        def on_goal(goal: Any) -> Any:
            goals["received"] += 1
            if self.p["goal_mode"] == "reject":
                goals["rejected"] += 1
                self.node.get_logger().info("ros2-sim: goal rejected (goal_mode is 'reject')")
                return GoalResponse.REJECT
            return GoalResponse.ACCEPT

        self.server = ActionServer(self.node, NavigateToPose, self.p["navigate_action"], self._execute,
                                   goal_callback=on_goal, cancel_callback=lambda gh: CancelResponse.ACCEPT,
                                   callback_group=ReentrantCallbackGroup())
        self.own_client: Any = ActionClient(self.node, NavigateToPose, self.p["navigate_action"])

    def _on_goal_pose(self, msg: Any) -> None:
        """A goal on goal_pose becomes a goal of our own action (as bt_navigator does)."""
        from nav2_msgs.action import NavigateToPose

        goal = NavigateToPose.Goal()
        goal.pose = msg
        self.own_client.send_goal_async(goal)

    def _execute(self, gh: Any) -> Any:
        from nav2_msgs.action import NavigateToPose

        from vlmexplore.ros.convert import yaw_from_quaternion

        goals, result = self.core.goals, NavigateToPose.Result()
        tp = gh.request.pose
        frame = tp.header.frame_id.lstrip("/")
        if frame and frame != self.p["global_frame"].lstrip("/"):
            goals["aborted"] += 1
            result.error_code, result.error_msg = 902, f"goal frame {frame!r} is not {self.p['global_frame']!r}"
            gh.abort()
            return result
        if self.p["goal_mode"] == "abort":
            goals["aborted"] += 1
            result.error_code, result.error_msg = 999, "vlmexplore ros2-sim: goal_mode is 'abort'"
            gh.abort()
            return result
        q = tp.pose.orientation
        norm = math.sqrt(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w)
        yaw = yaw_from_quaternion(q.x, q.y, q.z, q.w) if norm > 1e-6 else None
        gx, gy = float(tp.pose.position.x), float(tp.pose.position.y)
        t0 = self.core.state()[0]
        last = [-1e9]

        def cancelled() -> bool:  # polled by the navigator each control step: feedback from here
            t, pose, _ = self.core.state()
            if t - last[0] >= 1.0 / max(self.p["feedback_hz"], 1e-3):
                last[0] = t
                fb = NavigateToPose.Feedback()
                fb.current_pose.header.frame_id = self.p["global_frame"]
                fb.current_pose.header.stamp = self._stamp(t)
                fb.current_pose.pose.position.x, fb.current_pose.pose.position.y = pose.x, pose.y
                fb.navigation_time = duration_msg(t - t0)
                fb.distance_remaining = float(math.hypot(gx - pose.x, gy - pose.y))
                try:
                    gh.publish_feedback(fb)
                except Exception:
                    pass
            return bool(gh.is_cancel_requested)

        res = self.core.navigate(gx, gy, yaw, cancelled)
        if res.success:
            gh.succeed()
        elif res.reason == "cancelled":
            gh.canceled()
        else:
            result.error_code, result.error_msg = 999, res.reason
            gh.abort()
        return result

    # ------------------------------------------------------------------ publishing
    def camera_subscribers(self) -> int:
        return int(self.image_pub.get_subscription_count())

    def publish_state(self) -> None:
        from geometry_msgs.msg import TransformStamped
        from nav_msgs.msg import Odometry
        from rosgraph_msgs.msg import Clock
        from tf2_msgs.msg import TFMessage

        p = self.p
        t, pose, cv = self.core.state()
        stamp = self._stamp(t)
        if p["publish_clock"]:
            self.clock_pub.publish(Clock(clock=stamp))
        tf = fill_transform(TransformStamped(), p["odom_frame"], p["base_frame"], pose, stamp)
        self.tf_pub.publish(TFMessage(transforms=[tf]))
        self.odom_pub.publish(fill_odometry(Odometry(), p["odom_frame"], p["base_frame"], pose, stamp, cv))

    def publish_map(self, force: bool = False) -> None:
        from nav_msgs.msg import OccupancyGrid as OccupancyGridMsg

        due = self.core.map_due(force)
        if due is not None:
            t, grid = due
            data = array.array("b", grid.data.astype("int8").tobytes())
            self.map_pub.publish(fill_map(OccupancyGridMsg(), grid, self.p["global_frame"], self._stamp(t), data))

    def publish_image(self) -> None:
        from sensor_msgs.msg import Image

        due = self.core.image_due()
        if due is not None:
            t, img = due
            self.image_pub.publish(fill_image(Image(), img, self.p["camera_frame"], self._stamp(t),
                                              array.array("B", img.tobytes())))


def run_sim(sim: SimOptions, flags: dict[str, Any], ros_args: list[str]) -> int:
    """``vlmexplore ros2-sim``: ``flags`` are the parameters given as flags (None: not given)."""
    from vlmexplore.ros.sim_core import check_sim_params, load_sim_world
    from vlmexplore.ros2 import require_nav2_msgs, require_rclpy, require_tf2_msgs
    from vlmexplore.ros2.node import Ros2Node

    require_rclpy()
    require_tf2_msgs()
    require_nav2_msgs()
    cfg = sim.config()
    rn = Ros2Node(sim.node_name, list(ros_args))
    try:
        params = rn.declare(ROS2_SIM_DEFAULTS, flags)
        check_sim_params(params)
        world, start = load_sim_world(params["world"], cfg, sim.seed, sim.random_start, sim.start)
        core = SimCore(world, cfg, start, sim.seed, params, sim.out_dir(), rn.is_shutdown)
        node = Sim2Node(rn.node, core)
        node.setup()
        rn.start()
        core.spin(node.publish, lambda text: rn.info("ros2-sim: " + text))
    finally:
        rn.close()
    return 0
