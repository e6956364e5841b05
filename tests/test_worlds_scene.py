"""What the camera makes of a map's occupied cells: clutter against walls, doors, corridors and rooms."""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np
import pytest
from scipy import ndimage

from vlmexplore.worlds.catalogue import load_world
from vlmexplore.worlds.houseexpo import rasterise_houseexpo
from vlmexplore.worlds.scene import classify_occupied, find_doors, space_kinds
from vlmexplore.worlds.world import WALL, World


def cells_only(world: World) -> World:
    """A generated building as a map would give it: its cells, no doors, labels or furniture."""
    return dataclasses.replace(world, doors=(), labels=None, label_names={}, furniture=(), dark=frozenset())


def centre_in(rect: tuple[float, ...], rects: tuple[tuple[float, ...], ...], tol: float = 0.05) -> bool:
    cx, cy = (rect[0] + rect[2]) / 2, (rect[1] + rect[3]) / 2
    return any(r[0] - tol <= cx <= r[2] + tol and r[1] - tol <= cy <= r[3] + tol for r in rects)


@pytest.mark.parametrize("spec", ["generated:office:4:20x15:bare", "generated:apartment:5:12x10:bare"])
def test_the_doors_of_a_building_are_found_from_its_cells_alone(spec: str) -> None:
    world = load_world(spec)
    assert world.doors
    plain = cells_only(world)
    occ = classify_occupied(plain, 0.04, 0.7)
    found = find_doors(plain, occ.wall_ids > 0, occ.wall_ids, 0.7, 1.2)
    assert all(centre_in(d, found) for d in world.doors)  # every door ...
    assert all(centre_in(d, world.doors) for d in found)  # ... and nothing else
    narrow = find_doors(plain, occ.wall_ids > 0, occ.wall_ids, 0.7, 0.9)  # the range is a parameter
    widths = [max(d[2] - d[0], d[3] - d[1]) for d in world.doors]
    assert len(narrow) == sum(w <= 0.9 + 1e-6 for w in widths) < len(found)


def test_a_houseexpo_doorway_is_found() -> None:
    verts = np.array([[0, 0], [4, 0], [4, 1.0], [4.1, 1.0], [4.1, 0], [8.1, 0], [8.1, 3], [4.1, 3], [4.1, 2.0],
                      [4.0, 2.0], [4.0, 3], [0, 3]], dtype=np.float64)
    house = rasterise_houseexpo(verts, [("Bedroom", (0.0, 0.0, 4.0, 3.0)), ("Kitchen", (4.1, 0.0, 8.1, 3.0))])
    occ = classify_occupied(house, 0.04, 0.7)
    (door,) = find_doors(house, occ.wall_ids > 0, occ.wall_ids, 0.7, 1.2)
    assert door[0] == pytest.approx(4.0, abs=0.11) and door[2] == pytest.approx(4.1, abs=0.11)  # the wall's cells
    assert door[1] == pytest.approx(1.0, abs=0.11) and door[3] == pytest.approx(2.0, abs=0.11)


def test_specks_are_clutter_and_everything_larger_is_a_wall() -> None:
    world = load_world("aws_small_house")
    occ = classify_occupied(world, 0.04, 0.7)
    res2 = world.resolution**2
    n_blobs, _ = cv2.connectedComponents(occ.clutter.astype(np.uint8), connectivity=8)
    assert 10 <= len(occ.boxes) == n_blobs - 1  # one low box per speck
    assert not (occ.clutter & (occ.wall_ids > 0)).any()
    assert ((world.cells == WALL) == (occ.clutter | (occ.wall_ids > 0))).all()
    sizes = np.bincount(occ.wall_ids.ravel())[1:]
    extent = [max(sl.stop - sl.start for sl in e) * world.resolution for e in ndimage.find_objects(occ.wall_ids)]
    assert all(a * res2 > 0.04 or e > 0.25 for a, e in zip(sizes, extent, strict=True))  # large, or long
    assert all((b.z0, b.z1) == (0.0, 0.7) for b in occ.boxes)
    assert max(max(b.x1 - b.x0, b.y1 - b.y0) for b in occ.boxes) <= 0.25 + 1e-9  # small and not long


def test_corridors_and_rooms_by_shape() -> None:
    regions = np.zeros((100, 200), dtype=np.int32)
    regions[10:30, 10:190] = 1  # 1 m x 9 m: a corridor
    regions[35:95, 10:90] = 2  # 3 m x 4 m: a room
    building, kinds = space_kinds(regions, 0.05)
    assert building == "dwelling" and kinds == {1: "corridor", 2: "living"}
    hall = np.zeros((400, 400), dtype=np.int32)
    hall[5:395, 5:395] = 1  # 19.5 m square
    assert space_kinds(hall, 0.05) == ("hall", {1: "storage"})


def test_a_speck_in_a_doorway_does_not_hide_the_door() -> None:
    world = load_world("generated:apartment:5:12x10:bare")
    plain = dataclasses.replace(cells_only(world), cells=world.cells.copy())
    door = world.doors[0]
    x0, y0, x1, y1 = door
    r, c = plain.world_to_cell((x0 + x1) / 2, (y0 + y1) / 2)
    plain.cells[r, c] = WALL  # scan noise in the opening
    occ = classify_occupied(plain, 0.04, 0.7)
    assert occ.clutter[r, c]
    found = find_doors(plain, occ.wall_ids > 0, occ.wall_ids, 0.7, 1.2)
    assert centre_in(door, found)
