"""The ROS-free half of the ROS layer (runs without ROS): message fields <-> our types, the rotate
controller, the stuck checks, action states, parameters, markers, and the CLI without rospy."""

import importlib.util
import math

import numpy as np
import pytest

from fakes.worlds import frontier
from vlmexplore.commands.main import main
from vlmexplore.core.grid import OccupancyGrid
from vlmexplore.ros import convert
from vlmexplore.ros.markers import DELETEALL, build_specs, summary


def test_occupancy_fields_keep_row_zero_at_the_origin_and_threshold_probabilities():
    # 2 rows x 3 cols; row 0 is the lowest y in nav_msgs and in our grid: no flip.
    data = [0, 100, -1, 10, 70, 50]
    g = convert.grid_from_fields(3, 2, 0.1, (1.0, 2.0, 0.0), data, occupied_threshold=65, free_threshold=25)
    assert g.data.dtype == np.int8
    assert g.data.tolist() == [[0, 100, -1], [0, 100, -1]]
    assert g.origin == (1.0, 2.0, 0.0) and g.resolution == 0.1
    # cell (row 1, col 1) holds world point (1.15, 2.15)
    assert g.world_to_cell(1.15, 2.15) == (1, 1)


def test_occupancy_fields_accept_bytes_and_reject_wrong_sizes():
    raw = np.array([-1, 0, 100, 99], dtype=np.int8).tobytes()
    g = convert.grid_from_fields(2, 2, 0.05, (0.0, 0.0, 0.0), raw)
    assert g.data.tolist() == [[-1, 0], [100, 100]]
    with pytest.raises(ValueError, match="expected 3 x 2"):
        convert.grid_from_fields(3, 2, 0.05, (0.0, 0.0, 0.0), [0, 0, 0])
    with pytest.raises(ValueError):
        convert.grid_from_fields(2, 2, 0.0, (0.0, 0.0, 0.0), [0, 0, 0, 0])


def test_grid_round_trips_through_message_fields():
    rng = np.random.default_rng(0)
    data = rng.choice(np.array([-1, 0, 100], dtype=np.int8), size=(7, 5))
    g = OccupancyGrid(data, 0.05, (-3.0, 4.5, 0.0))
    f = convert.grid_to_fields(g)
    back = convert.grid_from_fields(f["width"], f["height"], f["resolution"], f["origin"], f["data"])
    assert np.array_equal(back.data, g.data) and back.origin == g.origin


@pytest.mark.parametrize("yaw", [0.0, 0.7, -2.5, math.pi - 1e-6])
def test_quaternion_yaw_round_trip(yaw):
    assert convert.yaw_from_quaternion(*convert.quaternion_from_yaw(yaw)) == pytest.approx(yaw, abs=1e-9)


def test_images_rgb_bgr_mono_with_row_padding():
    h, w = 2, 3
    rgb = np.arange(h * w * 3, dtype=np.uint8).reshape(h, w, 3)
    step = w * 3 + 2  # padded rows
    padded = np.zeros((h, step), dtype=np.uint8)
    padded[:, : w * 3] = rgb.reshape(h, -1)
    out = convert.image_from_fields(w, h, "rgb8", step, padded.tobytes())
    assert np.array_equal(out, rgb)
    bgr = rgb[:, :, ::-1].copy()
    assert np.array_equal(convert.image_from_fields(w, h, "bgr8", w * 3, bgr.tobytes()), rgb)
    mono = convert.image_from_fields(w, h, "mono8", w, rgb[:, :, 0].copy().tobytes())
    assert mono.shape == (h, w, 3) and np.array_equal(mono[:, :, 2], rgb[:, :, 0])
    with pytest.raises(ValueError, match="unsupported"):
        convert.image_from_fields(w, h, "32FC1", w * 4, b"\0" * (w * h * 4))
    with pytest.raises(ValueError, match="too short"):
        convert.image_from_fields(w, h, "rgb8", w * 3, b"\0" * 5)


def _simulate_turn(angle, yaw0=3.0, dt=0.05, lag_steps=1):
    """A base that applies each command one step late; returns (turned, steps, commands)."""
    ctl = convert.RotateController(angle)
    yaw, pending, cmds = yaw0, [0.0] * lag_steps, []
    for step in range(2000):
        w = ctl.update(yaw)
        if w is None:
            return ctl.turned, step, cmds
        cmds.append(w)
        pending.append(w)
        yaw = convert.wrap_angle(yaw + pending.pop(0) * dt)
    raise AssertionError("turn never finished")


@pytest.mark.parametrize("angle", [math.radians(40), -math.radians(40), math.radians(350)])
def test_rotate_controller_reaches_the_angle_across_the_wrap_and_slows_down(angle):
    turned, steps, cmds = _simulate_turn(angle)
    assert turned == pytest.approx(angle, abs=math.radians(1.0))
    assert max(abs(c) for c in cmds) == pytest.approx(0.6)
    assert abs(cmds[-1]) < 0.6  # slowed down inside the last 10 degrees
    assert all(c * angle > 0 for c in cmds)  # never turned back


def test_progress_watch_is_the_papers_stuck_check():
    w = convert.ProgressWatch(t0=0.0, x0=0.0, y0=0.0, window_s=60, min_m=0.1, timeout_s=300)
    assert w.check(30.0, 0.05, 0.0) is None
    assert w.check(61.0, 0.05, 0.0) == "no_progress"
    w = convert.ProgressWatch(t0=0.0, x0=0.0, y0=0.0)
    t = 0.0
    for k in range(1, 6):  # 0.5 m per minute: progress, until the goal timeout
        t = 60.0 * k
        assert w.check(t, 0.5 * k, 0.0) is None
    assert w.check(301.0, 3.0, 0.0) == "timeout"


def test_move_base_states_map_to_nav_reasons():
    assert convert.nav_reason(convert.SUCCEEDED) == "reached"
    assert convert.nav_reason(convert.ABORTED) == "no_path"
    assert convert.nav_reason(convert.REJECTED) == "rejected"
    assert convert.nav_reason(convert.PREEMPTED) == "cancelled"
    assert convert.nav_reason(convert.RECALLED) == "cancelled"
    assert convert.ACTIVE not in convert.TERMINAL_STATES and convert.REJECTED in convert.TERMINAL_STATES


def test_parameters_flag_then_rosparam_then_default():
    defaults = {"map_topic": "/map", "map_timeout_s": 30.0, "return_to_start": False, "control": 20}
    rosparams = {"map_topic": "/rtabmap/grid_map", "map_timeout_s": 5, "return_to_start": "true"}
    got = convert.resolve_params(defaults, {"map_topic": "/flag_map", "control": None},
                                 lambda n, d: rosparams.get(n, d))
    assert got == {"map_topic": "/flag_map", "map_timeout_s": 5.0, "return_to_start": True, "control": 20}
    assert isinstance(got["map_timeout_s"], float)
    with pytest.raises(ValueError, match="map_timeout_s"):
        convert.resolve_params(defaults, {"map_timeout_s": "soon"}, lambda n, d: d)
    with pytest.raises(ValueError, match="true/false"):
        convert.resolve_params(defaults, {"return_to_start": "maybe"}, lambda n, d: d)
    assert convert.parse_ros_args(["map:=/x", "_speedup:=5"]) == ["map:=/x", "_speedup:=5"]
    with pytest.raises(ValueError, match="name:=value"):
        convert.parse_ros_args(["oops"])


def test_marker_specs_number_each_frontier_and_show_goal_points_blacklist():
    goals = [(1.0, 2.0), (-0.5, 3.25)]
    fs = [frontier(i, g, points=[(g[0] - 0.1, g[1]), (g[0] + 0.1, g[1])], size=25) for i, g in enumerate(goals)]
    specs = build_specs(fs, (1.0, 2.0), [(0.0, 0.0)], [(5.0, 5.0), (6.0, 6.0)], "decision 3: chose 0 of 2 (x)",
                        (0.2, 0.3))
    assert specs[0].action == DELETEALL  # earlier labels disappear
    s = summary(specs)
    assert s["labels"] == [{"text": "0", "xy": [1.0, 2.0]}, {"text": "1", "xy": [-0.5, 3.25]}]
    assert s["goal"] == [1.0, 2.0]
    assert s["decision_points"] == [[0.0, 0.0]] and s["blacklist"] == [[5.0, 5.0], [6.0, 6.0]]
    assert s["caption"].startswith("decision 3") and s["frontier_points"] == {"0": 2, "1": 2}
    assert summary(build_specs([], None, [], [])) == {"labels": [], "goal": None, "decision_points": [],
                                                      "blacklist": [], "caption": "", "frontier_points": {}}


@pytest.mark.skipif(importlib.util.find_spec("rospy") is not None, reason="rospy is importable here")
@pytest.mark.parametrize("command", ["ros", "ros-sim"])
def test_ros_commands_without_rospy_say_how_to_install_in_one_line(command, capsys):
    assert main([command]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "rospy" in err and "--system-site-packages" in err and "apt-get install" in err


def test_core_never_imports_ros():
    import subprocess
    import sys

    code = ("import sys, vlmexplore.commands.main, vlmexplore.runner.episode, vlmexplore.methods.frontier_loop, vlmexplore.commands.ros;"
            "bad = [m for m in sys.modules if m.split('.')[0] in ('rospy', 'actionlib', 'tf2_ros')];"
            "print(bad); sys.exit(1 if bad else 0)")
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, timeout=60).returncode == 0
