"""``vlmexplore ros``: the paper's loop (the same FrontierLoop and selector objects as in the
simulator) over a ``RosRobot``, run by the live runner (:func:`vlmexplore.runner.live.run_live`).

This module is the ROS 1 plumbing only: the node, its private parameters (one system: the
fields of :class:`~vlmexplore.ros.robot.RosRobotParams`, each ``~name``, most also a flag), the marker publisher (``~markers``, latched) and the ``~resume`` subscriber
(``std_msgs/Bool``: False holds before the next goal, True resumes, as explore_lite's ROS 2 port).
The episode, its files (``decisions.jsonl``, ``markers.jsonl``, ``trajectory.csv``, ``map.png``,
``config.yaml``, ``result.json``), the return to start and the exit status are the live
runner's. Exit status: 0 when exploration ended (``complete``, a limit), 1 for ``stuck``,
``rejected`` or ``error``, 2 for a setup problem (no map, no TF, no move_base: one log line
saying what to check), 130 on Ctrl-C.
"""

from __future__ import annotations

import sys
from dataclasses import asdict
from pathlib import Path
from typing import Any

from vlmexplore.core.errors import UserError
from vlmexplore.runner.live import LiveRun, RunSpec, run_live
from vlmexplore.runner.outdir import check_out_dir


def param_defaults(cfg: Any, params_class: type) -> dict[str, Any]:
    """Every parameter of an explorer node (the fields of ``params_class``) with its default; the
    stuck checks and the turn rate default to the config's."""
    return asdict(params_class(progress_window_s=cfg.nav.progress_window_s, progress_min_m=cfg.nav.progress_min_m,
                               goal_timeout_s=cfg.nav.goal_timeout_s, max_yaw_rate=cfg.sim.max_yaw_rate_rps))


def out_dir_for(out: str | None, label: str, force: bool) -> Path:
    """The episode folder: ``out`` or a new one under runs/, checked as ``explore`` checks it."""
    from vlmexplore.runner.episode import new_run_dir

    path = Path(out) if out else new_run_dir(label)
    check_out_dir(path, flag="--out", force=force, kind="episode")
    return path


class RospyLog:
    def __init__(self, rospy: Any) -> None:
        self.rospy = rospy

    def info(self, text: str) -> None:
        self.rospy.loginfo(text)

    def warn(self, text: str) -> None:
        self.rospy.logwarn(text)

    def error(self, text: str) -> None:
        self.rospy.logerr(text)

    def is_shutdown(self) -> bool:
        return bool(self.rospy.is_shutdown())


def run_explorer(spec: RunSpec, flags: dict[str, Any], ros_args: list[str], out: str | None = None,
                 force: bool = False, node_name: str = "vlmexplore_explorer") -> int:
    """``vlmexplore ros``: ``flags`` are the parameters given as flags (None: not given)."""
    from vlmexplore.ros import RosSetupError, require_rospy
    from vlmexplore.ros.convert import parse_ros_args, resolve_params
    from vlmexplore.ros.live_robot import PauseGate
    from vlmexplore.ros.markers import to_marker_array
    from vlmexplore.ros.recorder import RosRecorder, resume_handler, robot_xy
    from vlmexplore.ros.robot import RosRobot, RosRobotParams, RosTimeout, Shutdown
    rospy = require_rospy()
    from std_msgs.msg import Bool
    from visualization_msgs.msg import MarkerArray

    try:
        ros_args = parse_ros_args(list(ros_args))
    except ValueError as exc:
        raise UserError(str(exc)) from None
    cfg = spec.config()
    path = out_dir_for(out, f"ros-{spec.selector}", force)

    rospy.init_node(node_name, argv=[sys.argv[0], *ros_args])
    try:
        params = resolve_params(param_defaults(cfg, RosRobotParams), flags, lambda n, d: rospy.get_param("~" + n, d))
    except ValueError as exc:
        raise UserError(str(exc)) from None
    gate = PauseGate()
    robot = RosRobot(RosRobotParams(**params), gate)
    marker_pub = rospy.Publisher(params["marker_topic"], MarkerArray, queue_size=10, latch=True)
    frame = params["global_frame"]

    rec = RosRecorder(out_dir=path, publish=lambda specs: marker_pub.publish(
        to_marker_array(specs, frame, rospy.get_rostime())), loginfo=rospy.loginfo, robot_xy=robot_xy(robot))

    if params["start_paused"]:
        gate.set(False)
    rospy.Subscriber(params["resume_topic"], Bool, resume_handler(gate, rospy.loginfo), queue_size=10)
    node = RospyLog(rospy)
    try:
        robot.connect()
    except RosSetupError as exc:
        rospy.logerr(str(exc))
        raise
    except Shutdown:
        return 130
    run = LiveRun(spec, cfg, path, node, rospy.get_name(), params, world="ros", server="move_base",
                  server_param="~move_base_action", return_to_start=params["return_to_start"],
                  interrupts=(Shutdown, KeyboardInterrupt), known_errors=(RosTimeout,),
                  on_rule=[lambda rule: gate.on_resume.append(rule.restart_stall_clock)])
    rospy.loginfo(f"exploring with {spec.selector} ({spec.preset} preset); markers on "
                  f"{rospy.resolve_name(params['marker_topic'])}, pause/resume on "
                  f"{rospy.resolve_name(params['resume_topic'])}")
    return run_live(run, robot, rec)
