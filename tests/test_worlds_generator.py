"""The building generator: determinism, connectivity, styles, sizes, furniture, unlit rooms."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from vlmexplore.worlds.catalogue import load_world
from vlmexplore.worlds.generator import STYLES, generate
from vlmexplore.worlds.start import DEFAULT_ROBOT_RADIUS_M, clearance_map, validate_start
from vlmexplore.worlds.world import FREE, OUT_OF_BOUNDS, WALL, WorldError

CASES = [
    ("apartment", 10, 10),
    ("apartment", 14, 11),
    ("office", 10, 10),
    ("office", 20, 15),
    ("office", 15, 30),
    ("large", 30, 30),
    ("large", 50, 50),
    ("large", 50, 12),
]


def test_same_seed_same_bytes() -> None:
    for style in STYLES:
        a, b = generate(style, 11, 22, 17), generate(style, 11, 22, 17)
        assert a.cells.tobytes() == b.cells.tobytes()
        assert a.labels is not None and b.labels is not None
        assert a.labels.tobytes() == b.labels.tobytes()
        assert a.label_names == b.label_names and a.start == b.start and a.origin == b.origin
        assert a.furniture == b.furniture and a.doors == b.doors and a.dark == b.dark
        assert len(a.furniture) > 10


def test_different_seeds_differ() -> None:
    for style in STYLES:
        layouts = {generate(style, s, 20, 15).cells.tobytes() for s in range(5)}
        assert len(layouts) >= 4


@pytest.mark.parametrize("style,w,h", CASES)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_building_is_sound(style: str, w: int, h: int, seed: int) -> None:
    world = generate(style, seed, w, h)
    cells = world.cells
    # size: the building plus its outer walls and a margin
    assert w < world.size_m[0] < w + 2.0 and h < world.size_m[1] < h + 2.0
    assert set(np.unique(cells).tolist()) == {FREE, WALL, OUT_OF_BOUNDS}
    # the border of the canvas is outside the building
    for edge in (cells[0], cells[-1], cells[:, 0], cells[:, -1]):
        assert np.all(edge == OUT_OF_BOUNDS)
    # no free cell touches the outside: the outer wall is closed
    free = cells == FREE
    outside = cells == OUT_OF_BOUNDS
    assert not np.any(free & ndimage.binary_dilation(outside))
    # all free space is one region
    assert ndimage.label(free)[1] == 1
    # every room is reachable by the robot's centre from the start (doorways wide enough)
    assert world.start is not None
    validate_start(world, *world.start, robot_radius_m=DEFAULT_ROBOT_RADIUS_M)
    safe = clearance_map(world) >= DEFAULT_ROBOT_RADIUS_M
    lab, _ = ndimage.label(safe, structure=np.ones((3, 3)))
    sr, sc = world.world_to_cell(world.start[0], world.start[1])
    reach = lab == lab[sr, sc]
    assert world.labels is not None
    rooms = set(np.unique(world.labels[free & (world.labels > 0)]).tolist())
    reached = set(np.unique(world.labels[reach & (world.labels > 0)]).tolist())
    assert rooms == reached and len(rooms) >= 3
    assert reach.sum() > 0.8 * safe.sum()
    # labels name rooms; walls and outside carry none
    assert np.all(world.labels[~free] == 0)
    assert all(world.label_names[i] for i in rooms)


def wall_runs(cells: np.ndarray, before: int, after: int) -> list[int]:
    """Lengths of runs of WALL along rows and columns that go from class `before` to `after`."""
    runs = []
    for grid in (cells, cells.T):
        for line in grid:
            k = 0
            prev = -1
            for v in line.tolist():
                if v == WALL:
                    k += 1
                    continue
                if k and prev == before and v == after:
                    runs.append(k)
                k, prev = 0, v
    return runs


def test_walls_have_real_thickness() -> None:
    world = generate("office", 4, 20, 15, furniture=False)
    interior = wall_runs(world.cells, FREE, FREE)
    outer = wall_runs(world.cells, OUT_OF_BOUNDS, FREE)
    assert np.bincount(interior).argmax() == 2  # 0.10 m at 0.05 m
    assert np.bincount(outer).argmax() == 3 and min(outer) == 3  # 0.15 m
    assert min(interior) == 2
    assert "corridor" in world.label_names.values()


def test_resolution() -> None:
    base = generate("office", 5, 20, 15)
    area = (base.cells == FREE).sum() * base.resolution**2
    for res in (0.025, 0.1, 0.2):
        w = generate("office", 5, 20, 15, resolution=res)
        assert w.resolution == res
        a = (w.cells == FREE).sum() * res**2
        assert abs(a - area) / area < 0.12
        assert ndimage.label(w.cells == FREE)[1] == 1
        assert np.any(w.cells == WALL)


def test_names_differ_by_style() -> None:
    apt = set(generate("apartment", 1).label_names.values())
    office = set(generate("office", 1).label_names.values())
    assert "living room" in apt and "hallway" in apt
    assert "corridor" in office and "living room" not in office


@pytest.mark.parametrize(
    "kwargs,word",
    [
        ({"style": "castle"}, "style"),
        ({"width_m": 9.0}, "outside"),
        ({"height_m": 51.0}, "outside"),
        ({"resolution": 0.5}, "resolution"),
        ({"seed": -1}, "seed"),
    ],
)
def test_bad_parameters(kwargs: dict, word: str) -> None:
    with pytest.raises(WorldError, match=word):
        generate(**kwargs)


ROOM_SEEDS = [(style, seed) for style in STYLES for seed in range(12)]


@pytest.mark.parametrize("style,seed", ROOM_SEEDS)
def test_every_room_is_furnished_and_reachable(style: str, seed: int) -> None:
    world = generate(style, seed)
    assert world.labels is not None and world.start is not None
    rooms = {k for k, v in world.label_names.items() if v not in ("corridor", "hallway")}
    assert rooms and rooms <= {b.room for b in world.furniture}
    for b in world.furniture:
        # every box stands on an occupied cell of the ground truth, inside the building, below the ceiling
        r, c = world.world_to_cell((b.x0 + b.x1) / 2, (b.y0 + b.y1) / 2)
        assert world.cells[r, c] == WALL
        assert b.x1 > b.x0 and b.y1 > b.y0 and 0.0 <= b.z0 < b.z1 <= 2.2
    # the robot (radius 0.18 m, with 0.05 m to spare) reaches every room from the start
    safe = clearance_map(world) >= DEFAULT_ROBOT_RADIUS_M + 0.05
    lab, _ = ndimage.label(safe)
    sr, sc = world.world_to_cell(world.start[0], world.start[1])
    reach = lab == lab[sr, sc]
    free = world.cells == FREE
    assert set(np.unique(world.labels[reach & (world.labels > 0)]).tolist()) == set(
        np.unique(world.labels[free & (world.labels > 0)]).tolist()
    )
    assert ndimage.label(free)[1] == 1  # nothing shut in behind furniture
    # doors stay open: the middle of every door opening is free
    for x0, y0, x1, y1 in world.doors:
        assert world.cells[world.world_to_cell((x0 + x1) / 2, (y0 + y1) / 2)] == FREE


def test_furniture_is_occupied_space_and_bare_is_the_empty_building() -> None:
    for style in STYLES:
        furnished = generate(style, 3, 20, 16)
        bare = generate(style, 3, 20, 16, furniture=False, dark_rooms=False)
        assert bare.furniture == () and bare.dark == frozenset()
        assert bare.start == furnished.start and bare.doors == furnished.doors
        changed = bare.cells != furnished.cells
        # furniture only turns free cells into occupied ones: the layout underneath is the same
        assert changed.sum() > 200
        assert np.all(bare.cells[changed] == FREE) and np.all(furnished.cells[changed] == WALL)
        assert bare.labels is not None and furnished.labels is not None
        assert np.array_equal(bare.labels[~changed], furnished.labels[~changed])
        assert np.all(furnished.labels[changed] == 0)
        # the occupancy grid (what maps are compared with) shows the clutter
        assert (furnished.as_occupancy().data == 100).sum() == (bare.as_occupancy().data == 100).sum() + changed.sum()


def test_bare_spec_and_names() -> None:
    bare = load_world("generated:office:4:20x15:bare")
    assert bare.furniture == () and bare.dark == frozenset() and bare.name.endswith(":bare")
    assert np.array_equal(bare.cells, generate("office", 4, 20, 15, furniture=False, dark_rooms=False).cells)
    assert len(load_world("office").furniture) > 50


def test_furniture_by_room_type() -> None:
    kinds: dict[str, set[str]] = {}
    for style in STYLES:
        for seed in range(10):
            world = generate(style, seed, 25, 20)
            for b in world.furniture:
                kinds.setdefault(world.label_names[b.room], set()).add(b.kind)
    assert {"desk", "chair", "monitor"} <= kinds["office"]
    assert "table" in kinds["meeting room"]
    assert {"counter", "fridge"} <= kinds["kitchen"]
    assert {"bed", "wardrobe"} <= kinds["bedroom"]
    assert "sofa" in kinds["living room"]
    assert "toilet" in kinds["toilet"] and "toilet" in kinds["bathroom"]
    assert "shelving" in kinds["storage"]


def test_some_rooms_are_dark_never_corridors() -> None:
    dark_rooms = 0
    for style in STYLES:
        for seed in range(10):
            world = generate(style, seed)
            assert all(world.label_names[k] not in ("corridor", "hallway") for k in world.dark)
            dark_rooms += len(world.dark)
            assert not generate(style, seed, dark_rooms=False).dark
    assert dark_rooms >= 5


@pytest.mark.parametrize("res", [0.025, 0.1, 0.2])
def test_furnished_building_at_other_resolutions(res: float) -> None:
    for style in STYLES:
        world = generate(style, 2, 20, 15, resolution=res)
        assert ndimage.label(world.cells == FREE)[1] == 1
        assert world.furniture == generate(style, 2, 20, 15).furniture  # placement does not depend on cells
