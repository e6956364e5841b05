"""``vlmexplore ros2`` (the explorer on a ROS 2 / Nav2 robot), ``vlmexplore ros2-sim`` (the
simulator behind the same interfaces) and ``vlmexplore ros2-interfaces`` (generate nav2_msgs and
tf2_msgs into this environment).

Node parameters come after ``--ros-args`` as in every ROS 2 program (``-p name:=value``,
``--params-file FILE.yaml``, ``-r from:=to``); the flags that are also parameters win over them.
rclpy is imported only when a command runs: without it, each prints one line saying how to
install it.
"""

from __future__ import annotations

import argparse

from vlmexplore.commands.ros import (
    add_explorer_args,
    add_run_flags,
    add_sim_args,
    flags_of,
    run_spec,
    sim_options,
)


def _ros_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--ros-args", dest="ros_args", nargs=argparse.REMAINDER, default=[], metavar="ARG",
                   help="ROS 2 arguments, last: -p name:=value, --params-file FILE.yaml, -r from:=to")


def cmd_ros2(args: argparse.Namespace) -> int:
    from vlmexplore.ros2.explorer_node import run_explorer

    return run_explorer(run_spec(args), flags_of(args, ["return_to_start", "start_paused"]), list(args.ros_args),
                        out=args.out, force=args.force, node_name=args.node_name)


def cmd_ros2_sim(args: argparse.Namespace) -> int:
    from vlmexplore.ros2.sim_node import run_sim

    return run_sim(sim_options(args), flags_of(args, ["world", "speedup", "goal_mode", "camera_hz"]),
                   list(args.ros_args))


def cmd_ros2_interfaces(args: argparse.Namespace) -> int:
    from vlmexplore.ros2.build_interfaces import main

    return main(force=args.force)


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("ros2", help="run the explorer as a ROS 2 node (map, TF, Nav2 navigate_to_pose, markers)")
    add_explorer_args(p, "vlmexplore_explorer")
    add_run_flags(p)
    _ros_args(p)
    p.set_defaults(func=cmd_ros2)

    s = sub.add_parser("ros2-sim", help="serve the simulated robot over ROS 2 (map, TF, odom, camera, "
                                        "navigate_to_pose)")
    add_sim_args(s, "navigate_to_pose", "vlmexplore_sim")
    _ros_args(s)
    s.set_defaults(func=cmd_ros2_sim)

    i = sub.add_parser("ros2-interfaces", help="generate and install nav2_msgs and tf2_msgs into this environment")
    i.add_argument("--force", action="store_true", help="rebuild even when they import already")
    i.set_defaults(func=cmd_ros2_interfaces)
