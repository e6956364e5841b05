"""The built-in worlds, named world sets, and ``load_world`` for names, generated buildings and files.

``load_world(name_or_path)`` accepts:

- a path ending in ``.yaml`` / ``.yml``: a ROS map_server map;
- a path ending in ``.json``: a HouseExpo floor plan;
- ``generated:STYLE[:SEED[:WxH]][:bare]``: a generated building (seed 0 and the style's default
  size if left out), for example ``generated:office:7:25x18``; furnished, with some rooms unlit,
  unless it ends in ``:bare``;
- a catalogue name (``list_worlds()``).

``seed`` chooses the start pose (a seeded random safe cell, see ``start.choose_start``); it does not
change the building. Without it, the start comes from the source (generated buildings put it in the
middle of the main corridor) or is chosen deterministically. ``resolution`` applies to generated
buildings and HouseExpo plans; a map file keeps its own.

World sets (``WORLD_SETS``, ``expand_world_set``) name groups of catalogue worlds for ``bench
--worlds``: ``real`` (the bundled real maps), ``generated`` and ``catalogue`` (every world).

Adding a world format
---------------------
A format is a loader registered for a file suffix or a spec prefix, not a branch in
``load_world``. Write ``load_myformat(text: str, resolution: float | None) -> World`` (raise
``WorldError`` with a one-line message for bad input; see ``worlds/houseexpo.py`` for a
complete loader), then register it once, at import time, in this module's format table::

    register_world_format("myformat", load_myformat, suffixes=(".myf",),
                          description="my lab's map files")

or, for a spec such as ``mysim:ROOM:7``, ``prefix="mysim:"``. Prefixes are tried before suffixes,
and both match case-insensitively. A loader that lives outside the package registers the same way
before calling ``load_world``; ``world_formats()`` lists what is registered.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Callable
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
)
from vlmexplore.worlds.world import FREE, World, WorldError

DEFAULT_WORLD = "office"

__all__ = [
    "CATALOGUE",
    "WORLD_SETS",
    "Entry",
    "WorldFormat",
    "WorldLoader",
    "data_path",
    "default_world_name",
    "expand_world_set",
    "list_worlds",
    "load_world",
    "register_world_format",
    "world_formats",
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
        "warehouse",
        "map_server",
        "a large warehouse with racks and aisles (AWS small warehouse world), 30 x 50 m at 3 cm",
        "Apache-2.0",
        "ros-navigation/navigation2 @ a3a97043: nav2_bringup/maps/warehouse.{pgm,yaml}",
        file="nav2/warehouse.yaml",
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

# Named groups of catalogue worlds, for ``bench --worlds real`` and the like.
WORLD_SETS: dict[str, tuple[str, ...]] = {
    "real": tuple(e.name for e in CATALOGUE if e.kind == "map_server"),
    "generated": tuple(e.name for e in CATALOGUE if e.kind == "generated"),
    "catalogue": tuple(e.name for e in CATALOGUE),
}


def default_world_name() -> str:
    return DEFAULT_WORLD


def expand_world_set(name: str) -> list[str]:
    """The catalogue names of world set ``name``; any other text comes back alone, as it is."""
    return list(WORLD_SETS.get(name.strip(), (name,)))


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


# --- world formats: a registry of loaders -------------------------------------------------------

WorldLoader = Callable[[str, float | None], World]
"""``loader(text, resolution) -> World``: ``text`` is what the user typed (a path or a spec);
``resolution`` is the requested metres per cell, or None for the format's own."""


@dataclass(frozen=True)
class WorldFormat:
    name: str
    load: WorldLoader
    suffixes: tuple[str, ...] = ()  # lower case, with the dot: (".yaml", ".yml")
    prefix: str = ""  # lower case, for specs: "generated:"
    description: str = ""


_FORMATS: dict[str, WorldFormat] = {}


def register_world_format(
    name: str,
    load: WorldLoader,
    *,
    suffixes: tuple[str, ...] = (),
    prefix: str = "",
    description: str = "",
    replace: bool = False,
) -> WorldFormat:
    """Make ``load_world`` hand paths ending in one of ``suffixes`` (or specs starting with
    ``prefix``) to ``load``. A suffix or prefix that another format holds is an error unless
    ``replace`` (which also replaces a format of the same name)."""
    sufs = tuple(s.lower() if s.startswith(".") else "." + s.lower() for s in suffixes)
    pre = prefix.lower()
    if not sufs and not pre:
        raise ValueError(f"world format {name!r} needs at least one suffix or a prefix")
    if replace:
        _FORMATS.pop(name, None)
    elif name in _FORMATS:
        raise ValueError(f"world format {name!r} is already registered")
    for other in list(_FORMATS.values()):
        taken = set(sufs) & set(other.suffixes)
        if taken or (pre and pre == other.prefix):
            if not replace:
                what = ", ".join(sorted(taken)) or pre
                raise ValueError(f"world format {name!r}: {what} already belongs to {other.name!r}")
            _FORMATS[other.name] = WorldFormat(
                other.name,
                other.load,
                tuple(s for s in other.suffixes if s not in taken),
                "" if pre == other.prefix else other.prefix,
                other.description,
            )
    fmt = WorldFormat(name, load, sufs, pre, description)
    _FORMATS[name] = fmt
    return fmt


def world_formats() -> list[WorldFormat]:
    """The registered formats, in registration order."""
    return list(_FORMATS.values())


def _format_for(text: str) -> WorldFormat | None:
    lower = text.lower()
    for fmt in _FORMATS.values():
        if fmt.prefix and lower.startswith(fmt.prefix):
            return fmt
    for fmt in _FORMATS.values():
        if fmt.suffixes and lower.endswith(fmt.suffixes):
            return fmt
    return None


def _fixed_resolution(world: World, resolution: float | None) -> None:
    if resolution is not None and abs(resolution - world.resolution) > 1e-9 * max(1.0, world.resolution):
        raise WorldError(
            f"{world.name} is a map file with a fixed resolution of {world.resolution:g} m; "
            "--resolution applies to generated buildings and HouseExpo plans"
        )


def _load_map_server(text: str, resolution: float | None) -> World:
    world = load_map_server(text)
    _fixed_resolution(world, resolution)
    return world


def _load_houseexpo(text: str, resolution: float | None) -> World:
    return load_houseexpo(text, resolution=resolution)


def _parse_generated(spec: str) -> tuple[str, int, tuple[float, float] | None]:
    parts = spec.split(":")
    if len(parts) < 2 or len(parts) > 4 or parts[0].lower() != "generated":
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


def _load_generated(text: str, resolution: float | None) -> World:
    bare = text.lower().endswith(":bare")  # no furniture, no unlit rooms
    style, seed, size = _parse_generated(text[: -len(":bare")] if bare else text)
    w, h = size if size is not None else DEFAULT_SIZES_M[style]
    return generate(style, seed, w, h, DEFAULT_RESOLUTION if resolution is None else resolution,
                    furniture=not bare, dark_rooms=not bare)


register_world_format(
    "map_server", _load_map_server, suffixes=(".yaml", ".yml"), description="a ROS map_server map"
)
register_world_format("houseexpo", _load_houseexpo, suffixes=(".json",), description="a HouseExpo floor plan")
register_world_format(
    "generated",
    _load_generated,
    prefix="generated:",
    description="a generated building, generated:STYLE[:SEED[:WxH]][:bare]",
)


# --- loading ------------------------------------------------------------------------------------


def _check_resolution(resolution: float | None) -> None:
    if resolution is not None and not (math.isfinite(resolution) and resolution > 0):
        raise WorldError(f"resolution must be > 0 metres per cell, not {resolution}")


def _unknown(text: str) -> WorldError:
    if Path(text).exists():
        kinds = "; ".join(
            f"{'/'.join(f.suffixes)} ({f.description or f.name})" for f in _FORMATS.values() if f.suffixes
        )
        return WorldError(f"{text}: unknown world file type (known: {kinds})")
    if text in WORLD_SETS:
        return WorldError(
            f"{text!r} is a set of worlds ({', '.join(WORLD_SETS[text])}); name one world here, "
            "or use the set with bench --worlds"
        )
    close = difflib.get_close_matches(text, list(_BY_NAME), n=1, cutoff=0.6)
    hint = f"did you mean {close[0]!r}? " if close else ""
    names = ", ".join(e.name for e in CATALOGUE)
    return WorldError(
        f"unknown world {text!r}; {hint}built in: {names}; or a .yaml / .json path, "
        "or generated:STYLE[:SEED[:WxH]]"
    )


def _load(name_or_path: str, resolution: float | None) -> World:
    text = str(name_or_path).strip()
    fmt = _format_for(text)
    if fmt is not None:
        return fmt.load(text, resolution)
    entry = _BY_NAME.get(text)
    if entry is None:
        raise _unknown(text)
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
