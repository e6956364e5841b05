"""The ROS-free parts of the ROS 2 layer (always run): the TF chain, action status -> NavResult
reasons, the pause gate, the interface build's path rewriting, and the commands' one-line
message where rclpy is missing."""

from __future__ import annotations

import importlib.util
import math
import subprocess
import sys
from pathlib import Path

import pytest

from vlmexplore.commands.main import main
from vlmexplore.core.ports import Pose
from vlmexplore.ros.live_robot import PauseGate
from vlmexplore.ros2 import build_interfaces
from vlmexplore.ros2.robot import (
    STATUS_ABORTED,
    STATUS_CANCELED,
    STATUS_EXECUTING,
    STATUS_SUCCEEDED,
    status_reason,
)
from vlmexplore.ros2.tf import FrameTree


def test_frame_tree_composes_map_odom_base_link():
    tree = FrameTree()
    assert tree.lookup("map", "base_link") is None
    tree.set("map", "odom", Pose(1.0, 2.0, math.pi / 2))
    tree.set("/odom", "base_link", Pose(1.0, 0.0, math.pi / 2))  # a leading slash names the same frame
    p = tree.lookup("map", "base_link")
    assert p is not None and (p.x, p.y) == pytest.approx((1.0, 3.0)) and p.yaw == pytest.approx(math.pi)
    assert tree.lookup("odom", "base_link") == Pose(1.0, 0.0, math.pi / 2)
    assert tree.lookup("map", "map") == Pose(0.0, 0.0, 0.0)
    assert tree.lookup("base_link", "map") is None  # only up the tree
    tree.set("odom", "base_link", Pose(0.0, 0.0, 0.0))  # the latest transform wins
    assert tree.lookup("map", "base_link") == Pose(1.0, 2.0, math.pi / 2)
    tree.set("a", "b", Pose(0, 0, 0))
    tree.set("b", "a", Pose(0, 0, 0))  # a loop ends the walk
    assert tree.lookup("map", "a") is None


def test_action_status_maps_to_nav_reasons():
    assert status_reason(STATUS_SUCCEEDED) == "reached"
    assert status_reason(STATUS_ABORTED) == "no_path"
    assert status_reason(STATUS_CANCELED) == "cancelled"
    assert status_reason(STATUS_EXECUTING) is None


def test_pause_gate_restarts_listeners_only_on_a_real_resume():
    gate, calls = PauseGate(), []
    gate.on_resume.append(lambda: calls.append(1))
    assert gate.set(True) is False and calls == []  # not paused: nothing to resume
    assert gate.set(False) is True and gate.paused.is_set()
    assert gate.set(False) is False
    assert gate.set(True) is True and not gate.paused.is_set() and calls == [1]


def test_exported_cmake_paths_point_at_this_environment(tmp_path: Path):
    import sysconfig

    import numpy

    d = tmp_path / "share" / "geometry_msgs" / "cmake"
    d.mkdir(parents=True)
    text = ('set_target_properties(x PROPERTIES INTERFACE_INCLUDE_DIRECTORIES '
            '"/opt/python/cp311-cp311/include/python3.11;'
            '/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include;${_IMPORT_PREFIX}/include")\n')
    (d / "export_geometry_msgs__rosidl_generator_pyExport.cmake").write_text(text)
    (d / "other.cmake").write_text("unchanged\n")
    assert build_interfaces.fix_exported_paths(tmp_path) == 1
    out = (d / "export_geometry_msgs__rosidl_generator_pyExport.cmake").read_text()
    assert "/opt/python" not in out
    assert f'"{sysconfig.get_paths()["include"]};{numpy.get_include()};${{_IMPORT_PREFIX}}/include"' in out
    assert build_interfaces.fix_exported_paths(tmp_path) == 0  # once


def test_the_shipped_interfaces_are_named_as_upstream():
    from importlib import resources

    root = resources.files("vlmexplore.ros2") / "interfaces"
    action = (root / "nav2_msgs" / "action" / "NavigateToPose.action").read_text()
    goal, result, feedback = action.split("---\n")
    assert "geometry_msgs/PoseStamped pose" in goal and "uint16 error_code" in result
    assert "float32 distance_remaining" in feedback
    assert (root / "tf2_msgs" / "msg" / "TFMessage.msg").read_text().strip() == \
        "geometry_msgs/TransformStamped[] transforms"
    for pkg in ("nav2_msgs", "tf2_msgs"):
        assert f"<name>{pkg}</name>" in (root / pkg / "package.xml").read_text()
        assert f"project({pkg})" in (root / pkg / "CMakeLists.txt").read_text()


@pytest.mark.skipif(importlib.util.find_spec("rclpy") is not None, reason="rclpy is importable here")
@pytest.mark.parametrize("command", ["ros2", "ros2-sim"])
def test_ros2_commands_without_rclpy_say_how_to_install_in_one_line(command, capsys):
    assert main([command]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert 'pip install "vlmexplore[ros2]"' in err and "vlmexplore ros2-interfaces" in err


@pytest.mark.skipif(importlib.util.find_spec("ament_cmake") is not None or
                    (Path(sys.prefix) / "share" / "ament_cmake").is_dir(), reason="the ROS 2 tools are installed")
def test_interface_build_without_the_tools_says_what_to_install(capsys):
    assert main(["ros2-interfaces"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and 'pip install "vlmexplore[ros2]"' in err


def test_nothing_outside_the_adapters_imports_a_ros_client():
    code = ("import sys, vlmexplore.commands.main, vlmexplore.runner.episode, vlmexplore.runner.live, "
            "vlmexplore.ros.live_robot, vlmexplore.ros.recorder, vlmexplore.ros.sim_core, vlmexplore.ros2.tf;"
            "bad = [m for m in sys.modules if m.split('.')[0] in ('rospy', 'rclpy', 'nav2_msgs', 'tf2_msgs', "
            "'tf2_ros', 'actionlib')]; print(bad); sys.exit(1 if bad else 0)")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stdout + res.stderr
