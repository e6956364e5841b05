"""HouseExpo JSON floor plans."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy import ndimage

from external import WORLDS_ENV, external_worlds
from vlmexplore.commands.main import main
from vlmexplore.worlds.houseexpo import load_houseexpo
from vlmexplore.worlds.world import FREE, OUT_OF_BOUNDS, WALL, WorldError

EXTERNAL = external_worlds()

# Two 4 x 3 m rooms side by side, split by a 0.1 m thick interior wall (a notch in the polygon)
# with a 1 m doorway between y = 1.0 and y = 2.0.
VERTS = [
    [0, 0],
    [4, 0],
    [4, 1.0],
    [4.1, 1.0],
    [4.1, 0],
    [8.1, 0],
    [8.1, 3],
    [4.1, 3],
    [4.1, 2.0],
    [4.0, 2.0],
    [4.0, 3],
    [0, 3],
]
PLAN = {
    "id": "test_two_rooms",
    "room_num": 2,
    "bbox": {"min": [0, 0], "max": [8.1, 3]},
    "verts": VERTS,
    "room_category": {"Bedroom": [[0, 0, 4, 3]], "Kitchen": [[4.1, 0, 8.1, 3]]},
}


def write(tmp_path: Path, doc: object, name: str = "plan.json") -> Path:
    path = tmp_path / name
    path.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    return path


def test_two_rooms_rasterised(tmp_path: Path) -> None:
    world = load_houseexpo(write(tmp_path, PLAN))
    assert world.resolution == 0.05 and world.name == "plan"
    free = world.cells == FREE
    area = free.sum() * world.resolution**2
    assert 22.0 < area < 24.3  # 24.3 m2 of polygon, less the walls drawn on its boundary
    # outside the polygon is out of bounds, with a margin all round
    assert np.all(world.cells[0] == OUT_OF_BOUNDS) and np.all(world.cells[:, -1] == OUT_OF_BOUNDS)
    # one free region, joined through the doorway only
    lab, n = ndimage.label(free)
    assert n == 1
    r, c = world.world_to_cell(4.05, 0.5)
    assert world.cells[r, c] != FREE  # the thin interior wall is closed
    r, c = world.world_to_cell(4.05, 1.5)
    assert world.cells[r, c] == FREE  # the doorway is open
    # walls enclose the free space: every free cell's 4-neighbours are free or wall
    pad = np.pad(world.cells, 1, constant_values=OUT_OF_BOUNDS)
    for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1)):
        nb = pad[1 + dr : 1 + dr + world.height, 1 + dc : 1 + dc + world.width]
        assert not np.any(free & (nb == OUT_OF_BOUNDS))
    assert np.any(world.cells == WALL)


def test_room_labels(tmp_path: Path) -> None:
    world = load_houseexpo(write(tmp_path, PLAN))
    assert sorted(world.label_names.values()) == ["Bedroom", "Kitchen"]
    assert world.labels is not None
    ids = {v: k for k, v in world.label_names.items()}
    assert world.labels[world.world_to_cell(2.0, 1.5)] == ids["Bedroom"]
    assert world.labels[world.world_to_cell(6.0, 1.5)] == ids["Kitchen"]
    assert np.all(world.labels[world.cells != FREE] == 0)


def test_resolution_is_chosen(tmp_path: Path) -> None:
    path = write(tmp_path, PLAN)
    fine, coarse = load_houseexpo(path, resolution=0.025), load_houseexpo(path, resolution=0.1)
    assert fine.resolution == 0.025 and coarse.resolution == 0.1
    for w in (fine, coarse):
        area = (w.cells == FREE).sum() * w.resolution**2
        assert 20.0 < area < 24.3
        assert ndimage.label(w.cells == FREE)[1] == 1


@pytest.mark.skipif(EXTERNAL is None or not (EXTERNAL / "houseexpo").is_dir(), reason=f"no houseexpo/ under ${WORLDS_ENV}")
def test_external_sample_loads() -> None:
    for path in (EXTERNAL or Path()).joinpath("houseexpo").glob("*.json"):
        world = load_houseexpo(path)
        doc = json.loads(path.read_text())
        assert set(world.label_names.values()) == set(doc["room_category"])
        w, h = world.size_m
        bw = doc["bbox"]["max"][0] - doc["bbox"]["min"][0]
        assert bw < w < bw + 1.0
        assert (world.cells == FREE).sum() > 0


BAD = {
    "malformed": ("{ not json", "malformed JSON"),
    "not an object": ([1, 2, 3], "HouseExpo"),
    "no verts": ({"id": "x"}, "verts"),
    "two verts": ({"verts": [[0, 0], [1, 1]]}, "verts"),
    "bad point": ({"verts": [[0, 0], [1, "a"], [1, 1]]}, "point 1"),
    "bad box": ({"verts": VERTS, "room_category": {"Bedroom": [[0, 0, 1]]}}, "Bedroom"),
    "bad categories": ({"verts": VERTS, "room_category": [1]}, "room_category"),
    "flat polygon": ({"verts": [[0, 0], [0, 0], [0, 0]]}, "no free cell"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input(tmp_path: Path, case: str, capsys: pytest.CaptureFixture[str]) -> None:
    doc, word = BAD[case]
    path = write(tmp_path, doc)
    with pytest.raises(WorldError, match=word):
        load_houseexpo(path)
    assert main(["worlds", "show", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and word in err[0]


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(WorldError, match="not found"):
        load_houseexpo(tmp_path / "none.json")
