"""The built-in worlds, and ``load_world`` for names, generated buildings and map files.

``load_world(name_or_path)`` accepts:

- a path ending in ``.yaml`` / ``.yml``: a ROS map_server map;
- a path ending in ``.json``: a HouseExpo floor plan;
- ``generated:STYLE[:SEED[:WxH]]``: a generated building (seed 0 and the style's default size if
  left out), for example ``generated:office:7:25x18``;
- a catalogue name (``list_worlds()``).

``seed`` chooses the start pose (a seeded random safe cell, see ``start.choose_start``); it does not
change the building. Without it, the start comes from the source (generated buildings put it in the
middle of the main corridor) or is chosen deterministically. ``resolution`` applies to generated
buildings and HouseExpo plans; a map file keeps its own.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from PIL import Image

from vlmexplore.worlds.generator import (
    DEFAULT_RESOLUTION,
    DEFAULT_SIZES_M,
    GENERATED_LICENSE,
    STYLES,
    generate,
    parse_size,
)
from vlmexplore.worlds.houseexpo import load_houseexpo
from vlmexplore.worlds.map_server import load_map_server, read_map_yaml
from vlmexplore.worlds.start import (
    DEFAULT_ROBOT_RADIUS_M,
    START_MARGIN_M,
    choose_start,
    point_clearance,
    validate_start,
)
from vlmexplore.worlds.world import FREE, World, WorldError

DEFAULT_WORLD = "office"

# re-exported: callers may take the start helpers from here too
__all__ = [
    "CATALOGUE",
    "Entry",
    "choose_start",
    "data_path",
    "default_world_name",
    "list_worlds",
    "load_world",
    "validate_start",
]


@dataclass(frozen=True)
class Entry:
    name: str
    kind: str  # "generated" or "map_server"
    description: str
    license: str
    source: str  # where it came from (generated spec, or repository @ commit : path)
    style: str = ""
    seed: int = 0
    size_m: tuple[float, float] = (0.0, 0.0)
    file: str = ""  # path under vlmexplore/data/worlds/


CATALOGUE: tuple[Entry, ...] = (
    Entry(
        "office",
        "generated",
        "an office floor: a main corridor with offices, meeting rooms, a kitchen and toilets",
        GENERATED_LICENSE,
        "generated:office:4:20x15",
        "office",
        4,
        (20, 15),
    ),
    Entry(
        "apartment",
        "generated",
        "an apartment: a hallway with bedrooms, a bathroom and a study, ending in the living room",
        GENERATED_LICENSE,
        "generated:apartment:5:12x10",
        "apartment",
        5,
        (12, 10),
    ),
    Entry(
        "office_large",
        "generated",
        "a larger, L-shaped office floor with a cross corridor",
        GENERATED_LICENSE,
        "generated:office:0:30x25",
        "office",
        0,
        (30, 25),
    ),
    Entry(
        "large_building",
        "generated",
        "a large building (labs, classrooms, halls) on a grid of long corridors",
        GENERATED_LICENSE,
        "generated:large:0:40x40",
        "large",
        0,
        (40, 40),
    ),
    Entry(
        "tb3_sandbox",
        "map_server",
        "SLAM map of the TurtleBot3 world: a small hexagonal arena with nine pillars",
        "Apache-2.0",
        "ros-navigation/navigation2 @ a3a97043: nav2_bringup/maps/tb3_sandbox.{pgm,yaml}",
        file="nav2/tb3_sandbox.yaml",
    ),
    Entry(
        "depot",
        "map_server",
        "a depot / small warehouse hall with shelving and pillars (AWS depot world)",
        "Apache-2.0",
        "ros-navigation/navigation2 @ a3a97043: nav2_bringup/maps/depot.{pgm,yaml}",
        file="nav2/depot.yaml",
    ),
    Entry(
        "aws_small_house",
        "map_server",
        "SLAM map of a furnished single-storey house (AWS RoboMaker small house world)",
        "MIT-0",
        "aws-robotics/aws-robomaker-small-house-world @ dd44be62: maps/turtlebot3_waffle_pi/map.{pgm,yaml}",
        file="aws_small_house/map.yaml",
    ),
)
_BY_NAME = {e.name: e for e in CATALOGUE}


def default_world_name() -> str:
    return DEFAULT_WORLD


def data_path(relative: str) -> Path:
    """Path of a file bundled under vlmexplore/data/worlds/."""
    return Path(str(resources.files("vlmexplore").joinpath("data", "worlds", *relative.split("/"))))


def _map_size(entry: Entry) -> tuple[float, float]:
    spec = read_map_yaml(data_path(entry.file))
    with Image.open(spec.image) as im:
        w, h = im.size
    return w * spec.resolution, h * spec.resolution


def list_worlds() -> list[dict[str, str]]:
    """The catalogue: name, kind, size, source, license, description."""
    out = []
    for e in CATALOGUE:
        if e.kind == "generated":
            w, h = e.size_m
            size = f"{w:g} x {h:g} m"
        else:
            try:
                w, h = _map_size(e)
                size = f"{w:g} x {h:g} m"
            except (WorldError, OSError):
                size = "?"
        out.append(
            {
                "name": e.name,
                "kind": e.kind,
                "size": size,
                "source": e.source,
                "license": e.license,
                "description": e.description,
            }
        )
    return out


def _parse_generated(spec: str) -> tuple[str, int, tuple[float, float] | None]:
    parts = spec.split(":")
    if len(parts) < 2 or len(parts) > 4 or parts[0] != "generated":
        raise WorldError(
            f"{spec!r} is not generated:STYLE[:SEED[:WxH]] (for example generated:office:7:20x15)"
        )
    style = parts[1]
    if style not in STYLES:
        raise WorldError(f"{spec!r}: unknown building style {style!r} (choose from {', '.join(STYLES)})")
    seed = 0
    if len(parts) >= 3 and parts[2] != "":
        if not parts[2].isdigit():
            raise WorldError(f"{spec!r}: the seed must be a non-negative integer, not {parts[2]!r}")
        seed = int(parts[2])
    size = parse_size(parts[3]) if len(parts) == 4 else None
    return style, seed, size


def _check_resolution(resolution: float | None) -> None:
    if resolution is not None and not (math.isfinite(resolution) and resolution > 0):
        raise WorldError(f"resolution must be > 0 metres per cell, not {resolution}")


def _fixed_resolution(world: World, resolution: float | None) -> None:
    if resolution is not None and abs(resolution - world.resolution) > 1e-9 * max(1.0, world.resolution):
        raise WorldError(
            f"{world.name} is a map file with a fixed resolution of {world.resolution:g} m; "
            "--resolution applies to generated buildings and HouseExpo plans"
        )


def _load(name_or_path: str, resolution: float | None) -> World:
    text = str(name_or_path).strip()
    lower = text.lower()
    if lower.endswith((".yaml", ".yml")):
        world = load_map_server(text)
        _fixed_resolution(world, resolution)
        return world
    if lower.endswith(".json"):
        return load_houseexpo(text, resolution=resolution)
    if lower.startswith("generated:"):
        style, seed, size = _parse_generated(text)
        w, h = size if size is not None else DEFAULT_SIZES_M[style]
        return generate(style, seed, w, h, DEFAULT_RESOLUTION if resolution is None else resolution)
    entry = _BY_NAME.get(text)
    if entry is None:
        if Path(text).exists():
            raise WorldError(f"{text}: unknown world file type (use a map_server .yaml or a HouseExpo .json)")
        names = ", ".join(e.name for e in CATALOGUE)
        raise WorldError(
            f"unknown world {text!r} (built in: {names}; or a .yaml / .json path, or generated:STYLE:SEED)"
        )
    if entry.kind == "generated":
        w, h = entry.size_m
        world = generate(
            entry.style,
            entry.seed,
            w,
            h,
            DEFAULT_RESOLUTION if resolution is None else resolution,
            name=entry.name,
        )
    else:
        world = load_map_server(data_path(entry.file), name=entry.name)
        _fixed_resolution(world, resolution)
        world.source = entry.source
    world.license = entry.license
    return world


def load_world(name_or_path: str, seed: int | None = None, resolution: float | None = None) -> World:
    """Load a world by catalogue name, generated spec or file path (see the module docstring)."""
    _check_resolution(resolution)
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or seed < 0):
        raise WorldError(f"the start seed must be a non-negative integer, not {seed!r}")
    world = _load(name_or_path, resolution)
    if seed is not None:
        world.start = choose_start(world, DEFAULT_ROBOT_RADIUS_M, seed)
    elif world.start is None or not _start_ok(world, world.start):
        world.start = choose_start(world, DEFAULT_ROBOT_RADIUS_M)
    return world


def _start_ok(world: World, start: tuple[float, float, float]) -> bool:
    row, col = world.world_to_cell(start[0], start[1])
    if not (0 <= row < world.height and 0 <= col < world.width) or world.cells[row, col] != FREE:
        return False
    return point_clearance(world, start[0], start[1]) >= DEFAULT_ROBOT_RADIUS_M + START_MARGIN_M
