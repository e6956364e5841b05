"""``vlmexplore ros`` (the explorer node) and ``vlmexplore ros-sim`` (the simulated robot node).

Both accept ROS arguments after the flags (``name:=value`` remappings, ``_param:=value`` private
parameters). A flag, when given, wins over the private parameter ``~name``, which wins over the
default. rospy is imported only when a command runs: without ROS, each prints one line saying how
to install it.
"""

from __future__ import annotations

import argparse
from typing import Any

from vlmexplore.commands.args import add_config_args, add_vlm_args, config_overrides
from vlmexplore.runner.registry import SELECTORS


def _ros_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("ros_args", nargs="*", metavar="NAME:=VALUE",
                   help="ROS remappings and private parameters, e.g. map:=/rtabmap/grid_map _speedup:=10")


def run_spec(args: argparse.Namespace) -> Any:
    """The run an explorer command asks for (``--set`` then the ``--vlm-*`` flags as overrides)."""
    from vlmexplore.runner.live import RunSpec

    return RunSpec(method="frontier", selector=args.selector, preset=args.preset, seed=args.seed,
                   config_file=args.config_file, overrides=config_overrides(args), max_distance=args.max_distance)


def sim_options(args: argparse.Namespace) -> Any:
    from vlmexplore.ros.sim_core import SimOptions

    return SimOptions(preset=args.preset, config_file=args.config_file, overrides=list(args.overrides),
                      seed=args.seed, random_start=bool(getattr(args, "random_start", False)), start=args.start,
                      out=args.out, node_name=args.node_name)


def flags_of(args: argparse.Namespace, names: list[str]) -> dict[str, Any]:
    """The parameters given as flags (None where the flag was not given)."""
    return {k: getattr(args, k, None) for k in names}


ROS_FLAGS = ["map_topic", "odom_topic", "camera_topic", "cmd_vel_topic", "move_base_action", "global_frame",
             "base_frame", "marker_topic", "resume_topic", "map_timeout_s", "tf_timeout_s", "server_timeout_s",
             "return_to_start", "start_paused"]
SIM_FLAGS = ["world", "speedup", "goal_mode", "camera_hz"]


def cmd_ros(args: argparse.Namespace) -> int:
    from vlmexplore.ros.explorer_node import run_explorer

    return run_explorer(run_spec(args), flags_of(args, ROS_FLAGS), list(args.ros_args), out=args.out,
                        force=args.force, node_name=args.node_name)


def cmd_ros_sim(args: argparse.Namespace) -> int:
    from vlmexplore.ros.sim_node import run_sim

    return run_sim(sim_options(args), flags_of(args, SIM_FLAGS), list(args.ros_args))


def add_explorer_args(p: argparse.ArgumentParser, node_name: str) -> None:
    """The flags of both explorer commands (ros, ros2): what to run and where to write it."""
    p.add_argument("--selector", default="nearest", choices=sorted(SELECTORS), help="frontier selector")
    add_config_args(p, seed_help="seed of the selector's random draws", random_start_help=None)
    add_vlm_args(p)
    p.add_argument("--out", default=None, help="episode folder (default: a new folder under runs/)")
    p.add_argument("--force", action="store_true", help="overwrite an existing episode folder")
    p.add_argument("--node-name", default=node_name, help="ROS node name")


def add_run_flags(g: Any) -> None:
    g.add_argument("--return-to-start", dest="return_to_start", action="store_const", const=True, default=None,
                   help="drive back to the start pose when exploration ends")
    g.add_argument("--start-paused", dest="start_paused", action="store_const", const=True, default=None,
                   help="wait for True on the resume topic before the first goal")


def add_sim_args(s: argparse.ArgumentParser, server: str, node_name: str) -> None:
    """The flags of both simulator commands (ros-sim, ros2-sim)."""
    s.add_argument("--world", dest="world", default=None, help="catalogue name, generated spec or map file")
    add_config_args(s, seed_help="seed of the simulation (and of the start pose with --random-start)",
                    max_distance=False)
    s.add_argument("--start", default=None, metavar="X,Y[,YAW]",
                   help="start pose (default: the world's start, as 'vlmexplore worlds show' prints it)")
    s.add_argument("--speedup", dest="speedup", type=float, default=None,
                   help="simulated seconds per wall second (1); /clock is published")
    s.add_argument("--goal-mode", dest="goal_mode", default=None, choices=["navigate", "reject", "abort"],
                   help=f"what the {server} server does with goals (navigate)")
    s.add_argument("--camera-hz", dest="camera_hz", type=float, default=None,
                   help="images per simulated second while subscribed (1)")
    s.add_argument("--out", default=None, help="folder for sim_result.json (true coverage) and trajectory.csv")
    s.add_argument("--node-name", default=node_name, help="ROS node name")


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("ros", help="run the explorer as a ROS 1 node (map, TF, move_base, RViz markers)")
    add_explorer_args(p, "vlmexplore_explorer")
    g = p.add_argument_group("ROS names and waits (each also a private parameter ~NAME)")
    g.add_argument("--map-topic", dest="map_topic", default=None, help="nav_msgs/OccupancyGrid (default /map)")
    g.add_argument("--odom-topic", dest="odom_topic", default=None, help="nav_msgs/Odometry fallback (/odom)")
    g.add_argument("--camera-topic", dest="camera_topic", default=None,
                   help="sensor_msgs/Image rgb8/bgr8 (/camera/rgb/image_raw)")
    g.add_argument("--cmd-vel-topic", dest="cmd_vel_topic", default=None, help="geometry_msgs/Twist (/cmd_vel)")
    g.add_argument("--move-base-action", dest="move_base_action", default=None, help="action name (move_base)")
    g.add_argument("--global-frame", dest="global_frame", default=None, help="map frame (map)")
    g.add_argument("--base-frame", dest="base_frame", default=None, help="robot frame (base_link)")
    g.add_argument("--marker-topic", dest="marker_topic", default=None, help="MarkerArray topic (~markers)")
    g.add_argument("--resume-topic", dest="resume_topic", default=None, help="std_msgs/Bool pause/resume (~resume)")
    g.add_argument("--map-timeout", dest="map_timeout_s", type=float, default=None, help="seconds (30)")
    g.add_argument("--tf-timeout", dest="tf_timeout_s", type=float, default=None, help="seconds (10)")
    g.add_argument("--server-timeout", dest="server_timeout_s", type=float, default=None, help="seconds (30)")
    add_run_flags(g)
    _ros_args(p)
    p.set_defaults(func=cmd_ros)

    s = sub.add_parser("ros-sim", help="serve the simulated robot over ROS 1 (map, TF, odom, camera, move_base)")
    add_sim_args(s, "move_base", "vlmexplore_sim")
    _ros_args(s)
    s.set_defaults(func=cmd_ros_sim)
