"""Make the simulator's example pictures: a contact sheet of camera views and a furnished plan.

    python docs/images/views.py [--out docs/images]

Writes ``views.png`` (twelve 640 x 480 camera views, shown at half size, each captioned with the
world and the room it looks into) and ``furnished_office.png`` (the ``office`` catalogue world
from above: each room tinted, unlit rooms grey, furniture in the colours the camera gives it; its
footprints are occupied cells of the ground truth).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from vlmexplore.core.config import SimConfig
from vlmexplore.sim import materials
from vlmexplore.sim.geometry import Geometry
from vlmexplore.sim.render import Renderer
from vlmexplore.worlds.catalogue import load_world
from vlmexplore.worlds.houseexpo import rasterise_houseexpo
from vlmexplore.worlds.render import world_image
from vlmexplore.worlds.start import clearance_map
from vlmexplore.worlds.world import World

# A small HouseExpo plan: a bedroom and a kitchen joined by a doorway, a hallway along them.
HOUSE_VERTS = [
    [0, 0], [4, 0], [4, 1.0], [4.1, 1.0], [4.1, 0], [8.1, 0], [8.1, 3], [4.1, 3], [4.1, 2.0],
    [4.0, 2.0], [4.0, 3], [0, 3],
]
LOOK_AT = {"bedroom": ("bed", "headboard", 2.6), "living room": ("sofa", "sofa_back", 3.0)}
HOUSE_ROOMS = [("Bedroom", (0.0, 0.0, 4.0, 3.0)), ("Kitchen", (4.1, 0.0, 8.1, 3.0))]


def door_view(world: World, room: int, inside: bool = True, back: float = 0.7) -> tuple[float, float, float]:
    """A pose at one of the room's doors, 0.7 m into the room looking at its middle (``inside``),
    or 0.7 m in front of the door looking in; the door farthest from the room's middle."""
    assert world.labels is not None
    rr, cc = np.nonzero(world.labels == room)
    centre = world.cell_to_world(float(rr.mean()), float(cc.mean()))
    best: tuple[float, float, float, float, float] | None = None
    for x0, y0, x1, y1 in world.doors:
        mx, my = (x0 + x1) / 2, (y0 + y1) / 2
        nx, ny = (0.0, 1.0) if x1 - x0 > y1 - y0 else (1.0, 0.0)
        for s in (1.0, -1.0):
            r, c = world.world_to_cell(mx + s * nx * 0.6, my + s * ny * 0.6)
            if world.labels[r, c] == room:
                d = math.hypot(centre[0] - mx, centre[1] - my)
                if best is None or d > best[0]:
                    best = (d, mx, my, s * nx, s * ny)
    if best is None:
        raise SystemExit(f"{world.name}: room {room} has no door")
    _, mx, my, nx, ny = best
    if inside:
        x, y = mx + nx * back, my + ny * back
        return x, y, math.atan2(centre[1] - y, centre[0] - x)
    return mx - nx * back * 2, my - ny * back * 2, math.atan2(ny, nx)


def facing(world: World, room: int, kind: str, back: str, dist: float) -> tuple[float, float, float]:
    """A pose ``dist`` m in front of the first ``kind`` in the room (its ``back`` part behind it),
    looking at it; nearer when that spot is too close to a wall."""
    parts = [b for b in world.furniture if b.room == room]
    item = next(b for b in parts if b.kind == kind)
    rear = min((b for b in parts if b.kind == back), key=lambda b: abs(b.x0 - item.x0) + abs(b.y0 - item.y0))
    cx, cy = (item.x0 + item.x1) / 2, (item.y0 + item.y1) / 2
    dx, dy = cx - (rear.x0 + rear.x1) / 2, cy - (rear.y0 + rear.y1) / 2
    norm = math.hypot(dx, dy)
    dx, dy = dx / norm, dy / norm
    clear = clearance_map(world)
    for d in np.arange(dist, 0.5, -0.1):
        x, y = cx + dx * d, cy + dy * d
        r, c = world.world_to_cell(x, y)
        if clear[r, c] >= 0.35:
            return x, y, math.atan2(-dy, -dx)
    raise SystemExit(f"{world.name}: no place to look at the {kind} from")


def room_of(world: World, name: str, nth: int = 0, dark: bool | None = None) -> int:
    ids = [k for k, v in sorted(world.label_names.items()) if v == name and (dark is None or (k in world.dark) == dark)]
    if len(ids) <= nth:
        raise SystemExit(f"{world.name}: no {name} number {nth}")
    return ids[nth]


def half(img: np.ndarray) -> np.ndarray:
    return np.asarray(Image.fromarray(img).resize((img.shape[1] // 2, img.shape[0] // 2), Image.Resampling.LANCZOS))


def caption(img: np.ndarray, text: str) -> np.ndarray:
    im = Image.fromarray(img)
    d = ImageDraw.Draw(im)
    w = int(d.textlength(text)) + 12
    d.rectangle((0, 0, w, 18), fill=(0, 0, 0))
    d.text((6, 3), text, fill=(255, 255, 255))
    return np.asarray(im)


def plan(w: World, scale: int) -> np.ndarray:
    """The world from above (+y up): rooms tinted, unlit rooms grey, furniture in its colours."""
    img = world_image(w, None, labels=True, scale=scale)[::-1].copy()  # back to row 0 = lowest y
    if w.labels is not None:
        for rid in w.dark:
            mask = np.repeat(np.repeat(w.labels == rid, scale, axis=0), scale, axis=1)
            img[mask] = (90, 90, 96)
    ox, oy, res = w.origin[0], w.origin[1], w.resolution
    for b in sorted(w.furniture, key=lambda b: b.z1):  # taller parts drawn last
        side, top, _ = materials.FURNITURE.get(b.kind, materials.UNKNOWN_FURNITURE)
        c0, c1 = (int(round((v - ox) / res * scale)) for v in (b.x0, b.x1))
        r0, r1 = (int(round((v - oy) / res * scale)) for v in (b.y0, b.y1))
        colour = np.array(top, dtype=np.float64) * (0.45 if b.room in w.dark else 1.0)
        img[r0:r1, c0:c1] = (colour * 0.6).astype(np.uint8)
        img[r0 + 1 : r1 - 1, c0 + 1 : c1 - 1] = colour.astype(np.uint8)
    return np.ascontiguousarray(img[::-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=str(Path(__file__).resolve().parent))
    out = Path(ap.parse_args().out)
    cfg = SimConfig()
    cache: dict[str, tuple[World, Renderer]] = {}

    def world(spec: str) -> tuple[World, Renderer]:
        if spec not in cache:
            w = load_world(spec)
            cache[spec] = (w, Renderer(Geometry.build(w, cfg.robot_radius_m), cfg))
        return cache[spec]

    shots: list[tuple[str, str, tuple[float, float, float] | None, str, int, bool]] = [
        # (caption, world, pose or None, room name, which one, from inside)
        ("office", "office", None, "office", 3, True),
        ("classroom", "large_building", None, "classroom", 0, True),
        ("meeting room", "office", None, "meeting room", 0, True),
        ("kitchen", "office", None, "kitchen", 0, False),
        ("corridor with doorways", "office", (2.0, 8.85, 0.0), "", 0, True),
        ("toilet (cubicles)", "office", None, "toilet", 0, True),
        ("bathroom", "apartment", None, "bathroom", 0, True),
        ("bedroom", "apartment", None, "bedroom", 0, True),
        ("living room", "apartment", None, "living room", 0, True),
        ("unlit room, seen from the corridor", "office", None, "office", 1, False),
    ]
    tiles = []
    for text, spec, pose, name, nth, inside in shots:
        w, r = world(spec)
        if pose is None:
            rid = room_of(w, name, nth, dark=text.startswith("unlit"))
            if name in LOOK_AT:
                pose = facing(w, rid, *LOOK_AT[name])
            else:
                pose = door_view(w, rid, inside=inside)
        tiles.append(caption(half(r.render(*pose)), f"{text} ({spec})"))
    house = rasterise_houseexpo(np.asarray(HOUSE_VERTS, dtype=np.float64), HOUSE_ROOMS, name="houseexpo plan")
    r = Renderer(Geometry.build(house, cfg.robot_radius_m), cfg)
    tiles.append(caption(half(r.render(1.0, 1.5, 0.0)), "HouseExpo plan: Bedroom, Kitchen beyond"))
    w, r = world("aws_small_house")
    assert w.start is not None
    tiles.append(caption(half(r.render(*w.start)), "real map: aws_small_house (no labels)"))
    rows = [np.concatenate(tiles[i : i + 4], axis=1) for i in range(0, 12, 4)]
    Image.fromarray(np.concatenate(rows, axis=0)).save(out / "views.png", optimize=True)

    w, _ = world("office")
    Image.fromarray(plan(w, scale=3)).save(out / "furnished_office.png", optimize=True)
    print(f"wrote {out / 'views.png'} and {out / 'furnished_office.png'}")


if __name__ == "__main__":
    main()
