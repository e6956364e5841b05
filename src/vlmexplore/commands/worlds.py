"""``vlmexplore worlds list`` and ``vlmexplore worlds show NAME|PATH``.

The world modules (NumPy, Pillow, OpenCV, the generator) are imported when a sub-command runs, not
when the parser is built: every ``vlmexplore`` command builds this parser, and most never load a
world here.
"""

from __future__ import annotations

import argparse
import json
import math
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from vlmexplore.worlds.world import World


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "worlds",
        help="list the built-in worlds, or show one",
        description="List the built-in worlds, or show the facts of one: a catalogue name, "
        "generated:STYLE[:SEED[:WxH]], a ROS map_server .yaml or a HouseExpo .json. The start pose "
        "'worlds show' prints is the one 'explore' uses unless --start or --random-start is given.",
    )
    sub = parser.add_subparsers(dest="worlds_command", metavar="{list,show}")
    p_list = sub.add_parser("list", help="the built-in worlds")
    p_list.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p_list.set_defaults(func=_cmd_list)
    p_show = sub.add_parser("show", help="facts about a world (a name, a map .yaml, a HouseExpo .json)")
    p_show.add_argument(
        "world",
        nargs="?",
        default=None,
        help="a catalogue name, generated:STYLE[:SEED[:WxH]], or a .yaml/.json path (default: the catalogue's "
        "default world, the one explore uses)",
    )
    p_show.add_argument("--json", action="store_true", help="print JSON")
    p_show.add_argument("--png", metavar="FILE", help="write a picture of the ground truth (+y up)")
    p_show.add_argument("--labels", action="store_true", help="tint rooms in the picture")
    p_show.add_argument(
        "--seed",
        type=int,
        default=None,
        help="show the random safe start pose this seed chooses (as explore --random-start --seed N)",
    )
    p_show.add_argument(
        "--resolution", type=float, default=None, help="metres per cell (generated / HouseExpo)"
    )
    p_show.add_argument(
        "--start", metavar="X,Y[,YAW]", default=None, help="check this start pose (m, m, rad)"
    )
    p_show.add_argument(
        "--robot-radius", type=float, default=None,
        help="robot radius (m) for --start (default: the paper's robot, as 'explore' checks a start)"
    )
    p_show.set_defaults(func=_cmd_show)
    parser.set_defaults(func=lambda args: (parser.print_help(), 2)[1])


def _cmd_list(args: argparse.Namespace) -> int:
    from vlmexplore.worlds.catalogue import list_worlds

    rows = list_worlds()
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    cols = ("name", "kind", "size", "license", "source")
    widths = {c: max(len(c), *(len(r[c]) for r in rows)) for c in cols}
    print("  ".join(c.upper().ljust(widths[c]) for c in cols).rstrip())
    for r in rows:
        print("  ".join(r[c].ljust(widths[c]) for c in cols).rstrip())
    return 0


def world_facts(world: World, typed: str | None = None) -> dict[str, Any]:
    """What ``worlds show`` prints; ``typed`` is what the user typed (the world is named by
    :func:`~vlmexplore.worlds.label.world_label`, as in episode folders and reports)."""
    import numpy as np

    from vlmexplore.worlds.label import world_label
    from vlmexplore.worlds.world import FREE, OUT_OF_BOUNDS, WALL

    counts = np.bincount(world.cells.ravel(), minlength=3)
    w_m, h_m = world.size_m
    free = world.cells == FREE
    rooms: dict[str, int] = {}
    if world.labels is not None:
        present = np.unique(world.labels[free & (world.labels > 0)])
        for i in present.tolist():
            name = world.label_names.get(int(i), str(i))
            rooms[name] = rooms.get(name, 0) + 1
    start = list(world.start) if world.start is not None else None
    return {
        "name": world_label(typed) if typed else world.name,
        "resolution": world.resolution,
        "width": world.width,
        "height": world.height,
        "origin": list(world.origin),
        "size_m": [round(w_m, 6), round(h_m, 6)],
        "free_cells": int(counts[FREE]),
        "occupied_cells": int(counts[WALL]),
        "out_of_bounds_cells": int(counts[OUT_OF_BOUNDS]),
        "free_area_m2": round(float(counts[FREE]) * world.resolution**2, 3),
        "start": start,
        "rooms": rooms,
        "source": world.source,
        "license": world.license,
    }


def _cmd_show(args: argparse.Namespace) -> int:
    from vlmexplore.worlds.catalogue import default_world_name, load_world
    from vlmexplore.worlds.render import save_png, world_image
    from vlmexplore.worlds.start import DEFAULT_ROBOT_RADIUS_M, parse_start, validate_start
    from vlmexplore.worlds.world import WorldError

    name = args.world if args.world is not None else default_world_name()
    world = load_world(name, seed=args.seed, resolution=args.resolution)
    if args.start is not None:
        radius = DEFAULT_ROBOT_RADIUS_M if args.robot_radius is None else args.robot_radius
        if not (math.isfinite(radius) and radius > 0):
            raise WorldError(f"--robot-radius must be > 0, not {radius}")
        x, y, yaw = parse_start(args.start)
        world.start = validate_start(world, x, y, yaw, radius)
    facts = world_facts(world, name)
    if args.png:
        try:
            save_png(args.png, world_image(world, world.start, labels=args.labels))
        except OSError as exc:
            raise WorldError(f"cannot write {args.png}: {exc.strerror or exc}") from None
    if args.json:
        print(json.dumps(facts, indent=2))
        return 0
    start = facts["start"]
    print(f"world      {facts['name']}")
    print(f"source     {facts['source']}")
    if facts["license"]:
        print(f"license    {facts['license']}")
    print(
        f"grid       {facts['width']} x {facts['height']} cells at {facts['resolution']:g} m "
        f"({facts['size_m'][0]:g} x {facts['size_m'][1]:g} m), origin "
        f"({facts['origin'][0]:g}, {facts['origin'][1]:g}, {facts['origin'][2]:g})"
    )
    print(
        f"cells      {facts['free_cells']} free ({facts['free_area_m2']:g} m2), {facts['occupied_cells']} wall, "
        f"{facts['out_of_bounds_cells']} out of bounds"
    )
    if start is not None:
        print(f"start      x {start[0]:.2f} m, y {start[1]:.2f} m, yaw {start[2]:.2f} rad")
    if facts["rooms"]:
        print(
            "rooms      " + ", ".join(f"{n} x{c}" if c > 1 else n for n, c in sorted(facts["rooms"].items()))
        )
    if args.png:
        print(f"picture    {args.png}")
    return 0
