"""The RGB camera: image size, room materials, unlit rooms, furniture, door frames, smooth walls."""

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
from vlmexplore.worlds.generator import generate
from vlmexplore.worlds.start import clearance_map
from vlmexplore.worlds.world import WALL, Box, World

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


def test_a_dark_room_renders_dark() -> None:
    lit = rooms_world(["office", "office"])
    dark = dataclasses.replace(lit, dark=frozenset({2}))
    assert room_view(dark, 1).mean() < 20  # near black: walls, floor and ceiling
    assert room_view(lit, 1).mean() > 100
    assert np.array_equal(room_view(dark, 0), room_view(lit, 0))  # the lit room is untouched


def test_a_dark_room_in_a_generated_building() -> None:
    world = next(w for w in (generate("office", s) for s in range(20)) if w.dark)
    assert world.labels is not None
    rid = min(world.dark)
    rows, cols = np.nonzero((world.labels == rid) & (clearance_map(world) > 0.6))
    x, y = world.cell_to_world(rows[len(rows) // 2], cols[len(cols) // 2])
    sc = SimConfig()
    r = Renderer(Geometry.build(world, sc.robot_radius_m), sc)
    views = [r.render(x, y, k * math.pi / 2) for k in range(4)]
    # whichever way it looks, most of what it sees is near black (a door may show a lit room)
    assert np.median([np.mean(v.max(axis=2) < 30) for v in views]) > 0.6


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


def test_a_door_gets_a_frame_and_a_lintel() -> None:
    world = box_world(10.0, 6.0)
    world.cells[:, 100:102] = WALL  # a wall at x = 5 m ...
    world.cells[50:70, 100:102] = 0  # ... with a 1 m opening at y = 2.5 .. 3.5
    framed = dataclasses.replace(world, doors=((5.0, 2.5, 5.1, 3.5),))
    a = render(framed, 2.0, 3.0, 0.0).astype(int)
    b = render(world, 2.0, 3.0, 0.0).astype(int)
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
