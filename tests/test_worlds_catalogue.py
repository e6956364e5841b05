"""The built-in catalogue, load_world, and the worlds CLI."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from vlmexplore.commands.main import main
from vlmexplore.worlds import catalogue
from vlmexplore.worlds.catalogue import (
    WORLD_SETS,
    data_path,
    default_world_name,
    expand_world_set,
    list_worlds,
    load_world,
    register_world_format,
    world_formats,
)
from vlmexplore.worlds.start import validate_start
from vlmexplore.worlds.world import FREE, OUT_OF_BOUNDS, WALL, World, WorldError

NAMES = [w["name"] for w in list_worlds()]


def test_catalogue_lists_worlds() -> None:
    rows = list_worlds()
    assert default_world_name() == "office" and "office" in NAMES
    assert {
        "apartment", "office_large", "large_building", "tb3_sandbox", "depot", "warehouse", "aws_small_house"
    } <= set(NAMES)
    for row in rows:
        assert set(row) >= {"name", "kind", "size", "source", "license"}
        assert row["license"] and row["source"] and row["size"].endswith(" m")
        assert "GPL" not in row["license"]


@pytest.mark.parametrize("name", NAMES)
def test_every_catalogue_world_loads(name: str) -> None:
    world = load_world(name)
    assert world.name == name and world.license
    assert (world.cells == FREE).sum() > 1000
    assert world.start is not None
    validate_start(world, *world.start, robot_radius_m=0.18)


def test_bundled_maps_are_the_files_named_in_notice() -> None:
    notice = (Path(__file__).resolve().parents[1] / "NOTICE").read_text()
    for entry in catalogue.CATALOGUE:
        if entry.kind != "map_server":
            continue
        assert data_path(entry.file).is_file()
        assert f"src/vlmexplore/data/worlds/{entry.file.rsplit('.', 1)[0]}" in notice, entry.name
        assert f'(world "{entry.name}")' in notice


def test_office_size() -> None:
    world = load_world("office")
    w, h = world.size_m
    assert 19 < w < 23 and 14 < h < 18


def test_generated_names() -> None:
    a = load_world("generated:apartment:3:15x12")
    assert a.source == "generated:apartment:3:15x12" and 15 < a.size_m[0] < 17 and 12 < a.size_m[1] < 14
    assert np.array_equal(
        load_world("generated:office:7").cells, load_world("generated:office:7:20x15").cells
    )
    assert load_world("generated:large:0:40x40").cells.shape == load_world("large_building").cells.shape
    for bad, word in [
        ("generated:castle:1", "style"),
        ("generated:office:x", "seed"),
        ("generated:office:1:5x5", "outside"),
        ("generated:office:1:20by15", "WxH"),
        ("nowhere", "unknown world"),
    ]:
        with pytest.raises(WorldError, match=word):
            load_world(bad)


def test_seed_moves_the_start_not_the_building() -> None:
    base = load_world("office")
    seeded = [load_world("office", seed=s) for s in (1, 2)]
    for w in seeded:
        assert np.array_equal(w.cells, base.cells)
        assert w.start is not None
        validate_start(w, *w.start, robot_radius_m=0.18)
    assert seeded[0].start != seeded[1].start
    assert load_world("office", seed=1).start == seeded[0].start


def test_resolution() -> None:
    assert load_world("office", resolution=0.1).resolution == 0.1
    with pytest.raises(WorldError, match="fixed resolution"):
        load_world("depot", resolution=0.1)
    assert load_world("depot", resolution=0.05).resolution == 0.05
    with pytest.raises(WorldError, match="resolution"):
        load_world("office", resolution=-1.0)


def test_show_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["worlds", "show", "office", "--json"]) == 0
    facts = json.loads(capsys.readouterr().out)
    world = load_world("office")
    counts = np.bincount(world.cells.ravel(), minlength=3)
    assert facts["name"] == "office" and facts["resolution"] == world.resolution
    assert (facts["width"], facts["height"]) == (world.width, world.height)
    assert facts["origin"] == list(world.origin) and len(facts["start"]) == 3
    assert facts["free_cells"] == counts[FREE] and facts["occupied_cells"] == counts[WALL]
    assert facts["out_of_bounds_cells"] == counts[OUT_OF_BOUNDS]
    assert (
        facts["free_cells"] + facts["occupied_cells"] + facts["out_of_bounds_cells"]
        == world.width * world.height
    )
    assert facts["size_m"] == pytest.approx(list(world.size_m))
    assert facts["source"] and facts["license"]


def test_show_png_is_flipped(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "w.png"
    assert main(["worlds", "show", "tb3_sandbox", "--png", str(out)]) == 0
    assert "tb3_sandbox" in capsys.readouterr().out
    world = load_world("tb3_sandbox")
    with Image.open(out) as im:
        img = np.asarray(im.convert("RGB"))
    assert img.shape == (world.height, world.width, 3)
    flipped = world.cells[::-1]
    assert np.all(img[flipped == WALL] == 0)
    free_px = img[flipped == FREE]
    assert (free_px == 255).all(axis=1).mean() > 0.95  # white, but for the start marker
    assert (img[flipped == OUT_OF_BOUNDS] == 160).all(axis=1).mean() > 0.99
    red = (img[..., 0] > 150) & (img[..., 1] < 80)
    assert world.start is not None
    r, c = world.world_to_cell(world.start[0], world.start[1])
    assert red[world.height - 1 - r, c]  # the start marker, at the flipped row


def test_show_start(capsys: pytest.CaptureFixture[str]) -> None:
    world = load_world("office")
    assert world.start is not None
    x, y, _ = world.start
    assert main(["worlds", "show", "office", "--json", "--start", f"{x},{y},1.0"]) == 0
    assert json.loads(capsys.readouterr().out)["start"] == [x, y, 1.0]
    assert main(["worlds", "show", "office", "--start=-0.6,-0.6"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "out of bounds" in err[0]
    assert main(["worlds", "show", "office", "--start", "0,0"]) == 2
    assert "inside a wall" in capsys.readouterr().err


def test_list_table(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["worlds", "list"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].split()[:3] == ["NAME", "KIND", "SIZE"]
    assert len(out) == 1 + len(NAMES)
    assert main(["worlds", "list", "--json"]) == 0
    assert [r["name"] for r in json.loads(capsys.readouterr().out)] == NAMES


def test_command_line_process(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("image: m.pgm\norigin: [0, 0, 0]\n")
    proc = subprocess.run(
        [sys.executable, "-m", "vlmexplore.commands.main", "worlds", "show", str(bad)], capture_output=True, text=True
    )
    assert proc.returncode == 2 and proc.stdout == ""
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "resolution" in lines[0] and "bad.yaml" in lines[0]
    ok = subprocess.run(
        [sys.executable, "-m", "vlmexplore.commands.main", "worlds", "show", "office"], capture_output=True, text=True
    )
    assert ok.returncode == 0 and "office" in ok.stdout


def test_world_sets_name_catalogue_worlds() -> None:
    assert set(WORLD_SETS["real"]) == {"tb3_sandbox", "depot", "warehouse", "aws_small_house"}
    assert set(WORLD_SETS["generated"]) | set(WORLD_SETS["real"]) == set(WORLD_SETS["catalogue"])
    assert list(WORLD_SETS["catalogue"]) == NAMES
    assert not set(WORLD_SETS) & set(NAMES)  # a set name never hides a world
    assert expand_world_set("real") == list(WORLD_SETS["real"])
    assert expand_world_set("office") == ["office"] and expand_world_set("a/b.yaml") == ["a/b.yaml"]
    with pytest.raises(WorldError, match="set of worlds.*bench --worlds"):
        load_world("real")


def test_bench_expands_a_world_set() -> None:
    from vlmexplore.eval.bench import expand_worlds

    assert expand_worlds("real") == [(n, n) for n in WORLD_SETS["real"]]
    assert [label for label, _ in expand_worlds("generated,depot")] == [*WORLD_SETS["generated"], "depot"]


def test_unknown_world_suggests_the_near_name() -> None:
    with pytest.raises(WorldError, match="did you mean 'office'.*WxH"):
        load_world("ofice")


def test_unknown_file_type_lists_the_formats(tmp_path: Path) -> None:
    odd = tmp_path / "plan.dxf"
    odd.write_text("")
    with pytest.raises(WorldError, match=r"unknown world file type.*\.yaml.*\.json"):
        load_world(str(odd))


@pytest.fixture
def formats(monkeypatch: pytest.MonkeyPatch) -> None:
    """Registrations made by a test are undone after it."""
    monkeypatch.setattr(catalogue, "_FORMATS", dict(catalogue._FORMATS))


def _load_ascii(text: str, resolution: float | None) -> World:
    """A toy format: one character per cell, '#' wall, '.' free, anything else out of bounds; the
    first line is the top row."""
    rows = Path(text).read_text().splitlines()
    lut = {"#": WALL, ".": FREE}
    cells = np.array([[lut.get(ch, OUT_OF_BOUNDS) for ch in row] for row in rows[::-1]], dtype=np.uint8)
    return World(Path(text).stem, cells, 0.1 if resolution is None else resolution, source=text)


def test_a_registered_format_loads_through_the_catalogue(tmp_path: Path, formats: None) -> None:
    plan = tmp_path / "hall.ascii"
    plan.write_text("\n".join(["#" * 40] + ["#" + "." * 38 + "#"] * 18 + ["#" * 40]))
    with pytest.raises(WorldError, match="unknown world file type"):
        load_world(str(plan))
    register_world_format("ascii", _load_ascii, suffixes=(".ASCII",), description="a character map")
    assert "ascii" in [f.name for f in world_formats()]
    world = load_world(str(plan))
    assert world.name == "hall" and world.cells.shape == (20, 40) and world.resolution == 0.1
    assert (world.cells == FREE).sum() == 38 * 18
    assert world.start is not None  # load_world still chooses a safe start for a new format
    validate_start(world, *world.start, robot_radius_m=0.18)
    assert load_world(str(plan), resolution=0.2).resolution == 0.2


def test_a_prefix_format_and_conflicts(formats: None) -> None:
    made: list[str] = []

    def toy(text: str, resolution: float | None) -> World:
        made.append(text)
        return load_world("generated:apartment:1")

    register_world_format("toy", toy, prefix="toy:")
    assert load_world("toy:kitchen").cells.shape == load_world("generated:apartment:1").cells.shape
    assert made == ["toy:kitchen"]
    with pytest.raises(ValueError, match="already belongs to 'map_server'"):
        register_world_format("other", toy, suffixes=(".yaml",))
    with pytest.raises(ValueError, match="already registered"):
        register_world_format("toy", toy, prefix="toy2:")
    with pytest.raises(ValueError, match="suffix or a prefix"):
        register_world_format("none", toy)
    register_world_format("yaml2", toy, suffixes=(".yaml",), replace=True)
    assert load_world("anything.yaml") is not None and made[-1] == "anything.yaml"
    assert ".yaml" not in next(f for f in world_formats() if f.name == "map_server").suffixes
