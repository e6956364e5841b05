"""Mapper, privileged coverage and the RGB render on analytic worlds."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fakes.worlds import RES, room
from vlmexplore.core.config import Config, SimConfig
from vlmexplore.core.ports import Pose
from vlmexplore.sim.coverage import CoverageTracker, reveal_along
from vlmexplore.sim.depth import DepthScanner
from vlmexplore.sim.geometry import Geometry
from vlmexplore.sim.mapper import OccupancyMapper
from vlmexplore.sim.raycast import PaddedGrid
from vlmexplore.sim.render import Renderer
from vlmexplore.sim.robot import SimRobot
from vlmexplore.worlds.world import WALL, World


# ---------------------------------------------------------------------------------------- mapper
def scan_and_map(world: World, pose: tuple[float, float, float], n: int = 1) -> OccupancyMapper:
    cfg = SimConfig()
    geom = Geometry.build(world, cfg.robot_radius_m)
    sc = DepthScanner(geom, cfg)
    mapper = OccupancyMapper(world.cells.shape, world.resolution, world.origin, cfg, sc.padded)
    for _ in range(n):
        mapper.update(sc.cast(*pose))
    return mapper


def test_mapper_marks_free_and_occupied_cells_after_one_scan() -> None:
    world = room(6.0, 4.0)
    mapper = scan_and_map(world, (2.0, 2.0, 0.0))
    g = mapper.grid()
    assert g.data.shape == world.cells.shape and g.resolution == RES and g.origin == world.origin
    row = world.world_to_cell(2.0, 2.0)[0]
    # Straight ahead: free from the robot to the wall, occupied at the wall cell (col 119).
    assert np.all(g.data[row, 41:119] == 0)
    assert g.data[row, 119] == 100
    # Behind the robot (outside the 90-degree view) nothing is known yet.
    assert np.all(g.data[row, 2:38] == -1)
    # Everything marked occupied is a wall in the ground truth; everything free is free.
    assert np.all(world.cells[g.data == 100] == WALL)
    assert np.all(world.cells[g.data == 0] == 0)
    assert mapper.version == 1


def test_repeated_scans_saturate_and_stop_changing_the_map() -> None:
    world = room(6.0, 4.0)
    cfg = SimConfig()
    geom = Geometry.build(world, cfg.robot_radius_m)
    sc = DepthScanner(geom, cfg)
    mapper = OccupancyMapper(world.cells.shape, world.resolution, world.origin, cfg, sc.padded)
    scan = sc.cast(2.0, 2.0, 0.0)
    changes = [mapper.update(scan) for _ in range(20)]
    assert changes[0] and not any(changes[2:])
    lo = mapper.log_odds()
    assert lo.min() >= cfg.log_odds_min and lo.max() <= cfg.log_odds_max
    assert lo.min() == pytest.approx(cfg.log_odds_min) and lo.max() == pytest.approx(cfg.log_odds_max)


def test_a_wall_seen_free_becomes_occupied_again_with_hits() -> None:
    # Log-odds: a cell cleared once (miss) and then hit several times ends occupied.
    world = room(6.0, 4.0)
    mapper = scan_and_map(world, (2.0, 2.0, 0.0), n=3)
    row = world.world_to_cell(2.0, 2.0)[0]
    assert mapper.grid().data[row, 119] == 100


# -------------------------------------------------------------------------------------- coverage
def tracker(world: World, radius: float = 5.0, fov: float = 360.0) -> CoverageTracker:
    nav = world.cells == 0
    return CoverageTracker(PaddedGrid(world.cells != 0, 110), RES, world.origin, nav, radius, fov)


def test_coverage_of_an_open_area_is_the_disc_area() -> None:
    world = room(14.0, 14.0)
    t = tracker(world)
    t.update(7.0, 7.0, 0.0)
    area = t.revealed_mask().sum() * RES**2
    assert area == pytest.approx(math.pi * 5.0**2, rel=0.03)
    assert t.coverage == pytest.approx(t.revealed_mask()[world.cells == 0].sum() / (world.cells == 0).sum())


def test_coverage_with_a_90_degree_view_is_the_sector_area() -> None:
    world = room(14.0, 14.0)
    for yaw in (0.0, 0.7, math.pi, -2.0):
        t = tracker(world, fov=90.0)
        t.update(7.0, 7.0, yaw)
        mask = t.revealed_mask()
        assert mask.sum() * RES**2 == pytest.approx(math.pi * 25.0 / 4.0, rel=0.05)
        ys, xs = np.nonzero(mask)
        # Angles from the centre of the robot's cell (7.025, 7.025), where the view is traced from.
        dy, dx = (ys + 0.5) * RES - 7.025, (xs + 0.5) * RES - 7.025
        off = np.abs((np.arctan2(dy, dx) - yaw + np.pi) % (2 * np.pi) - np.pi)
        far = np.hypot(dx, dy) > 0.5
        assert off[far].max() <= math.radians(45) + 0.05


def test_coverage_excludes_cells_behind_walls() -> None:
    world = room(14.0, 14.0)
    world.cells[:, 160] = WALL  # a wall at x = 8.0 m, 1 m from the viewer
    t = tracker(world)
    t.update(7.0, 7.0, 0.0)
    mask = t.revealed_mask()
    assert not mask[:, 161:].any()
    assert mask[140, 159] and mask[140, 160]  # the wall's face is seen
    # A gap in the wall lets the view through, in a cone.
    world.cells[135:145, 160] = 0
    t2 = tracker(world)
    t2.update(7.0, 7.0, 0.0)
    m2 = t2.revealed_mask()
    assert m2[140, 200] and not m2[100, 200]


def test_coverage_skips_repeated_positions_with_360_degrees() -> None:
    world = room(14.0, 14.0)
    t = tracker(world)
    assert t.update(7.0, 7.0, 0.0)
    assert not t.update(7.01, 7.01, 2.0)  # same cell: nothing to do
    assert t.update(7.3, 7.0, 0.0)


def test_reveal_along_matches_the_robots_coverage() -> None:
    world = room(14.0, 14.0)
    world.cells[100:180, 150] = WALL
    robot = SimRobot(world, Config(), np.random.default_rng(0), Pose(3.0, 3.0, 0.5))
    robot.drive(0.28, 0.2, 20.0)
    robot.rotate(math.pi)
    robot.drive(0.28, -0.1, 20.0)
    rows = np.array(robot.trajectory_rows())
    nav = robot.navigable_mask()
    mask = reveal_along(world, rows[:, 1:], 5.0, 360.0, nav)
    recomputed = mask.sum() / nav.sum()
    assert recomputed >= robot.coverage() - 1e-9  # the trajectory holds every sensing position
    assert recomputed == pytest.approx(robot.coverage(), abs=0.01)


# ---------------------------------------------------------------------------------------- render
def test_render_shape_dtype_and_nearer_walls_fill_more_rows() -> None:
    world = room(20.0, 6.0)
    cfg = SimConfig()
    r = Renderer(Geometry.build(world, cfg.robot_radius_m), cfg)
    far = r.render(5.0, 3.0, 0.0)
    near = r.render(17.0, 3.0, 0.0)
    assert far.shape == (480, 640, 3) and far.dtype == np.uint8

    def wall_rows(img: np.ndarray) -> int:
        col = img[:, 320].astype(int)
        # Wall pixels have the wall's colour: the most common colour of the centre column's middle.
        ref = col[240]
        return int((np.abs(col - ref).sum(axis=1) < 12).sum())

    assert wall_rows(near) > wall_rows(far) * 2


def test_render_shows_a_doorway_as_a_gap_into_the_next_room() -> None:
    world = room(12.0, 6.0)
    world.cells[:, 120] = WALL  # a wall at x = 6 m with a 1 m doorway around y = 3 m
    world.cells[50:70, 120] = 0
    cfg = SimConfig()
    r = Renderer(Geometry.build(world, cfg.robot_radius_m), cfg)
    img = r.render(3.0, 3.0, 0.0).astype(int)
    # The doorway's centre column sees farther (a smaller wall: more floor and ceiling) than the
    # columns looking at the wall beside it.
    def wall_height(col: int) -> int:
        c = img[:, col]
        return int((np.abs(c - c[240]).sum(axis=1) < 12).sum())

    assert wall_height(320) < wall_height(40) / 1.5
    # And the far room's wall has another colour than the near one (rooms are told apart).
    assert np.abs(img[240, 320] - img[240, 40]).sum() > 30


def test_render_is_deterministic_and_changes_with_pose() -> None:
    world = room(12.0, 6.0)
    cfg = SimConfig()
    r = Renderer(Geometry.build(world, cfg.robot_radius_m), cfg)
    a = r.render(3.0, 3.0, 0.2)
    assert np.array_equal(a, r.render(3.0, 3.0, 0.2))
    assert not np.array_equal(a, r.render(3.0, 3.0, 1.2))
