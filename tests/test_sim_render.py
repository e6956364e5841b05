"""The RGB camera: image size, room materials, unlit rooms (dim, not black), out of bounds (black),
furniture, door frames, smooth walls; on maps: clutter as low objects, one material per wall,
doors found."""

from __future__ import annotations

import dataclasses
import math

import cv2
import numpy as np
import pytest

from vlmexplore.core.config import Config, SimConfig
from vlmexplore.core.ports import Pose
from vlmexplore.sim import materials
from vlmexplore.sim.geometry import Geometry
from vlmexplore.sim.render import Renderer
from vlmexplore.sim.robot import SimRobot
from vlmexplore.worlds.catalogue import load_world
from vlmexplore.worlds.start import clearance_map
from vlmexplore.worlds.world import OUT_OF_BOUNDS, WALL, Box, World

RES = 0.05


def box_world(width_m: float, height_m: float, **fields: object) -> World:
    w, h = int(round(width_m / RES)), int(round(height_m / RES))
    cells = np.full((h, w), WALL, dtype=np.uint8)
    cells[1 : h - 1, 1 : w - 1] = 0
    return World("room", cells, RES, (0.0, 0.0, 0.0), **fields)  # type: ignore[arg-type]


def render(world: World, x: float, y: float, yaw: float, **cfg: object) -> np.ndarray:
    sc = SimConfig(**cfg)  # type: ignore[arg-type]
    return Renderer(Geometry.build(world, sc.robot_radius_m), sc).render(x, y, yaw)


def test_default_size_is_habitats_camera_and_size_is_a_parameter() -> None:
    assert (SimConfig().rgb_width_px, SimConfig().rgb_height_px) == (640, 480)
    world = box_world(6.0, 4.0)
    robot = SimRobot(world, Config(), np.random.default_rng(0), Pose(3.0, 2.0, 0.0))
    img = robot.capture_rgb(0.5)
    assert img.shape == (480, 640, 3) and img.dtype == np.uint8
    assert render(world, 3.0, 2.0, 0.0, rgb_width_px=320, rgb_height_px=200).shape == (200, 320, 3)


def rooms_world(names: list[str], dark: frozenset[int] = frozenset()) -> World:
    """Rooms 5 x 5 m side by side (no doors), labelled with ``names``."""
    n = int(5.0 / RES)
    cells = np.full((n + 2, len(names) * (n + 1) + 1), WALL, dtype=np.uint8)
    labels = np.zeros(cells.shape, dtype=np.int32)
    for i in range(len(names)):
        c0 = 1 + i * (n + 1)
        cells[1 : n + 1, c0 : c0 + n] = 0
        labels[1 : n + 1, c0 : c0 + n] = i + 1
    return World("rooms", cells, RES, (0.0, 0.0, 0.0), labels=labels,
                 label_names={i + 1: name for i, name in enumerate(names)}, dark=dark)


def room_view(world: World, i: int) -> np.ndarray:
    return render(world, i * (5.0 + RES) + 1.2, 2.6, 0.3)


def test_room_types_have_their_own_materials() -> None:
    names = ["office", "kitchen", "bedroom", "toilet", "meeting room", "storage", "corridor", "living room"]
    world = rooms_world(names)
    means = [room_view(world, i).reshape(-1, 3).mean(axis=0) for i in range(len(names))]
    for a in range(len(names)):
        for b in range(a + 1, len(names)):
            assert np.abs(means[a] - means[b]).sum() > 12, (names[a], names[b])


def test_houseexpo_categories_use_the_same_materials() -> None:
    assert materials.room_type("Living_Room") == materials.room_type("living room") == "living"
    assert materials.room_type("Bathroom") == materials.room_type("toilet") == "bath"
    assert materials.room_type("Child_Room") == "bedroom" and materials.room_type("Kitchen") == "kitchen"
    assert materials.room_type("Hallway") == "corridor" and materials.room_type("lecture hall") == "meeting"
    assert materials.room_type("Whatever") == "default"
    a = room_view(rooms_world(["Living_Room", "Kitchen"]), 0)
    b = room_view(rooms_world(["living room", "kitchen"]), 0)
    assert np.array_equal(a, b)


def mostly_black(img: np.ndarray, level: int = 20, share: float = 0.9) -> bool:
    """More than ``share`` of the pixels have every channel below ``level``."""
    return bool(np.mean(img.max(axis=2) < level) > share)


def edge_pixels(img: np.ndarray) -> int:
    gray = cv2.cvtColor(img, cv2.COLOR_RGB2GRAY)
    return int(np.count_nonzero(cv2.Canny(cv2.equalizeHist(gray), 40, 120)))


def test_a_dark_room_is_dim_not_black() -> None:
    lit = rooms_world(["office", "office"])
    dark = dataclasses.replace(lit, dark=frozenset({2}))
    a, b = room_view(dark, 1), room_view(lit, 1)
    assert 0.15 * b.mean() < a.mean() < 0.5 * b.mean()  # dimmer, as under a headlight
    assert np.mean(a.max(axis=2) < 20) < 0.05  # but hardly a pixel is black
    assert edge_pixels(a) > 0.5 * edge_pixels(b)  # texture and edges still show
    assert np.array_equal(room_view(dark, 0), room_view(lit, 0))  # the lit room is untouched
    brighter = render(dark, 1 * (5.0 + RES) + 1.2, 2.6, 0.3, render_dark_brightness=0.6)
    assert brighter.mean() > 1.5 * a.mean()  # the brightness is a parameter


@pytest.mark.parametrize("spec", ["generated:office:5:30x20", "generated:apartment:0:14x10"])
def test_no_view_from_reachable_space_in_a_dark_building_is_black(spec: str) -> None:
    world = load_world(spec)
    assert world.dark and world.furniture and world.labels is not None
    sc = SimConfig()
    r = Renderer(Geometry.build(world, sc.robot_radius_m), sc)
    clear = clearance_map(world)
    views = 0
    for rid in sorted(world.dark):
        rows, cols = np.nonzero((world.labels == rid) & (clear > sc.robot_radius_m))
        for k in range(0, len(rows), max(1, len(rows) // 12)):  # a dozen poses per unlit room
            x, y = world.cell_to_world(rows[k], cols[k])
            for yaw in np.arange(8) * math.pi / 4:
                assert not mostly_black(r.render(x, y, yaw)), (rid, x, y, yaw)
                views += 1
    assert views >= 96


def test_a_view_out_of_the_map_is_black() -> None:
    world = box_world(6.0, 4.0)
    world.cells[:, 100:] = OUT_OF_BOUNDS  # east of x = 5 m the map ends: no wall, nothing known
    assert mostly_black(render(world, 4.6, 2.0, 0.0))  # 0.4 m from the edge, facing out
    assert not mostly_black(render(world, 4.6, 2.0, math.pi))  # facing the room
    far = render(world, 1.0, 2.0, 0.0)
    assert np.mean(far[200:280, 300:340].max(axis=2) < 20) > 0.9  # black however far (no fog on it)


def furnished(boxes: tuple[Box, ...]) -> World:
    world = box_world(8.0, 6.0, furniture=boxes)
    for b in boxes:
        r0, c0 = world.world_to_cell(b.x0 + 0.01, b.y0 + 0.01)
        r1, c1 = world.world_to_cell(b.x1 - 0.01, b.y1 - 0.01)
        world.cells[r0 : r1 + 1, c0 : c1 + 1] = WALL
    return world


@pytest.mark.parametrize("kind,top,above_eye", [("desk", 0.75, False), ("sofa", 0.8, False), ("shelving", 2.0, True)])
def test_furniture_is_drawn_as_boxes_of_their_height(kind: str, top: float, above_eye: bool) -> None:
    box = Box(kind, 4.0, 2.5, 4.6, 3.5, 0.0, top)
    with_box = render(furnished((box,)), 1.5, 3.0, 0.0)
    without = render(box_world(8.0, 6.0), 1.5, 3.0, 0.0)
    changed = np.nonzero(np.abs(with_box[:, 320].astype(int) - without[:, 320]).sum(axis=1) > 30)[0]
    assert changed.size > 20
    # its highest pixel is the top's far edge (3.1 m away) for a box below the eye (0.88 m), seen
    # from above, and the front face's top edge (2.5 m away) for a taller one
    cy, fy = 240.0, 320.0
    expected_top = cy - fy * (top - 0.88) / (2.5 if above_eye else 3.1)
    assert abs(changed.min() - expected_top) <= 2
    assert (changed.min() < cy) == above_eye
    assert changed.max() >= cy + fy * 0.88 / 3.1 - 3  # it stands on the floor (back edge 3.1 m away)
    # the wall behind it is still drawn above it (a low piece does not hide the room)
    assert not above_eye or changed.min() < 100


def test_furniture_does_not_paint_through_walls() -> None:
    world = furnished((Box("bed", 4.0, 2.5, 6.0, 3.5, 0.0, 0.55),))
    world.cells[:, 60] = WALL  # a wall at x = 3 m between the camera and the bed
    img = render(world, 1.5, 3.0, 0.0)
    plain = box_world(8.0, 6.0)
    plain.cells[:, 60] = WALL
    assert np.array_equal(img, render(plain, 1.5, 3.0, 0.0))


def door_world() -> World:
    world = box_world(10.0, 6.0)
    world.cells[:, 100:102] = WALL  # a wall at x = 5 m ...
    world.cells[50:70, 100:102] = 0  # ... with a 1 m opening at y = 2.5 .. 3.5
    return world


@pytest.mark.parametrize("listed", [True, False])
def test_a_door_gets_a_frame_and_a_lintel(listed: bool) -> None:
    # a generated building lists its doors; on a map without a list, the opening is found
    world = door_world()
    framed = dataclasses.replace(world, doors=((5.0, 2.5, 5.1, 3.5),)) if listed else world
    a = render(framed, 2.0, 3.0, 0.0).astype(int)
    b = render(world, 2.0, 3.0, 0.0, render_door_max_width_m=0.5).astype(int)  # no door that wide
    cy, fy = 240.0, 320.0
    lintel_row = int(cy - fy * (2.3 - 0.88) / 3.0)
    # above the opening the lintel hides the next room; below 2.05 m the opening is clear
    assert np.abs(a[lintel_row, 320] - b[lintel_row, 320]).sum() > 30
    assert np.array_equal(a[int(cy), 300:340], b[int(cy), 300:340])
    # the casing beside the opening contrasts with the wall
    jamb_col = int(320 - fx_col(0.55, 3.0))  # the casing at y = 3.5 .. 3.6
    assert np.abs(a[int(cy), jamb_col] - a[int(cy), jamb_col - 30]).sum() > 60


def fx_col(lateral_m: float, depth_m: float) -> float:
    return 320.0 * lateral_m / depth_m  # pixels from the centre at 90 degrees over 640 columns


def test_diagonal_walls_are_smooth_planes() -> None:
    # a room whose far wall is a rasterised 45-degree line
    n = int(8.0 / RES)
    cells = np.full((n, n), WALL, dtype=np.uint8)
    cells[1:-1, 1:-1] = 0
    rr, cc = np.mgrid[0:n, 0:n]
    cells[rr + cc > int(1.3 * n)] = WALL
    world = World("diagonal", cells, RES, (0.0, 0.0, 0.0))
    img = render(world, 2.5, 2.5, math.pi / 4).astype(int)
    # looking straight at the diagonal: one plane, so one shade and no dark cell-edge lines
    band = img[200:230, 200:440]
    col_means = band.mean(axis=0).sum(axis=1)
    assert np.ptp(col_means) < 12
    edges = cv2.Canny(cv2.cvtColor(img[120:235, 160:480].astype(np.uint8), cv2.COLOR_RGB2GRAY), 20, 60)
    assert edges[:, 40:-40].sum() / 255 < 40


def test_a_found_door_is_the_opening() -> None:
    sc = SimConfig()
    r = Renderer(Geometry.build(door_world(), sc.robot_radius_m), sc)
    assert len(r.doors) == 1
    assert np.allclose(r.doors[0], (5.0, 2.5, 5.1, 3.5))


def test_clutter_on_a_map_is_low_and_pillars_stay_tall() -> None:
    world = box_world(8.0, 6.0)
    for x, y in [(4.0, 2.6), (4.0, 3.4), (4.6, 2.6), (4.6, 3.4)]:  # a table's legs: one cell each
        r, c = world.world_to_cell(x, y)
        world.cells[r, c] = WALL
    world.cells[56:64, 130:138] = WALL  # a 0.4 m pillar at x = 6.5 .. 6.9, y = 2.8 .. 3.2
    sc = SimConfig()
    rend = Renderer(Geometry.build(world, sc.robot_radius_m), sc)
    assert len(rend.clutter) == 4 and all(b.z1 == sc.render_clutter_height_m for b in rend.clutter)
    img = rend.render(1.5, 2.625, 0.0).astype(int)  # looking at a leg 2.5 m away
    bare = render(box_world(8.0, 6.0), 1.5, 2.625, 0.0).astype(int)
    col = np.nonzero(np.abs(img[:, 320] - bare[:, 320]).sum(axis=1) > 30)[0]
    assert col.size and col.min() > 240  # the leg stands below the eye (0.88 m): it is no pillar
    img = rend.render(1.5, 3.0, 0.0).astype(int)  # between the legs, at the pillar
    bare = render(box_world(8.0, 6.0), 1.5, 3.0, 0.0).astype(int)
    col = np.nonzero(np.abs(img[:, 320] - bare[:, 320]).sum(axis=1) > 30)[0]
    assert col.size and col.min() < 150  # the pillar rises above the eye
    small = Renderer(Geometry.build(world, sc.robot_radius_m), SimConfig(render_clutter_max_area_m2=0.0))
    assert not small.clutter  # the area is a parameter


def test_a_map_wall_has_one_material_from_both_sides() -> None:
    # a corridor (south, 1.5 m wide) and a room (north) on either side of one thin wall
    world = box_world(12.0, 6.0)
    world.cells[30:32, :] = WALL  # the wall at y = 1.5 .. 1.6
    world.cells[30:32, 100:120] = 0  # a door at x = 5 .. 6
    sc = SimConfig()
    rend = Renderer(Geometry.build(world, sc.robot_radius_m), sc)
    south = rend.render(3.0, 0.85, math.pi / 2)[150:230, 280:360].reshape(-1, 3).mean(axis=0)
    north = rend.render(3.0, 2.35, -math.pi / 2)[150:230, 280:360].reshape(-1, 3).mean(axis=0)
    assert np.abs(south - north).sum() < 12
    # a labelled world keeps each room's own wall material on its side
    labels = np.zeros(world.cells.shape, dtype=np.int32)
    labels[1:30, 1:-1], labels[32:-1, 1:-1] = 1, 2
    named = dataclasses.replace(world, labels=labels, label_names={1: "corridor", 2: "kitchen"})
    rend = Renderer(Geometry.build(named, sc.robot_radius_m), sc)
    south = rend.render(3.0, 0.85, math.pi / 2)[150:230, 280:360].reshape(-1, 3).mean(axis=0)
    north = rend.render(3.0, 2.35, -math.pi / 2)[150:230, 280:360].reshape(-1, 3).mean(axis=0)
    assert np.abs(south - north).sum() > 12
