"""Procedural materials for the RGB camera: floors, walls, ceilings by room type, furniture colours.

A material is a small periodic *pattern* of palette indices (planks, tiles, carpet noise, concrete
blocks, a wall with skirting...) and a palette of at most 16 RGB colours. The renderer composes
frames from indices and looks colours up in tables that already hold the fog and shading, so a
pixel costs a few integer operations. Patterns are made once with a fixed seed (the same images
every run).

Room names map to a room type by keywords (``room_type``): the generator's names ("meeting
room", "toilet") and HouseExpo's categories ("Living_Room", "Bathroom") alike.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

TEXEL_M = 0.02  # floor / ceiling pattern texel
FLOOR_PERIOD = 120  # texels (2.4 m): every tile and plank size below divides it
WALL_TEXEL_M = 0.025  # wall pattern texel (height and along the wall)
WALL_ROWS = 100  # 2.5 m of wall
WALL_COLS = 96  # 2.4 m along the wall
DOOR_TOP_M = 2.05  # top of a door opening (a lintel above)
FRAME_TOP_M = 2.12  # door casings run up to here
FRAME = 6  # wall palette slot of the door casing colour
MEAN = 15  # palette slot of a material's mean colour (for far, unresolvable texture)

ROOM_TYPES = (
    "default", "corridor", "office", "meeting", "kitchen", "bath", "bedroom", "living",
    "storage", "lab", "gym", "library", "lobby", "outdoor",
)
DARK = "dark"
VOID = "void"

# keyword -> room type, tried in order (first match wins)
_KEYWORDS = (
    ("lecture", "meeting"), ("conference", "meeting"), ("meeting", "meeting"), ("classroom", "meeting"),
    ("bath", "bath"), ("toilet", "bath"), ("wc", "bath"), ("restroom", "bath"), ("shower", "bath"),
    ("laundry", "bath"), ("kitchen", "kitchen"), ("cafeteria", "kitchen"), ("pantry", "kitchen"),
    ("bed", "bedroom"), ("child", "bedroom"), ("guest", "bedroom"), ("kid", "bedroom"),
    ("living", "living"), ("family", "living"), ("dining", "living"), ("lounge", "living"),
    ("storage", "storage"), ("closet", "storage"), ("cleaning", "storage"), ("server", "storage"),
    ("garage", "storage"), ("utility", "storage"), ("boiler", "storage"), ("wardrobe", "storage"),
    ("store", "storage"), ("lab", "lab"), ("workshop", "lab"), ("gym", "gym"), ("workout", "gym"),
    ("library", "library"), ("lobby", "lobby"), ("reception", "lobby"), ("entr", "lobby"), ("foyer", "lobby"),
    ("corridor", "corridor"), ("hallway", "corridor"), ("hall", "corridor"), ("passage", "corridor"),
    ("aisle", "corridor"), ("stair", "corridor"), ("balcony", "outdoor"), ("terrace", "outdoor"),
    ("porch", "outdoor"), ("office", "office"), ("study", "office"), ("copy", "office"),
)


def room_type(name: str) -> str:
    """'Living_Room' -> 'living', 'meeting room' -> 'meeting', unknown -> 'default'."""
    n = name.lower().replace("_", " ").replace("-", " ")
    for word, kind in _KEYWORDS:
        if word in n:
            return kind
    return "default"


def _noise(shape: tuple[int, int], seed: int, levels: int, blob: int = 1) -> np.ndarray:
    """Integer noise 0..levels-1, in blobs of ``blob`` texels, periodic in both axes."""
    rng = np.random.default_rng(seed)
    h, w = shape[0] // blob, shape[1] // blob
    n = rng.integers(0, levels, size=(h, w))
    return np.repeat(np.repeat(n, blob, axis=0), blob, axis=1)[: shape[0], : shape[1]]


def _grid(n: int, period: int, width: int = 1) -> np.ndarray:
    """True on texels 0..width-1 of every ``period`` (grout / seam lines)."""
    return (np.arange(n) % period) < width


# ------------------------------------------------------------------------------------- floors
# Palette slots: 0..7 tones, 8 line (grout / seam), 15 mean colour (computed).
def _floor(kind: str, fine: bool) -> tuple[np.ndarray, np.ndarray]:
    n = FLOOR_PERIOD
    yy, xx = np.mgrid[0:n, 0:n]
    pal = np.zeros((16, 3), dtype=np.float32)
    pat = np.zeros((n, n), dtype=np.uint8)

    def tiles(size: int, tones: list[tuple[int, int, int]], grout: tuple[int, int, int], checker: bool) -> None:
        for k, c in enumerate(tones):
            pal[k] = c
        pal[8] = grout
        ti, tj = yy // size, xx // size
        if checker:
            pat[:] = ((ti + tj) % 2).astype(np.uint8)
        else:
            pat[:] = _noise((n // size, n // size), size, len(tones)).repeat(size, 0).repeat(size, 1)
        if fine:
            line = (yy % size == 0) | (xx % size == 0)
            pat[line] = 8

    if kind in ("office", "meeting", "library"):  # carpet: blotchy noise, 0.6 m carpet tiles
        base = {"office": (92, 104, 122), "meeting": (128, 70, 62), "library": (70, 104, 78)}[kind]
        for k in range(6):
            f = 0.84 + 0.06 * k
            pal[k] = (base[0] * f, base[1] * f, base[2] * f)
        noise = _noise((n, n), 11, 6, 2) if fine else np.full((n, n), 2)
        tile = _noise((4, 4), 3, 2).repeat(30, 0).repeat(30, 1)  # tiles laid in two tones
        pat[:] = np.clip(noise + tile, 0, 5)
    elif kind == "kitchen":
        tiles(15, [(214, 206, 188), (168, 92, 70)], (120, 110, 100), checker=True)
    elif kind == "bath":
        tiles(10, [(206, 218, 226), (196, 210, 220), (212, 222, 230)], (172, 180, 188), checker=False)
    elif kind in ("bedroom", "living"):  # wood planks 0.2 m x 1.2 m, staggered
        tones = [(176, 128, 84), (160, 114, 72), (186, 138, 92), (150, 104, 66)] if kind == "bedroom" else \
            [(128, 86, 56), (116, 76, 48), (138, 94, 60), (106, 70, 44)]
        for k, c in enumerate(tones):
            pal[k] = c
        pal[8] = (70, 48, 32)
        row = xx // 10  # planks run along y
        shift = (row * 37) % 60
        plank = (yy + shift) // 60
        pat[:] = ((row * 7 + plank * 3) % 4).astype(np.uint8)
        if fine:
            pat[(xx % 10 == 0) | ((yy + shift) % 60 == 0)] = 8
            grain = _noise((n, n), 5, 3, 1) == 0
            pat[grain & (pat < 8)] = (pat[grain & (pat < 8)] + 1) % 4
    elif kind == "storage":  # concrete: grey noise, 1.2 m slabs
        for k in range(5):
            v = 128 + 8 * k
            pal[k] = (v, v - 2, v - 6)
        pal[8] = (96, 94, 90)
        pat[:] = _noise((n, n), 21, 5, 3) if fine else 2
        if fine:
            pat[(xx % 60 == 0) | (yy % 60 == 0)] = 8
    elif kind in ("corridor", "default"):  # vinyl 0.6 m tiles with speckles
        a, b = ((198, 192, 178), (184, 178, 164)) if kind == "corridor" else ((180, 176, 168), (168, 164, 156))
        pal[0], pal[1], pal[2] = a, b, (150, 146, 138)
        pal[8] = (140, 136, 128)
        pat[:] = ((yy // 30 + xx // 30) % 2).astype(np.uint8)
        if fine:
            speck = _noise((n, n), 7, 9, 1) == 0
            pat[speck] = 2
            pat[(xx % 30 == 0) | (yy % 30 == 0)] = 8
    elif kind == "lab":  # epoxy with speckles
        pal[0], pal[1] = (188, 198, 190), (160, 172, 164)
        pat[:] = 0
        if fine:
            pat[_noise((n, n), 9, 6, 1) == 0] = 1
    elif kind == "gym":  # rubber tiles
        pal[0], pal[1], pal[2] = (64, 66, 72), (88, 90, 98), (74, 76, 84)
        pal[8] = (40, 40, 44)
        pat[:] = ((yy // 30 + xx // 30) % 2 * 2).astype(np.uint8)
        if fine:
            pat[_noise((n, n), 13, 5, 1) == 0] = 1
            pat[(xx % 30 == 0) | (yy % 30 == 0)] = 8
    elif kind == "lobby":  # polished stone 0.6 m
        tiles(30, [(206, 196, 176), (190, 180, 160), (214, 204, 186)], (160, 150, 134), checker=False)
    elif kind == "outdoor":
        tiles(20, [(150, 140, 128), (136, 128, 116)], (96, 90, 84), checker=True)
    elif kind == DARK:  # any unlit room: vinyl tiles, dimmed by the renderer's headlight
        pal[0], pal[1], pal[8] = (176, 172, 164), (160, 156, 148), (120, 116, 110)
        pat[:] = ((yy // 30 + xx // 30) % 2).astype(np.uint8)
        if fine:
            pat[(xx % 30 == 0) | (yy % 30 == 0)] = 8
    else:  # VOID
        pal[0] = (14, 14, 18)
    used = np.bincount(pat.ravel(), minlength=16)[:16].astype(np.float32)
    pal[MEAN] = (pal * used[:, None]).sum(axis=0) / max(used.sum(), 1.0)
    return pat, pal


FLOOR_KINDS = (*ROOM_TYPES, DARK, VOID)  # 16 materials: index * 16 + slot fits a uint8


@lru_cache(maxsize=2)
def floor_materials(fine: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """(patterns (M, P, P) uint8 of palette slots, palettes (M, 16, 3) float32) for FLOOR_KINDS."""
    pats, pals = zip(*(_floor(k, fine) for k in FLOOR_KINDS), strict=True)
    return np.stack(pats), np.stack(pals)


# ------------------------------------------------------------------------------------ ceilings
CEILING_OF = {
    "office": "tiles", "meeting": "tiles", "corridor": "tiles", "lab": "tiles", "library": "tiles",
    "lobby": "tiles", "gym": "tiles", "storage": "concrete", "outdoor": "sky",
}


def _ceiling(kind: str) -> tuple[np.ndarray, np.ndarray]:
    n = FLOOR_PERIOD
    yy, xx = np.mgrid[0:n, 0:n]
    pal = np.zeros((16, 3), dtype=np.float32)
    pat = np.zeros((n, n), dtype=np.uint8)
    if kind in ("tiles", DARK):  # suspended ceiling: 0.6 m tiles on a grey grid, a light panel now and then
        pal[0], pal[1], pal[2] = (232, 232, 226), (160, 162, 166), (252, 252, 246)
        pat[(xx % 30 < 1) | (yy % 30 < 1)] = 1
        pat[(xx // 30 == 1) & (yy // 30 == 2) & (xx % 30 > 3) & (yy % 30 > 3)] = 2
    elif kind == "concrete":
        pal[0], pal[1] = (166, 164, 160), (160, 158, 154)
        pat[:] = _noise((n, n), 23, 2, 12)
    elif kind == "sky":
        pal[0] = (196, 214, 232)
    elif kind == VOID:
        pal[0] = (14, 14, 18)
    else:  # plain plaster
        pal[0] = (238, 236, 230)
    used = np.bincount(pat.ravel(), minlength=16)[:16].astype(np.float32)
    pal[MEAN] = (pal * used[:, None]).sum(axis=0) / max(used.sum(), 1.0)
    return pat, pal


CEILING_KINDS = ("plain", "tiles", "concrete", "sky", DARK, VOID)


def ceiling_kind(room: str) -> str:
    return CEILING_OF.get(room, "plain") if room not in (DARK, VOID) else room


@lru_cache(maxsize=1)
def ceiling_materials() -> tuple[np.ndarray, np.ndarray]:
    pats, pals = zip(*(_ceiling(k) for k in CEILING_KINDS), strict=True)
    return np.stack(pats), np.stack(pals)


# --------------------------------------------------------------------------------------- walls
# Palette slots: 0 paint, 1 skirting, 2 second colour (wainscot, tiles), 3 grout / seam, 4 rail,
# 5 second tile tone, 6 door casing (FRAME).
def _wall(kind: str) -> tuple[np.ndarray, np.ndarray]:
    rows, cols = WALL_ROWS, WALL_COLS
    h = (np.arange(rows) + 0.5) * WALL_TEXEL_M  # height of each row (m)
    hh = np.broadcast_to(h[:, None], (rows, cols))
    cc = np.broadcast_to(np.arange(cols)[None, :], (rows, cols))
    pal = np.zeros((16, 3), dtype=np.float32)
    pat = np.zeros((rows, cols), dtype=np.uint8)
    pal[6] = (104, 72, 50)  # dark wood casing
    skirting = 0.1

    def tiled(top: float, size: int, a: tuple[int, int, int], b: tuple[int, int, int], grout: tuple[int, int, int],
              accent: int = 0) -> None:
        """Tiles ``size`` texels square up to ``top`` metres; every ``accent``-th row in tone ``b``."""
        pal[2], pal[5], pal[3] = a, b, grout
        r = (hh / WALL_TEXEL_M).astype(int)
        zone = hh < top
        tone = np.where((r // size) % accent == accent - 1, 5, 2) if accent else np.full(hh.shape, 2)
        pat[zone] = tone[zone]
        line = zone & ((r % size == 0) | (cc % size == 0))
        pat[line] = 3

    if kind == "office":
        pal[0], pal[1] = (212, 218, 224), (96, 100, 108)
    elif kind == "meeting":  # wood wainscot to 1.0 m, a rail, paint above
        pal[0], pal[1], pal[2], pal[3], pal[4] = (226, 214, 190), (84, 58, 40), (140, 98, 64), (98, 68, 44), (112, 78, 52)
        wains = hh < 1.0
        pat[wains] = 2
        pat[wains & (cc % 24 == 0)] = 3
        pat[(hh >= 1.0) & (hh < 1.06)] = 4
    elif kind == "kitchen":  # tiled splashback to 1.5 m
        pal[0], pal[1] = (232, 222, 170), (120, 110, 96)
        tiled(1.5, 6, (238, 238, 232), (214, 226, 222), (196, 196, 190))
    elif kind == "bath":  # tiled to the ceiling
        pal[0], pal[1] = (236, 240, 242), (150, 160, 168)
        tiled(9.0, 6, (228, 236, 242), (150, 190, 214), (192, 200, 206), accent=7)
        skirting = 0.0
    elif kind == "bedroom":  # striped wallpaper
        pal[0], pal[2], pal[1] = (214, 200, 222), (196, 178, 208), (240, 238, 232)
        pat[(cc // 4) % 2 == 1] = 2
    elif kind == "living":
        pal[0], pal[1] = (224, 200, 164), (240, 238, 232)
    elif kind == "storage":  # concrete blocks 0.4 x 0.2 m, running bond
        pal[0], pal[2], pal[3], pal[1] = (164, 164, 160), (152, 152, 148), (122, 122, 118), (120, 120, 116)
        r = (hh / WALL_TEXEL_M).astype(int)
        course = r // 8
        pat[:] = np.where((course + (cc + (course % 2) * 8) // 16) % 3 == 0, 2, 0)
        pat[(r % 8 == 0) | ((cc + (course % 2) * 8) % 16 == 0)] = 3
        skirting = 0.0
    elif kind == "corridor":  # a bumper rail at 0.9 m
        pal[0], pal[1], pal[4] = (230, 222, 196), (80, 74, 66), (150, 140, 122)
        pat[(hh >= 0.88) & (hh < 0.95)] = 4
    elif kind == "lab":
        pal[0], pal[1] = (236, 238, 236), (90, 110, 100)
        tiled(0.3, 6, (210, 226, 216), (196, 214, 204), (186, 196, 190))
    elif kind == "gym":  # two-tone paint
        pal[0], pal[2], pal[1] = (236, 236, 232), (60, 92, 150), (40, 44, 52)
        pat[hh < 1.2] = 2
    elif kind == "library":  # wood panelling to 1.2 m
        pal[0], pal[2], pal[3], pal[1] = (214, 204, 176), (104, 70, 44), (76, 50, 32), (70, 48, 30)
        pat[hh < 1.2] = 2
        pat[(hh < 1.2) & (cc % 16 == 0)] = 3
    elif kind == "lobby":  # stone slabs to 1.2 m
        pal[0], pal[1] = (220, 214, 200), (120, 110, 96)
        tiled(1.2, 24, (190, 180, 160), (178, 168, 148), (160, 150, 134), accent=2)
    elif kind == "outdoor":
        pal[0], pal[1] = (180, 176, 170), (110, 106, 100)
    elif kind == VOID:
        pal[:] = (14, 14, 18)
        skirting = 0.0
    else:  # default: plain paint, dark skirting
        pal[0], pal[1] = (206, 202, 194), (70, 66, 62)
    if skirting:
        pat[hh < skirting] = 1
    return pat, pal


WALL_KINDS = (*ROOM_TYPES, VOID)  # an unlit room's walls keep their room's material, dimmed


@lru_cache(maxsize=1)
def wall_materials() -> tuple[np.ndarray, np.ndarray]:
    """(patterns (2M, rows, cols) uint8: each material, then the same with a door casing;
    palettes (M, 16, 3))."""
    pats, pals = zip(*(_wall(k) for k in WALL_KINDS), strict=True)
    plain = np.stack(pats)
    framed = plain.copy()
    h = (np.arange(WALL_ROWS) + 0.5) * WALL_TEXEL_M
    framed[:, h < FRAME_TOP_M, :] = FRAME
    framed[WALL_KINDS.index(VOID)] = plain[WALL_KINDS.index(VOID)]
    return np.concatenate([plain, framed]), np.stack(pals)


# ------------------------------------------------------------------------------------ furniture
# kind -> (side colour, top colour, pattern); patterns: "" plain, "seams" (doors / drawers every
# 0.5 m), "books" (shelves of coloured spines), "boxes" (shelves of cardboard), "racks" (server
# fronts), "screen" (a dark face with a lighter rim)
FURNITURE: dict[str, tuple[tuple[int, int, int], tuple[int, int, int], str]] = {
    "desk": ((150, 112, 74), (178, 140, 98), ""),
    "desk_side": ((128, 96, 64), (150, 112, 74), ""),
    "monitor": ((26, 26, 32), (44, 44, 50), "screen"),
    "chair": ((44, 64, 122), (56, 80, 146), ""),
    "chair_back": ((36, 52, 100), (44, 64, 122), ""),
    "chair_leg": ((60, 60, 64), (70, 70, 74), ""),
    "bookshelf": ((112, 80, 54), (128, 94, 64), "books"),
    "shelving": ((150, 154, 160), (170, 174, 180), "boxes"),
    "cabinet": ((186, 186, 180), (200, 200, 194), "seams"),
    "tall_cabinet": ((196, 198, 196), (210, 212, 210), "seams"),
    "boxes": ((178, 138, 88), (196, 156, 104), ""),
    "pot": ((156, 84, 52), (120, 70, 44), ""),
    "plant": ((54, 120, 52), (72, 146, 64), ""),
    "table": ((160, 120, 80), (186, 146, 104), ""),
    "table_leg": ((92, 92, 96), (110, 110, 114), ""),
    "coffee_table": ((118, 84, 58), (140, 102, 72), ""),
    "whiteboard": ((242, 242, 240), (200, 200, 200), "screen"),
    "counter": ((206, 198, 184), (206, 198, 184), "seams"),
    "serving_counter": ((184, 190, 196), (206, 210, 214), "seams"),
    "worktop": ((84, 84, 90), (104, 102, 106), ""),
    "wall_cabinet": ((214, 206, 192), (220, 214, 200), "seams"),
    "fridge": ((226, 230, 232), (236, 238, 240), "seams"),
    "partition": ((150, 164, 182), (170, 182, 198), ""),
    "cistern": ((244, 244, 244), (250, 250, 250), ""),
    "toilet": ((240, 240, 242), (226, 230, 236), ""),
    "vanity": ((196, 198, 204), (214, 216, 220), "seams"),
    "basin": ((246, 246, 246), (226, 232, 238), ""),
    "mirror": ((174, 196, 212), (160, 180, 196), "screen"),
    "bathtub": ((242, 242, 244), (222, 230, 238), ""),
    "headboard": ((112, 80, 58), (128, 94, 68), ""),
    "bed": ((96, 96, 126), (198, 84, 84), ""),
    "pillow": ((244, 244, 238), (250, 250, 246), ""),
    "nightstand": ((134, 98, 68), (150, 112, 80), "seams"),
    "wardrobe": ((152, 116, 82), (166, 130, 94), "seams"),
    "sofa": ((88, 116, 92), (104, 136, 108), ""),
    "sofa_back": ((76, 102, 80), (92, 120, 96), ""),
    "tv_unit": ((62, 62, 68), (80, 80, 86), "seams"),
    "tv": ((14, 14, 18), (30, 30, 34), "screen"),
    "lab_bench": ((226, 228, 224), (226, 228, 224), "seams"),
    "bench_top": ((32, 32, 34), (42, 42, 46), ""),
    "workbench": ((150, 140, 122), (150, 140, 122), "seams"),
    "wood_top": ((176, 136, 92), (190, 150, 104), ""),
    "rack": ((30, 32, 36), (40, 42, 46), "racks"),
    "washer": ((236, 236, 236), (244, 244, 244), "screen"),
    "copier": ((212, 212, 206), (190, 190, 186), "seams"),
    "treadmill": ((52, 52, 58), (36, 36, 40), ""),
    "console": ((64, 64, 74), (80, 80, 90), ""),
    "weight_rack": ((64, 64, 66), (80, 80, 82), ""),
    "gym_bench": ((32, 32, 34), (120, 40, 40), ""),
    "reception": ((150, 110, 76), (150, 110, 76), ""),
    "sideboard": ((120, 86, 60), (138, 100, 70), "seams"),
    "casing": ((104, 72, 50), (104, 72, 50), ""),
    "lintel": ((222, 216, 202), (200, 194, 180), ""),
    "clutter": ((96, 88, 80), (118, 110, 100), ""),  # a map's small blobs: legs of chairs and tables
}
UNKNOWN_FURNITURE = ((150, 150, 150), (170, 170, 170), "")
PATTERNS = ("", "seams", "books", "boxes", "racks", "screen")
BOOK_COLOURS = np.array(
    [[150, 40, 40], [40, 70, 130], [200, 170, 60], [60, 110, 60], [220, 220, 210], [90, 50, 90], [180, 100, 40],
     [30, 30, 34]], dtype=np.float32)
BOX_COLOURS = np.array([[178, 138, 88], [160, 122, 76], [196, 160, 110], [150, 154, 160]], dtype=np.float32)
