"""ROS 1 nodes: the explorer over real topics/actions (``vlmexplore ros``) and a simulated robot
behind the same topics (``vlmexplore ros-sim``). See docs/ros.md.

rospy is optional and imported lazily, only inside this package: the rest of vlmexplore installs
and runs without ROS. Shared with the ROS 2 nodes (:mod:`vlmexplore.ros2`) and ROS-free:
``convert`` (message fields, controllers), ``markers.build_specs``, ``live_robot`` (the Robot port's
logic over any client library), ``recorder`` (markers per decision) and ``sim_core`` (the
simulator behind ROS).
"""

from __future__ import annotations

import importlib
import sys
from types import ModuleType

from vlmexplore.core.errors import UserError

INSTALL_HINT = (
    "install ROS 1 from Debian (sudo bash .ci/system-packages, or apt-get install ros-core python3-rospy "
    "python3-nav-msgs python3-sensor-msgs python3-geometry-msgs python3-visualization-msgs python3-tf2-ros "
    "python3-actionlib python3-move-base-msgs) and run vlmexplore from a venv made with "
    "'/usr/bin/python3 -m venv --system-site-packages .venv-ros && .venv-ros/bin/pip install -e .' (docs/ros.md)"
)


class RosSetupError(UserError):
    """A ROS setup problem found at startup (no map, no TF, no navigation server, ...): one line, exit 2."""


def require_rospy() -> ModuleType:
    """Import rospy (and the message packages the nodes use) or raise a one-line UserError."""
    try:
        rospy = importlib.import_module("rospy")
        for name in ("actionlib", "move_base_msgs.msg", "nav_msgs.msg", "sensor_msgs.msg", "tf2_ros",
                     "visualization_msgs.msg"):
            importlib.import_module(name)
    except ImportError as exc:
        raise UserError(
            f"ROS 1 is not importable from {sys.executable} ({exc}); {INSTALL_HINT}"
        ) from None
    return rospy
