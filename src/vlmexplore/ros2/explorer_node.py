"""``vlmexplore ros2``: the paper's loop on a ROS 2 robot with Nav2, run by the live runner
(:func:`vlmexplore.runner.live.run_live`, the same runner as the simulator's and the ROS 1 node).

This module is the ROS 2 plumbing only: the node and its declared parameters (the fields of
:class:`~vlmexplore.ros2.robot.Ros2RobotParams`, one system; ``--ros-args -p
name:=value`` or ``--params-file``), the marker publisher (``explore/markers``, TRANSIENT_LOCAL)
and the ``explore/resume`` subscriber (``std_msgs/Bool``, as explore_lite's ROS 2 port: False holds
before the next goal, True resumes). Files, terminations and exit status are those of the ROS 1
node: 0 when exploration ended, 1 for ``stuck``/``rejected``/``error``, 2 for a setup problem (one
log line naming the missing topic or server and the parameter to check), 130 on Ctrl-C or SIGTERM.
"""

from __future__ import annotations

from typing import Any

from vlmexplore.core.errors import UserError
from vlmexplore.runner.live import LiveRun, RunSpec, run_live


def run_explorer(spec: RunSpec, flags: dict[str, Any], ros_args: list[str], out: str | None = None,
                 force: bool = False, node_name: str = "vlmexplore_explorer") -> int:
    """``vlmexplore ros2``: ``flags`` are the parameters given as flags (None: not given)."""
    from vlmexplore.ros import RosSetupError
    from vlmexplore.ros.explorer_node import out_dir_for, param_defaults
    from vlmexplore.ros.live_robot import PauseGate, RosTimeout, Shutdown
    from vlmexplore.ros.markers import to_marker_array
    from vlmexplore.ros.recorder import RosRecorder, resume_handler, robot_xy
    from vlmexplore.ros2 import have_nav2_msgs, require_rclpy, require_tf2_msgs
    from vlmexplore.ros2.node import Ros2Node
    from vlmexplore.ros2.robot import GOAL_INTERFACES, Ros2Robot, Ros2RobotParams

    require_rclpy()
    require_tf2_msgs()
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Bool
    from visualization_msgs.msg import MarkerArray

    cfg = spec.config()
    path = out_dir_for(out, f"ros2-{spec.selector}", force)
    rn = Ros2Node(node_name, list(ros_args))
    try:
        params = rn.declare(param_defaults(cfg, Ros2RobotParams), flags)
        mode = params["goal_interface"]
        if mode not in GOAL_INTERFACES:
            raise UserError(f"goal_interface must be one of {', '.join(GOAL_INTERFACES)}, got {mode!r}")
        nav2 = have_nav2_msgs()
        if mode == "action" and not nav2:
            raise UserError("goal_interface is 'action' but nav2_msgs is not installed; run: vlmexplore "
                            "ros2-interfaces (or set goal_interface:=topic)")
        use_action = mode == "action" or (mode == "auto" and nav2)
        node = rn.node
        if not use_action:
            rn.info(f"goals on {params['goal_topic']}, followed on {params['navigate_action']}/_action/status"
                    + ("" if mode == "topic" else " (nav2_msgs is not installed)"))
        gate = PauseGate()
        robot = Ros2Robot(node, Ros2RobotParams(**params), rn.stopping, gate, use_action)
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                             reliability=ReliabilityPolicy.RELIABLE)
        marker_pub = node.create_publisher(MarkerArray, params["marker_topic"], latched)
        frame = params["global_frame"]

        rec = RosRecorder(out_dir=path, publish=lambda specs: marker_pub.publish(
            to_marker_array(specs, frame, node.get_clock().now().to_msg())), loginfo=rn.info, robot_xy=robot_xy(robot))

        if params["start_paused"]:
            gate.set(False)
        node.create_subscription(Bool, params["resume_topic"], resume_handler(gate, rn.info), 10)
        rn.start()
        try:
            robot.connect()
        except RosSetupError as exc:
            rn.error(str(exc))
            raise
        except Shutdown:
            return 130
        run = LiveRun(spec, cfg, path, rn, node.get_fully_qualified_name(), params, world="ros2",
                      server="navigate_to_pose", server_param="the navigate_action parameter",
                      return_to_start=params["return_to_start"], interrupts=(Shutdown, KeyboardInterrupt),
                      known_errors=(RosTimeout,), on_rule=[lambda rule: gate.on_resume.append(rule.restart_stall_clock)])
        rn.info(f"exploring with {spec.selector} ({spec.preset} preset); markers on "
                f"{node.resolve_topic_name(params['marker_topic'])}, pause/resume on "
                f"{node.resolve_topic_name(params['resume_topic'])}")
        return run_live(run, robot, rec)
    finally:
        rn.close()
