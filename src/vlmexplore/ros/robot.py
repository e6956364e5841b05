"""``RosRobot``: the Robot port (ports.Robot) over ROS 1 topics, TF and the move_base action.

- map: ``nav_msgs/OccupancyGrid`` on ``map_topic`` (values thresholded to -1/0/100, see convert);
- pose: TF ``global_frame`` -> ``base_frame`` (tf2_ros), falling back to ``nav_msgs/Odometry`` on
  ``odom_topic`` (its pose taken as the map pose) when TF is missing;
- images: ``sensor_msgs/Image`` (rgb8/bgr8) on ``camera_topic``, subscribed on first use;
- rotate: ``geometry_msgs/Twist`` on ``cmd_vel_topic``;
- navigate: ``move_base_msgs/MoveBaseAction`` through actionlib's SimpleActionClient; terminal
  states mapped to NavResult reasons (:func:`vlmexplore.ros.convert.nav_reason`).

The waits, the controllers, the pose sampler and the navigation loop are the ROS-free
:class:`~vlmexplore.ros.live_robot.LiveRobotBase`, shared with the ROS 2 robot.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

from vlmexplore.core.ports import Pose
from vlmexplore.ros.convert import (
    STATE_NAMES,
    TERMINAL_STATES,
    nav_reason,
    quaternion_from_yaw,
    yaw_from_quaternion,
)
from vlmexplore.ros.live_robot import (
    GoalState,
    LiveRobotBase,
    LiveRobotParams,
    PauseGate,
    RosSetupError,
    RosTimeout,
    Shutdown,
)

__all__ = ["RosRobot", "RosRobotParams", "RosSetupError", "RosTimeout", "Shutdown"]


@dataclass
class RosRobotParams(LiveRobotParams):
    move_base_action: str = "move_base"


class RosRobot(LiveRobotBase):
    """The Robot port over ROS 1. Call ``connect()`` after ``rospy.init_node``."""

    server_label = "move_base"
    server_param = "move_base_action"
    p: RosRobotParams

    def __init__(self, params: RosRobotParams | None = None, gate: PauseGate | None = None) -> None:
        import rospy

        super().__init__(params or RosRobotParams(), gate)
        self.rospy = rospy
        self._image_sub: Any = None
        self._tf_buffer: Any = None
        self.client: Any = None
        self.cmd_pub: Any = None

    def info(self, text: str) -> None:
        self.rospy.loginfo(text)

    def warn(self, text: str) -> None:
        self.rospy.logwarn(text)

    def _hint(self, param: str) -> str:
        return "~" + param

    def _resolve(self, name: str) -> str:
        return str(self.rospy.resolve_name(name))

    def connect(self) -> None:
        """Subscribe, then wait (bounded) for the clock, the map, a pose and move_base."""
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
        super().connect()

    # ------------------------------------------------------------------ plumbing
    def _on_map(self, msg: Any) -> None:
        o = msg.info.origin
        oyaw = yaw_from_quaternion(o.orientation.x, o.orientation.y, o.orientation.z, o.orientation.w)
        self._take_map(msg.info.width, msg.info.height, msg.info.resolution, (o.position.x, o.position.y, oyaw),
                       msg.data, msg.header.frame_id, msg.header.stamp.to_sec())

    def _on_odom(self, msg: Any) -> None:
        q = msg.pose.pose.orientation
        self._take_odom(Pose(msg.pose.pose.position.x, msg.pose.pose.position.y,
                             yaw_from_quaternion(q.x, q.y, q.z, q.w)))

    def _on_image(self, msg: Any) -> None:
        self._take_image(msg.width, msg.height, msg.encoding, msg.step, msg.data, msg.header.stamp.to_sec())

    def _subscribe_camera(self) -> None:
        from sensor_msgs.msg import Image

        if self._image_sub is None:
            self._image_sub = self.rospy.Subscriber(self.p.camera_topic, Image, self._on_image, queue_size=1,
                                                    buff_size=2**24)

    def _is_shutdown(self) -> bool:
        return bool(self.rospy.is_shutdown())

    def _use_sim_time(self) -> bool:
        return bool(self.rospy.get_param("/use_sim_time", False))

    def _ros_now(self) -> float:
        return float(self.rospy.get_rostime().to_sec())

    def _tf_pose(self) -> Pose | None:
        import tf2_ros

        try:
            t = self._tf_buffer.lookup_transform(self.p.global_frame, self.p.base_frame, self.rospy.Time(0))
        except (tf2_ros.LookupException, tf2_ros.ConnectivityException, tf2_ros.ExtrapolationException):
            return None
        tr, q = t.transform.translation, t.transform.rotation
        return Pose(float(tr.x), float(tr.y), yaw_from_quaternion(q.x, q.y, q.z, q.w))

    def _publish_w(self, w: float) -> None:
        from geometry_msgs.msg import Twist

        t = Twist()
        t.angular.z = float(w)
        self.cmd_pub.publish(t)

    def _server_ready(self, timeout_s: float) -> bool:
        rospy = self.rospy
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and not rospy.is_shutdown():
            if self.client.wait_for_server(rospy.Duration(0.2)):
                return True
            time.sleep(0.05)
        return False

    def _send_goal(self, x: float, y: float, yaw: float) -> Any:
        from move_base_msgs.msg import MoveBaseGoal

        goal = MoveBaseGoal()
        goal.target_pose.header.frame_id = self.p.global_frame
        goal.target_pose.header.stamp = self.rospy.get_rostime()
        goal.target_pose.pose.position.x = x
        goal.target_pose.pose.position.y = y
        o = goal.target_pose.pose.orientation
        o.x, o.y, o.z, o.w = quaternion_from_yaw(yaw)
        self.client.send_goal(goal)
        return None

    def _goal_state(self, handle: Any) -> GoalState:
        state = self.client.get_state()
        if state not in TERMINAL_STATES:
            return GoalState(None)
        return GoalState(nav_reason(state), STATE_NAMES.get(state, str(state)), self.client.get_goal_status_text())

    def _cancel_goal(self, handle: Any) -> None:
        self.client.cancel_goal()
