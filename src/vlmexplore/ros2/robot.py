"""``Ros2Robot``: the Robot port over ROS 2 topics, TF and Nav2's ``navigate_to_pose`` action.

- map: ``nav_msgs/OccupancyGrid`` on ``map_topic``, subscribed TRANSIENT_LOCAL + RELIABLE as
  Nav2's map_server and slam_toolbox publish it (a late subscriber still gets the last map);
- pose: TF ``global_frame`` -> ``base_frame`` from ``/tf`` and ``/tf_static``
  (:class:`~vlmexplore.ros2.tf.FrameTree`), falling back to ``nav_msgs/Odometry`` on ``odom_topic``;
- images: ``sensor_msgs/Image`` on ``camera_topic`` (best effort, so any camera's QoS matches),
  subscribed on first use; turns: ``geometry_msgs/Twist`` on ``cmd_vel_topic``;
- navigate, with ``nav2_msgs`` (``goal_interface`` ``action``, or ``auto`` when it imports): a
  ``NavigateToPose`` goal through ``rclpy.action.ActionClient`` with feedback (distance remaining,
  recoveries), cancel, and the result's status and ``error_code`` mapped to NavResult reasons;
  without it (``topic``, or ``auto`` when nav2_msgs is missing): the goal as
  ``geometry_msgs/PoseStamped`` on ``goal_topic`` (Nav2's bt_navigator turns it into its own
  navigate_to_pose goal), followed on ``<action>/_action/status`` and cancelled through
  ``<action>/_action/cancel_goal``, which need only the registry's action_msgs. A goal that does
  not appear in the status within ``goal_accept_timeout_s`` counts as rejected.

The waits, the controllers, the pose sampler and the navigation loop are
:class:`~vlmexplore.ros.live_robot.LiveRobotBase`, shared with the ROS 1 robot.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from typing import Any

from vlmexplore.core.ports import NavReason, Pose
from vlmexplore.ros.convert import quaternion_from_yaw, yaw_from_quaternion
from vlmexplore.ros.live_robot import GoalState, LiveRobotBase, LiveRobotParams, PauseGate, Shutdown
from vlmexplore.ros2.tf import FrameTree

# action_msgs/GoalStatus values (ROS 2; not actionlib's numbers)
STATUS_UNKNOWN, STATUS_ACCEPTED, STATUS_EXECUTING, STATUS_CANCELING, STATUS_SUCCEEDED, STATUS_CANCELED, \
    STATUS_ABORTED = range(7)
STATUS_NAMES = {0: "UNKNOWN", 1: "ACCEPTED", 2: "EXECUTING", 3: "CANCELING", 4: "SUCCEEDED", 5: "CANCELED",
                6: "ABORTED"}
STATUS_REASONS: dict[int, NavReason] = {
    STATUS_SUCCEEDED: "reached",
    STATUS_ABORTED: "no_path",  # Nav2 aborts when its planner or controller gives up
    STATUS_CANCELED: "cancelled",
}
GOAL_INTERFACES = ("auto", "action", "topic")


def status_reason(status: int) -> NavReason | None:
    """NavResult.reason for a terminal action_msgs/GoalStatus, None while the goal runs."""
    if status in STATUS_REASONS:
        return STATUS_REASONS[status]
    return "no_path" if status == STATUS_UNKNOWN else None


def stamp_s(stamp: Any) -> float:
    return float(stamp.sec) + 1e-9 * float(stamp.nanosec)


@dataclass
class Ros2RobotParams(LiveRobotParams):
    navigate_action: str = "navigate_to_pose"
    goal_interface: str = "auto"  # action (nav2_msgs), topic (goal_pose + status + cancel), auto
    goal_topic: str = "goal_pose"
    goal_accept_timeout_s: float = 5.0  # wall seconds for a goal sent on goal_topic to appear in the status
    marker_topic: str = "explore/markers"  # explore_lite's ROS 2 names
    resume_topic: str = "explore/resume"


class _Goal:
    """One goal in flight (either interface)."""

    def __init__(self, sent_wall: float) -> None:
        self.sent_wall = sent_wall
        self.send_future: Any = None
        self.handle: Any = None
        self.result_future: Any = None
        self.goal_id: bytes | None = None  # the topic interface: found in the status array
        self.status = STATUS_UNKNOWN
        self.feedback: Any = None
        self.cancel_sent = False


class Ros2Robot(LiveRobotBase):
    """The Robot port over ROS 2. ``node`` is an rclpy Node spun by an executor in another thread."""

    server_label = "navigate_to_pose"
    server_param = "navigate_action"
    p: Ros2RobotParams

    def __init__(self, node: Any, params: Ros2RobotParams, stopping: threading.Event, gate: PauseGate | None = None,
                 use_action: bool = True) -> None:
        super().__init__(params, gate)
        self.node = node
        self.stopping = stopping
        self.use_action = use_action
        self.tf = FrameTree()
        self._image_sub: Any = None
        self._known_ids: set[bytes] = set()
        self._status: dict[bytes, tuple[int, float]] = {}  # goal id -> (status, goal stamp)
        self._status_lock = threading.Lock()
        self.action_client: Any = None
        self._last_goal: _Goal | None = None

    def info(self, text: str) -> None:
        self.node.get_logger().info(text)

    def warn(self, text: str) -> None:
        self.node.get_logger().warning(text)

    def _hint(self, param: str) -> str:
        return f"the {param} parameter"

    def _resolve(self, name: str) -> str:
        try:
            return str(self.node.resolve_topic_name(name))
        except Exception:
            return name

    def server_name(self) -> str:
        return self.p.navigate_action

    # ------------------------------------------------------------------ setup
    def connect(self) -> None:
        """Subscribe, then wait (bounded) for the clock, the map, a pose and the navigation server."""
        from geometry_msgs.msg import PoseStamped, Twist
        from nav_msgs.msg import OccupancyGrid as OccupancyGridMsg
        from nav_msgs.msg import Odometry
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
        from tf2_msgs.msg import TFMessage

        node, p = self.node, self.p
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                             reliability=ReliabilityPolicy.RELIABLE)
        self.cmd_pub = node.create_publisher(Twist, p.cmd_vel_topic, 10)
        node.create_subscription(OccupancyGridMsg, p.map_topic, self._on_map, latched)
        node.create_subscription(Odometry, p.odom_topic, self._on_odom, qos_profile_sensor_data)
        node.create_subscription(TFMessage, "/tf", self._on_tf, QoSProfile(depth=100))
        node.create_subscription(TFMessage, "/tf_static", self._on_tf,
                                 QoSProfile(depth=100, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                                            reliability=ReliabilityPolicy.RELIABLE))
        if self.use_action:
            from nav2_msgs.action import NavigateToPose
            from rclpy.action import ActionClient

            self.action_client = ActionClient(node, NavigateToPose, p.navigate_action)
        else:
            from action_msgs.msg import GoalStatusArray
            from action_msgs.srv import CancelGoal

            base = p.navigate_action.rstrip("/")
            self.goal_pub = node.create_publisher(PoseStamped, p.goal_topic, 10)
            self._status_topic = f"{base}/_action/status"
            node.create_subscription(GoalStatusArray, self._status_topic, self._on_status, latched)
            self.cancel_client = node.create_client(CancelGoal, f"{base}/_action/cancel_goal")
        super().connect()

    # ------------------------------------------------------------------ plumbing
    def _on_map(self, msg: Any) -> None:
        o = msg.info.origin
        oyaw = yaw_from_quaternion(o.orientation.x, o.orientation.y, o.orientation.z, o.orientation.w)
        self._take_map(msg.info.width, msg.info.height, msg.info.resolution, (o.position.x, o.position.y, oyaw),
                       memoryview(msg.data).cast("B"), msg.header.frame_id, stamp_s(msg.header.stamp))

    def _on_odom(self, msg: Any) -> None:
        q = msg.pose.pose.orientation
        self._take_odom(Pose(msg.pose.pose.position.x, msg.pose.pose.position.y,
                             yaw_from_quaternion(q.x, q.y, q.z, q.w)))

    def _on_tf(self, msg: Any) -> None:
        for t in msg.transforms:
            tr, q = t.transform.translation, t.transform.rotation
            self.tf.set(t.header.frame_id, t.child_frame_id,
                        Pose(float(tr.x), float(tr.y), yaw_from_quaternion(q.x, q.y, q.z, q.w)))

    def _on_image(self, msg: Any) -> None:
        self._take_image(msg.width, msg.height, msg.encoding, msg.step, bytes(msg.data), stamp_s(msg.header.stamp))

    def _on_status(self, msg: Any) -> None:
        with self._status_lock:
            for st in msg.status_list:
                gid = bytes(st.goal_info.goal_id.uuid)
                self._status[gid] = (int(st.status), stamp_s(st.goal_info.stamp))

    def _subscribe_camera(self) -> None:
        from rclpy.qos import qos_profile_sensor_data
        from sensor_msgs.msg import Image

        if self._image_sub is None:
            self._image_sub = self.node.create_subscription(Image, self.p.camera_topic, self._on_image,
                                                            qos_profile_sensor_data)

    def _is_shutdown(self) -> bool:
        return self.stopping.is_set()

    def _use_sim_time(self) -> bool:
        return bool(self.node.get_parameter("use_sim_time").value)

    def _ros_now(self) -> float:
        return float(self.node.get_clock().now().nanoseconds) * 1e-9

    def _tf_pose(self) -> Pose | None:
        return self.tf.lookup(self.p.global_frame, self.p.base_frame)

    def _publish_w(self, w: float) -> None:
        from geometry_msgs.msg import Twist

        t = Twist()
        t.angular.z = float(w)
        self.cmd_pub.publish(t)

    def _server_ready(self, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and not self.stopping.is_set():
            if self.use_action:
                if self.action_client.wait_for_server(timeout_sec=0.2):
                    return True
            elif (self.node.count_publishers(self._status_topic) > 0
                  and self.cancel_client.wait_for_service(timeout_sec=0.2)
                  and self.node.count_subscribers(self.p.goal_topic) > 0):
                return True
            time.sleep(0.05)
        return False

    def _pose_msg(self, x: float, y: float, yaw: float) -> Any:
        from geometry_msgs.msg import PoseStamped

        ps = PoseStamped()
        ps.header.frame_id = self.p.global_frame
        ps.header.stamp = self.node.get_clock().now().to_msg()
        ps.pose.position.x, ps.pose.position.y = x, y
        o = ps.pose.orientation
        o.x, o.y, o.z, o.w = quaternion_from_yaw(yaw)
        return ps

    def _send_goal(self, x: float, y: float, yaw: float) -> Any:
        g = _Goal(time.monotonic())
        self._last_goal = g
        if self.use_action:
            from nav2_msgs.action import NavigateToPose

            goal = NavigateToPose.Goal()
            goal.pose = self._pose_msg(x, y, yaw)

            def on_feedback(msg: Any) -> None:
                g.feedback = msg.feedback

            g.send_future = self.action_client.send_goal_async(goal, feedback_callback=on_feedback)
        else:
            with self._status_lock:
                self._known_ids = set(self._status)
            self.goal_pub.publish(self._pose_msg(x, y, yaw))
        return g

    def _goal_state(self, g: _Goal) -> GoalState:
        if self.use_action:
            return self._action_state(g)
        return self._topic_state(g)

    def _action_state(self, g: _Goal) -> GoalState:
        if g.handle is None:
            if not g.send_future.done():
                return GoalState(None)
            g.handle = g.send_future.result()
            if not g.handle.accepted:
                return GoalState("rejected", "REJECTED", "the goal was not accepted")
            g.result_future = g.handle.get_result_async()
        if not g.result_future.done():
            return GoalState(None)
        res = g.result_future.result()
        status = int(res.status)
        reason = status_reason(status) or "no_path"
        code = int(getattr(res.result, "error_code", 0))
        text = str(getattr(res.result, "error_msg", ""))
        if code:
            text = f"error_code {code}" + (f": {text}" if text else "")
        return GoalState(reason, STATUS_NAMES.get(status, str(status)), text)

    def _topic_state(self, g: _Goal) -> GoalState:
        with self._status_lock:
            if g.goal_id is None:
                new = [gid for gid in self._status if gid not in self._known_ids]
                if new:
                    g.goal_id = max(new, key=lambda gid: self._status[gid][1])
            status = self._status.get(g.goal_id, (STATUS_ACCEPTED, 0.0))[0] if g.goal_id else None
        if status is None:
            if time.monotonic() - g.sent_wall > self.p.goal_accept_timeout_s:
                return GoalState("rejected", "NOT ACCEPTED",
                                 f"no goal appeared on {self._status_topic} in {self.p.goal_accept_timeout_s:g} s")
            return GoalState(None)
        g.status = status
        reason = status_reason(status) if status != STATUS_UNKNOWN else None
        return GoalState(reason, STATUS_NAMES.get(status, str(status)), "")

    def _cancel_goal(self, g: _Goal) -> None:
        if g.cancel_sent:
            return
        g.cancel_sent = True
        if self.use_action:
            if g.handle is not None and g.handle.accepted:
                g.handle.cancel_goal_async()
            return
        from action_msgs.srv import CancelGoal

        req = CancelGoal.Request()
        if g.goal_id is not None:
            req.goal_info.goal_id.uuid = list(g.goal_id)
        self.cancel_client.call_async(req)  # an empty goal info cancels every goal

    def navigate(self, x: float, y: float, yaw: float | None = None, monitor: Any = None) -> Any:
        """As the base class; a goal in flight when the node stops (Ctrl-C, SIGTERM) is cancelled."""
        try:
            return super().navigate(x, y, yaw, monitor)
        except Shutdown:
            self.cancel_current()
            raise

    def cancel_current(self) -> None:
        g = self._last_goal
        if g is not None:
            try:
                self._cancel_goal(g)
            except Exception:
                pass
