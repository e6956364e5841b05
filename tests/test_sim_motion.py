"""Kinematics, swept collisions, navigable area, and the SimRobot ports and records."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vlmexplore.core.config import Config
from vlmexplore.core.ports import MobileBase, Pose, Robot
from vlmexplore.sim.geometry import Geometry, SimError
from vlmexplore.sim.kinematics import Kinematics
from vlmexplore.sim.robot import SimRobot
from vlmexplore.worlds.world import OUT_OF_BOUNDS, WALL, World

RES = 0.05


def boxed(n_rows: int, n_cols: int) -> np.ndarray:
    cells = np.zeros((n_rows, n_cols), dtype=np.uint8)
    cells[0, :] = cells[-1, :] = cells[:, 0] = cells[:, -1] = WALL
    return cells


def wall_world(col: int = 100) -> World:
    cells = boxed(120, 200)
    cells[:, col] = WALL  # a one-cell wall across the room at x = col * RES
    return World("wall", cells, RES, (0.0, 0.0, 0.0))


def test_one_cell_wall_stops_a_straight_drive() -> None:
    world = wall_world()
    geom = Geometry.build(world, 0.18)
    kin = Kinematics(geom, 0.28, 0.6)
    pose, collided = kin.integrate(Pose(2.0, 3.0, 0.0), 0.28, 0.0, 60.0)
    assert collided
    assert pose.x < 5.0 - 0.18 + 1e-9  # the wall's face is at x = 5.0
    assert pose.x > 5.0 - 0.18 - 2 * RES  # it got right up to it


@pytest.mark.parametrize("speed", [0.28, 5.0, 50.0, 500.0])
@pytest.mark.parametrize("yaw", [0.0, math.radians(30), math.radians(45), math.radians(-60), math.radians(89)])
def test_no_speed_or_heading_crosses_a_one_cell_wall(speed: float, yaw: float) -> None:
    world = wall_world()
    geom = Geometry.build(world, 0.18)
    kin = Kinematics(geom, max_speed_mps=speed, max_yaw_rate_rps=10.0)
    for w in (0.0, 0.3, -0.3):
        pose, collided = kin.integrate(Pose(4.5, 3.0, yaw), speed, w, 40.0 / speed)
        assert pose.x < 5.0, (speed, yaw, w, pose)


def test_diagonal_one_cell_wall_with_touching_corners_stops_the_robot() -> None:
    cells = boxed(200, 200)
    i = np.arange(1, 199)
    cells[i, 199 - i] = WALL  # 8-connected staircase: cells touch only at corners
    world = World("diag", cells, RES, (0.0, 0.0, 0.0))
    geom = Geometry.build(world, 0.18)
    kin = Kinematics(geom, max_speed_mps=100.0, max_yaw_rate_rps=10.0)
    for yaw in np.linspace(0.1, math.pi / 2 - 0.1, 9):
        pose, collided = kin.integrate(Pose(3.0, 3.0, float(yaw)), 100.0, 0.0, 1.0)
        assert collided
        assert pose.x + pose.y < 10.0  # the wall lies on x + y = 10 m


def test_navigable_mask_excludes_cells_the_centre_cannot_reach() -> None:
    cells = boxed(100, 200)
    cells[:, 100] = WALL
    cells[45:51, 100] = 0  # a 0.3 m gap: narrower than the robot (0.36 m)
    world = World("gap", cells, RES, (0.0, 0.0, 0.0))
    geom = Geometry.build(world, 0.18)
    nav = geom.navigable(2.0, 2.5)
    assert nav[50, 40] and not nav[50, 150]  # the far side is unreachable
    assert not nav[50, 2]  # too close to the outer wall
    assert not nav[:, 100:].any()  # not even into the gap
    # Widen the gap to 0.6 m: now the far side is reachable.
    cells[40:52, 100] = 0
    geom2 = Geometry.build(World("gap", cells, RES, (0.0, 0.0, 0.0)), 0.18)
    nav2 = geom2.navigable(2.0, 2.5)
    assert nav2[50, 150]
    assert nav2.sum() > nav.sum()
    # Cells within 0.18 m of a wall are never navigable.
    assert np.all(geom2.clearance_m[nav2] >= 0.18 - 1e-6)


def test_start_in_a_wall_or_too_close_is_a_user_error() -> None:
    world = wall_world()
    cfg = Config()
    rng = np.random.default_rng(0)
    with pytest.raises(SimError, match="wall"):
        SimRobot(world, cfg, rng, Pose(5.02, 3.0, 0.0))
    with pytest.raises(SimError, match="from a wall"):
        SimRobot(world, cfg, rng, Pose(4.9, 3.0, 0.0))
    with pytest.raises(SimError, match="outside"):
        SimRobot(world, cfg, rng, Pose(-1.0, 3.0, 0.0))
    cells = world.cells.copy()
    cells[50:70, 20:40] = OUT_OF_BOUNDS
    with pytest.raises(SimError, match="out-of-bounds"):
        SimRobot(World("oob", cells, RES), cfg, rng, Pose(1.5, 3.0, 0.0))


def make_robot(**sim: float) -> SimRobot:
    cfg = Config()
    for k, v in sim.items():
        setattr(cfg.sim, k, v)
    return SimRobot(wall_world(), cfg, np.random.default_rng(1), Pose(1.0, 3.0, 0.0))


def test_sim_robot_implements_both_ports() -> None:
    robot = make_robot()
    assert isinstance(robot, Robot)
    assert isinstance(robot, MobileBase)
    assert robot.sensing_steps == 1  # one sensing step at construction
    assert robot.now() == 0.0 and robot.odometer() == 0.0


def test_drive_clips_to_limits_and_counts_time_and_distance() -> None:
    robot = make_robot()
    assert robot.drive(10.0, 0.0, 2.0) is True  # clipped to 0.28 m/s
    assert robot.pose().x == pytest.approx(1.0 + 0.56)
    assert robot.odometer() == pytest.approx(0.56)
    assert robot.now() == pytest.approx(2.0)
    assert robot.drive(0.28, 0.0, 100.0) is False  # runs into the wall
    assert robot.pose().x < 5.0 - 0.18 + 1e-9
    assert robot.now() == pytest.approx(102.0)  # the command's whole duration passes
    robot.wait(5.0)
    assert robot.now() == pytest.approx(107.0)
    assert robot.drive(0.0, 0.0, float("nan")) is True


def test_sensing_every_so_many_metres_and_degrees() -> None:
    robot = make_robot()
    sc = robot.cfg.sim
    robot.drive(0.28, 0.0, 1.0 / 0.28)  # 1 m
    n = round(1.0 / sc.sense_every_m)
    assert n <= robot.sensing_steps - 1 <= n + 1
    before = robot.sensing_steps
    for _ in range(9):
        robot.rotate(math.radians(40))
    per_turn = math.ceil(math.radians(40) / sc.sense_every_rad - 1e-3)  # each 40-degree turn ends on one
    assert robot.sensing_steps - before == 9 * per_turn
    assert robot.now() == pytest.approx(1.0 / 0.28 + 2 * math.pi / 0.6)
    assert robot.pose().x == pytest.approx(2.0)


def test_records_trajectory_and_coverage_log() -> None:
    robot = make_robot()
    v0 = robot.map_version()
    robot.drive(0.28, 0.0, 2.0 / 0.28)  # 2 m
    robot.rotate(math.pi / 2)
    robot.drive(0.28, 0.3, 3.0)
    rows = np.array(robot.trajectory_rows())
    assert rows.shape[1] == 4
    assert rows[0, 1] == 1.0 and rows[0, 2] == 3.0
    assert tuple(rows[-1, 1:]) == (robot.pose().x, robot.pose().y, robot.pose().yaw)
    steps = np.hypot(np.diff(rows[:, 1]), np.diff(rows[:, 2]))
    assert steps.max() <= 0.05 + 1e-6
    assert np.all(np.diff(rows[:, 0]) >= 0)
    log = robot.coverage_log()
    assert log[0][0] == 0.0
    d = np.array([r[0] for r in log])
    c = np.array([r[1] for r in log])
    assert len(log) == int(robot.odometer() / 0.5) + 2  # start, one per 0.5 m, final
    assert np.all(np.diff(c) >= 0) and c[-1] == robot.coverage()
    assert d[-1] == pytest.approx(robot.odometer())
    assert robot.map_version() > v0
    assert 0 < robot.coverage() <= 1
    assert robot.revealed_mask().shape == robot.world.cells.shape
    assert robot.navigable_mask().sum() > 0


def test_occupancy_is_a_cached_read_only_snapshot() -> None:
    robot = make_robot()
    g1 = robot.occupancy()
    assert robot.occupancy() is g1  # unchanged map: no copy
    assert g1.data.shape == robot.world.cells.shape and g1.data.dtype == np.int8
    with pytest.raises(ValueError):
        g1.data[0, 0] = 0
    robot.rotate(math.pi)
    g2 = robot.occupancy()
    assert g2 is not g1 and robot.map_version() >= 2
    assert (g2.data != -1).sum() > (g1.data != -1).sum()


def test_capture_rgb_turns_to_face_the_yaw() -> None:
    robot = make_robot(rgb_width_px=160, rgb_height_px=120)
    img = robot.capture_rgb(math.pi / 2)
    assert img.shape == (120, 160, 3) and img.dtype == np.uint8
    assert robot.pose().yaw == pytest.approx(math.pi / 2)
    assert robot.now() == pytest.approx((math.pi / 2) / 0.6)


def test_noise_makes_maps_reproducible_per_seed() -> None:
    cfg = Config()
    cfg.sim.range_noise_std_m = 0.05
    maps = []
    for seed in (3, 3, 4):
        r = SimRobot(wall_world(), cfg, np.random.default_rng(seed), Pose(1.0, 3.0, 0.0))
        r.rotate(2 * math.pi)
        maps.append(r.occupancy().data.copy())
    assert np.array_equal(maps[0], maps[1])
    assert not np.array_equal(maps[0], maps[2])
