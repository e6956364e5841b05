"""map_server YAML + image loading: real maps, synthetic images, and bad input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from PIL import Image

from external import WORLDS_ENV, external_worlds
from vlmexplore.commands.main import main
from vlmexplore.worlds.map_server import load_map_server, map_server_values
from vlmexplore.worlds.world import FREE, OUT_OF_BOUNDS, WALL, WorldError

EXTERNAL = external_worlds()
EXTERNAL_YAMLS = sorted(EXTERNAL.glob("**/*.yaml")) if EXTERNAL is not None else []


def expected_classes(yaml_path: Path) -> np.ndarray:
    """map_server's rules, computed independently: per-pixel channel mean, negate, thresholds."""
    doc = yaml.safe_load(yaml_path.read_text())
    with Image.open(yaml_path.parent / doc["image"]) as opened:
        img = opened.convert("L") if opened.mode == "1" else opened.copy()
    mode = doc.get("mode", "trinary")
    arr = np.asarray(img)
    if arr.dtype == np.uint16:
        arr = (arr >> 8).astype(np.uint8)
    arr = arr.astype(np.float64)
    if arr.ndim == 3:
        if img.mode == "RGBA" and mode != "trinary":
            arr = arr[..., :3]
        arr = arr.mean(axis=2)
    if doc.get("negate", 0):
        arr = 255.0 - arr
    p = (255.0 - arr) / 255.0
    out = np.full(arr.shape, OUT_OF_BOUNDS, dtype=np.uint8)
    out[p < doc.get("free_thresh", 0.196)] = FREE
    out[p > doc.get("occupied_thresh", 0.65)] = WALL
    return out[::-1]  # image row 0 is the top


def image_mode(path: Path) -> str:
    with Image.open(path) as im:
        return im.mode


def counts(cells: np.ndarray) -> tuple[int, int, int]:
    c = np.bincount(cells.ravel(), minlength=3)
    return int(c[FREE]), int(c[WALL]), int(c[OUT_OF_BOUNDS])


@pytest.mark.skipif(not EXTERNAL_YAMLS, reason=f"no map_server YAML under ${WORLDS_ENV}")
@pytest.mark.parametrize("path", EXTERNAL_YAMLS, ids=lambda p: str(p.relative_to(EXTERNAL or ".")))
def test_every_external_map_loads_with_map_server_counts(path: Path) -> None:
    world = load_map_server(path)
    expected = expected_classes(path)
    assert world.cells.shape == expected.shape
    assert counts(world.cells) == counts(expected)
    assert np.array_equal(world.cells, expected)
    doc = yaml.safe_load(path.read_text())
    assert world.resolution == pytest.approx(doc["resolution"])
    assert world.origin == pytest.approx(tuple(doc["origin"]))
    assert counts(world.cells)[0] > 0


def write_map(
    folder: Path, pixels: np.ndarray | Image.Image, name: str = "m", ext: str = "png", **fields
) -> Path:
    image = pixels if isinstance(pixels, Image.Image) else Image.fromarray(pixels)
    image_path = folder / f"{name}.{ext}"
    image.save(image_path)
    doc = {
        "image": image_path.name,
        "resolution": 0.1,
        "origin": [1.0, -2.0, 0.0],
        "negate": 0,
        "occupied_thresh": 0.65,
        "free_thresh": 0.196,
    }
    doc.update(fields)
    doc = {k: v for k, v in doc.items() if v is not None}
    yaml_path = folder / f"{name}.yaml"
    yaml_path.write_text(yaml.safe_dump(doc))
    return yaml_path


def test_orientation_row_zero_is_lowest_y(tmp_path: Path) -> None:
    img = np.full((4, 6), 254, dtype=np.uint8)
    img[0, 0] = 0  # top-left pixel of the image: highest y, lowest x
    world = load_map_server(write_map(tmp_path, img))
    assert world.cells[3, 0] == WALL and counts(world.cells) == (23, 1, 0)
    row, col = world.world_to_cell(1.0 + 0.05, -2.0 + 4 * 0.1 - 0.05)
    assert (row, col) == (3, 0)


def test_rgb_image_averages_channels(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    img = rng.integers(0, 256, size=(30, 40, 3), dtype=np.uint8)
    img[0, :3] = [(200, 100, 0), (255, 255, 0), (90, 89, 89)]
    path = write_map(tmp_path, img)
    world = load_map_server(path)
    assert np.array_equal(world.cells, expected_classes(path))
    assert len(set(counts(world.cells))) == 3 and min(counts(world.cells)) > 0


def test_rgba_trinary_averages_alpha_in(tmp_path: Path) -> None:
    img = np.zeros((2, 2, 4), dtype=np.uint8)
    img[..., :3] = 255
    img[..., 3] = [[255, 0], [255, 255]]  # white but transparent: mean 191.25 -> p = 0.25 -> unknown
    world = load_map_server(write_map(tmp_path, img))
    assert world.cells[1, 1] == OUT_OF_BOUNDS and counts(world.cells) == (3, 0, 1)


def test_16_bit_image_uses_high_byte(tmp_path: Path) -> None:
    img = np.array([[0, 65535, 205 * 256 + 255], [254 * 256, 89 * 256 + 200, 90 * 256]], dtype=np.uint16)
    path = write_map(tmp_path, Image.fromarray(img))
    assert image_mode(path.parent / "m.png").startswith("I")
    world = load_map_server(path)
    # rows flipped: bottom row of the grid is the top row of the image
    assert world.cells[1].tolist() == [WALL, FREE, OUT_OF_BOUNDS]
    assert world.cells[0].tolist() == [FREE, WALL, OUT_OF_BOUNDS]


@pytest.mark.parametrize("ext", ["png", "pbm", "bmp"])
def test_1_bit_image(tmp_path: Path, ext: str) -> None:
    bits = np.ones((20, 30), dtype=bool)
    bits[5:8, :] = False  # a black band
    path = write_map(tmp_path, Image.fromarray(bits).convert("1"), ext=ext)
    assert image_mode(path.parent / f"m.{ext}") == "1"
    world = load_map_server(path)
    assert counts(world.cells) == (20 * 30 - 90, 90, 0)
    assert np.all(world.cells[20 - 8 : 20 - 5] == WALL)


def test_palette_image_uses_colours(tmp_path: Path) -> None:
    grey = np.array([[0, 254, 205], [254, 254, 0]], dtype=np.uint8)
    pal = Image.fromarray(grey).convert("P")
    path = write_map(tmp_path, pal)
    assert image_mode(path.parent / "m.png") == "P"
    assert counts(load_map_server(path).cells) == (3, 2, 1)


def test_odd_thresholds_and_negate(tmp_path: Path) -> None:
    img = np.arange(256, dtype=np.uint8).reshape(16, 16)
    for occ, free, negate in [(0.9, 0.05, 0), (0.5, 0.5, 0), (0.65, 0.196, 1), (1.0, 0.0, 0), (0.3, 0.1, 1)]:
        path = write_map(tmp_path, img, occupied_thresh=occ, free_thresh=free, negate=negate)
        world = load_map_server(path) if np.any(expected_classes(path) == FREE) else None
        if world is not None:
            assert np.array_equal(world.cells, expected_classes(path)), (occ, free, negate)
    # negate swaps black and white
    path = write_map(tmp_path, np.array([[0, 255]], dtype=np.uint8), negate=1)
    assert load_map_server(path).cells.tolist() == [[FREE, WALL]]


def test_scale_mode_values_and_classes(tmp_path: Path) -> None:
    img = np.arange(256, dtype=np.uint8).reshape(16, 16)
    path = write_map(tmp_path, img, mode="scale")
    values, spec = map_server_values(path)
    v = values[::-1].ravel()  # back to image order
    p = (255.0 - np.arange(256)) / 255.0
    mid = (p >= 0.196) & (p <= 0.65)
    assert np.all(v[p > 0.65] == 100) and np.all(v[p < 0.196] == 0)
    assert np.array_equal(v[mid], (1 + 98 * (p[mid] - 0.196) / (0.65 - 0.196)).astype(int))
    world = load_map_server(path)
    assert np.array_equal(world.cells, expected_classes(path))  # graded values are out of bounds


def test_scale_mode_transparent_is_unknown(tmp_path: Path) -> None:
    img = np.full((1, 2, 4), 150, dtype=np.uint8)
    img[0, 1, 3] = 0
    values, _ = map_server_values(write_map(tmp_path, img, mode="scale"))
    assert values[0, 0] > 0 and values[0, 1] == -1


def test_raw_mode(tmp_path: Path) -> None:
    img = np.array([[0, 10, 50, 100, 255]], dtype=np.uint8)
    path = write_map(tmp_path, img, mode="raw")
    values, _ = map_server_values(path)
    assert values[0].tolist() == [0, 10, 50, 100, 255]
    assert load_map_server(path).cells[0].tolist() == [FREE, FREE, OUT_OF_BOUNDS, WALL, OUT_OF_BOUNDS]


def test_painted_occupied_outside(tmp_path: Path) -> None:
    img = np.zeros((60, 80), dtype=np.uint8)  # everything outside the building painted occupied
    img[10:50, 10:70] = 254
    img[30, 10:70] = 0  # an interior wall with a door
    img[30, 35:45] = 254
    world = load_map_server(write_map(tmp_path, img))
    assert counts(world.cells) == (40 * 60 - 50, 60 * 80 - 40 * 60 + 50, 0)


def test_pgm_with_absolute_image_path(tmp_path: Path) -> None:
    img = np.full((10, 10), 254, dtype=np.uint8)
    img[:, 0] = 0
    sub = tmp_path / "images"
    sub.mkdir()
    Image.fromarray(img).save(sub / "a.pgm")
    yml = tmp_path / "a.yaml"
    yml.write_text(f"image: {sub / 'a.pgm'}\nresolution: 0.05\norigin: [0, 0, 0]\n")
    world = load_map_server(yml)
    assert counts(world.cells) == (90, 10, 0) and world.name == "a"


def test_large_map_loads_every_cell(tmp_path: Path) -> None:
    img = np.full((1600, 1000), 254, dtype=np.uint8)
    img[::50] = 0
    world = load_map_server(write_map(tmp_path, img, ext="pgm"))
    assert world.cells.shape == (1600, 1000)
    assert counts(world.cells) == (1568 * 1000, 32 * 1000, 0)
    wall_rows = np.flatnonzero((world.cells == WALL).all(axis=1))
    assert len(wall_rows) == 32 and (np.diff(wall_rows) == 50).all()


BAD = {
    "missing image": ({"image": "nothere.pgm"}, "nothere.pgm"),
    "no resolution": ({"resolution": None}, "resolution"),
    "negative resolution": ({"resolution": -0.05}, "resolution"),
    "zero resolution": ({"resolution": 0}, "resolution"),
    "no origin": ({"origin": None}, "origin"),
    "short origin": ({"origin": [0, 0]}, "origin"),
    "occupied above 1": ({"occupied_thresh": 1.5}, "occupied_thresh"),
    "free below 0": ({"free_thresh": -0.1}, "free_thresh"),
    "free above occupied": ({"free_thresh": 0.8, "occupied_thresh": 0.6}, "free_thresh"),
    "bad mode": ({"mode": "binary"}, "mode"),
    "bad negate": ({"negate": 2}, "negate"),
    "string resolution": ({"resolution": "fine"}, "resolution"),
}


def bad_yaml(tmp_path: Path, case: str) -> tuple[Path, str]:
    img = np.full((5, 5), 254, dtype=np.uint8)
    if case in BAD:
        fields, word = BAD[case]
        return write_map(tmp_path, img, **fields), word
    if case == "not an image":
        path = write_map(tmp_path, img, ext="pgm")
        (tmp_path / "m.pgm").write_text("this is not an image\n")
        return path, "not an image"
    if case == "empty map":
        return write_map(tmp_path, np.zeros((5, 5), dtype=np.uint8)), "no free cell"
    if case == "malformed yaml":
        path = tmp_path / "bad.yaml"
        path.write_text("image: m.png\nresolution: [0.05\norigin: {\n")
        return path, "not valid YAML"
    if case == "not a mapping":
        path = tmp_path / "list.yaml"
        path.write_text("- 1\n- 2\n")
        return path, "map_server"
    if case == "no yaml":
        return tmp_path / "missing.yaml", "missing.yaml"
    raise AssertionError(case)


CASES = [*BAD, "not an image", "empty map", "malformed yaml", "not a mapping", "no yaml"]


@pytest.mark.parametrize("case", CASES)
def test_bad_input_is_a_world_error(tmp_path: Path, case: str) -> None:
    path, word = bad_yaml(tmp_path, case)
    with pytest.raises(WorldError) as info:
        load_map_server(path)
    message = str(info.value)
    assert "\n" not in message and word in message and path.name in message


@pytest.mark.parametrize("case", CASES)
def test_bad_input_on_the_command_line(tmp_path: Path, case: str, capsys: pytest.CaptureFixture[str]) -> None:
    path, word = bad_yaml(tmp_path, case)
    assert main(["worlds", "show", str(path)]) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and word in lines[0] and captured.out == ""
