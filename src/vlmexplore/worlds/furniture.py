"""Furniture for generated buildings: each room furnished by its type, on the 5 cm layout grid.

Everything here is integers: positions and sizes in layout units (5 cm), heights in centimetres,
random choices from the building's ``Generator(PCG64)`` through ``integers`` only, so a furnished
building is the same bytes on any machine.

A piece of furniture is a *group* of parts (a desk with its chair and monitor, a bed with its
headboard, pillows and nightstands) placed as one rectangle. Groups stand against a wall or free
in the room. The rules that keep every room usable by the robot (radius 0.18 m):

- nothing stands in front of a door or an open join (a zone the door's width plus 0.3 m each side,
  1.1 m deep);
- two groups, or a group and a wall, either touch or leave at least 0.8 m between them (a
  passage): no slit the robot cannot enter and the camera cannot see into, and none that closes
  into a shut-in pocket when the building is painted on coarser cells; free-standing groups keep
  0.8 m from every wall;
- after a room is furnished, the places where the robot fits with 0.12 m to spare (clearance
  0.30 m) must form one region that reaches every door of the room, and no free space may be
  shut in behind furniture; groups are taken out, last first, until that holds. Every room keeps
  at least one group.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np

Rect = tuple[int, int, int, int]  # x0, y0, x1, y1 in layout units, half-open

PASSAGE = 16  # 0.8 m: the narrowest gap between two groups, or a group and a wall, that do not touch
ZONE_SIDE = 6  # a door's keep-clear zone reaches 0.3 m past each jamb ...
ZONE_DEPTH = 22  # ... and 1.1 m into the room
CHECK_CLEARANCE = 6  # 0.30 m = robot radius 0.18 m + 0.12 m margin
STEP = 2  # candidate positions every 10 cm
CORNER_FIRST = 70  # chance in 100 that a piece against a wall goes into a free corner

# rooms that are unlit more often (chance in 100); other rooms DARK_OTHER
DARK_LIKELY = {"storage": 35, "closet": 35, "cleaning room": 35, "server room": 30, "laundry": 25}
DARK_OTHER = 6


@dataclass(frozen=True)
class Part:
    kind: str
    rect: Rect  # footprint (layout units)
    z0: int  # centimetres above the floor
    z1: int


# A template in its own frame: ``a`` along the backing wall (0..A), ``d`` away from it (0..D).
PartSpec = tuple[str, int, int, int, int, int, int]  # kind, a0, d0, a1, d1, z0, z1


@dataclass(frozen=True)
class Template:
    A: int
    D: int
    parts: tuple[PartSpec, ...]


def _place(t: Template, side: str, gx: int, gy: int) -> list[Part]:
    """Parts of ``t`` with its group rectangle's low corner at (gx, gy); ``side`` is where its back
    is: B (low y), T (high y), L (low x), R (high x)."""
    out = []
    for kind, a0, d0, a1, d1, z0, z1 in t.parts:
        if side == "B":
            r = (gx + a0, gy + d0, gx + a1, gy + d1)
        elif side == "T":
            r = (gx + a0, gy + t.D - d1, gx + a1, gy + t.D - d0)
        elif side == "L":
            r = (gx + d0, gy + a0, gx + d1, gy + a1)
        else:
            r = (gx + t.D - d1, gy + a0, gx + t.D - d0, gy + a1)
        out.append(Part(kind, r, z0, z1))
    return out


def _size(t: Template, side: str) -> tuple[int, int]:
    return (t.A, t.D) if side in "BT" else (t.D, t.A)


def _solid(t: Template) -> bool:
    """Whether the parts fill the group's rectangle (only such groups may touch each other: a
    notch between two touching groups could close into a shut-in pocket)."""
    grid = np.zeros((t.D, t.A), dtype=bool)
    for _, a0, d0, a1, d1, _, _ in t.parts:
        grid[max(d0, 0) : d1, max(a0, 0) : a1] = True
    return bool(grid.all())


# ----------------------------------------------------------------------------------- templates
def chair(a: int, d: int, back_far: bool = True) -> list[PartSpec]:
    """A 0.5 x 0.5 m chair whose low corner is at (a, d); its back away from (or towards) the wall."""
    seat, back = ((d, d + 8), (d + 8, d + 10)) if back_far else ((d + 2, d + 10), (d, d + 2))
    return [
        ("chair", a, seat[0], a + 10, seat[1], 42, 48),
        ("chair_back", a + 1, back[0], a + 9, back[1], 42, 94),
        ("chair_leg", a + 4, seat[0] + 3, a + 6, seat[0] + 5, 0, 42),
    ]


def desk(A: int = 28, seat: bool = True, screen: bool = True) -> Template:
    c = A // 2 - 5
    parts: list[PartSpec] = [
        ("desk", 0, 0, A, 14, 71, 76),
        ("desk_side", 0, 0, 2, 14, 0, 71),
        ("desk_side", A - 2, 0, A, 14, 0, 71),
        ("desk_side", 2, 0, A - 2, 1, 30, 71),
    ]
    if screen:
        parts.append(("monitor", c + 1, 2, c + 9, 3, 84, 120))
    if seat:
        parts += chair(c, 14)
    return Template(A, 24 if seat else 14, tuple(parts))


def desk_pair(A: int = 28) -> Template:
    """Two desks face to face with a chair on each side (an open-office island)."""
    c = A // 2 - 5
    parts: list[PartSpec] = chair(c, 0, back_far=False)
    parts += [
        ("desk", 0, 10, A, 38, 71, 76),
        ("desk_side", 0, 10, 2, 38, 0, 71),
        ("desk_side", A - 2, 10, A, 38, 0, 71),
        ("desk_side", 2, 23, A - 2, 25, 76, 110),  # a low screen between the two desks
        ("monitor", c + 1, 20, c + 9, 21, 84, 120),
        ("monitor", c + 1, 27, c + 9, 28, 84, 120),
    ]
    parts += chair(c, 38)
    return Template(A, 48, tuple(parts))


def shelving(A: int, D: int = 10, kind: str = "shelving", top: int = 200) -> Template:
    return Template(A, D, ((kind, 0, 0, A, D, 0, top),))


def cabinet(A: int = 10, D: int = 12, top: int = 110, kind: str = "cabinet") -> Template:
    return Template(A, D, ((kind, 0, 0, A, D, 0, top),))


def plant() -> Template:
    return Template(8, 8, (("pot", 1, 1, 7, 7, 0, 40), ("plant", 0, 0, 8, 8, 40, 130)))


def table(L: int, W: int, near: int, far: int, kind: str = "table") -> Template:
    """A table L x W with ``near`` / ``far`` chairs along its two long sides (evenly spread)."""
    d0 = 10 if near else 0
    parts: list[PartSpec] = [(kind, 0, d0, L, d0 + W, 71, 76)]
    for a in (0, L - 2):
        for d in (d0, d0 + W - 2):
            parts.append((kind + "_leg", a, d, a + 2, d + 2, 0, 71))
    for count, d, back_far in ((near, 0, False), (far, d0 + W, True)):
        if count:
            gap = L // count
            for i in range(count):
                a = i * gap + (gap - 10) // 2
                parts += chair(a, d, back_far)
    D = d0 + W + (10 if far else 0)
    return Template(L, D, tuple(parts))


def counter(A: int, wall_cabinets: bool = True, kind: str = "counter") -> Template:
    parts: list[PartSpec] = [(kind, 0, 0, A, 12, 0, 87), ("worktop", 0, 0, A, 12, 87, 91)]
    if wall_cabinets:
        parts.append(("wall_cabinet", 0, 0, A, 7, 145, 215))
    return Template(A, 12, tuple(parts))


def fridge() -> Template:
    return Template(14, 13, (("fridge", 0, 0, 14, 13, 0, 186),))


def toilet_stall(n: int) -> Template:
    """``n`` toilet cubicles side by side, 0.9 x 1.5 m each, open at the front."""
    parts: list[PartSpec] = []
    for i in range(n + 1):
        parts.append(("partition", 18 * i, 0, 18 * i + 1, 30, 12, 200))
    for i in range(n):
        a = 18 * i + 5
        parts += [("cistern", a, 0, a + 8, 4, 0, 82), ("toilet", a + 1, 4, a + 7, 13, 0, 42)]
    return Template(18 * n + 1, 30, tuple(parts))


def toilet() -> Template:
    return Template(8, 13, (("cistern", 0, 0, 8, 4, 0, 82), ("toilet", 1, 4, 7, 13, 0, 42)))


def vanity(A: int) -> Template:
    return Template(
        A, 10, (("vanity", 0, 0, A, 10, 0, 82), ("basin", 1, 1, A - 1, 10, 82, 88), ("mirror", 1, 0, A - 1, 1, 115, 185))
    )


def bathtub() -> Template:
    return Template(34, 15, (("bathtub", 0, 0, 34, 15, 0, 56),))


def bed(width: int, stands: bool = True) -> Template:
    """A bed ``width`` wide and 2 m long, its headboard against the wall, nightstands beside it."""
    parts: list[PartSpec] = [
        ("headboard", 0, 0, width, 2, 0, 105),
        ("bed", 0, 2, width, 40, 0, 55),
    ]
    if width >= 28:
        half = width // 2
        parts += [("pillow", 2, 3, half - 1, 9, 55, 64), ("pillow", half + 1, 3, width - 2, 9, 55, 64)]
    else:
        parts.append(("pillow", 2, 3, width - 2, 9, 55, 64))
    if not stands:
        return Template(width, 40, tuple(parts))
    parts = [(k, a0 + 9, d0, a1 + 9, d1, z0, z1) for k, a0, d0, a1, d1, z0, z1 in parts]
    parts += [("nightstand", 0, 0, 9, 8, 0, 56), ("nightstand", width + 9, 0, width + 18, 8, 0, 56)]
    return Template(width + 18, 40, tuple(parts))


def bed_along(width: int = 18) -> Template:
    """A single bed with its long side against the wall (the headboard at one end)."""
    return Template(40, width, (
        ("headboard", 0, 0, 2, width, 0, 95),
        ("bed", 2, 0, 40, width, 0, 55),
        ("pillow", 3, 2, 9, width - 2, 55, 64),
    ))


def wardrobe(A: int) -> Template:
    return Template(A, 12, (("wardrobe", 0, 0, A, 12, 0, 205),))


def sofa(A: int = 40, coffee_table: bool = True) -> Template:
    parts: list[PartSpec] = [
        ("sofa", 0, 0, A, 18, 0, 44),
        ("sofa_back", 0, 0, A, 5, 44, 86),
        ("sofa_back", 0, 5, 4, 18, 44, 64),
        ("sofa_back", A - 4, 5, A, 18, 44, 64),
    ]
    D = 18
    if coffee_table:
        parts.append(("coffee_table", A // 4, 25, A - A // 4, 37, 0, 42))
        D = 37
    return Template(A, D, tuple(parts))


def tv_unit(A: int = 32) -> Template:
    return Template(A, 9, (("tv_unit", 0, 0, A, 9, 0, 50), ("tv", 4, 3, A - 4, 4, 66, 132)))


def armchair() -> Template:
    return Template(
        17, 17, (("sofa", 0, 0, 17, 17, 0, 44), ("sofa_back", 0, 0, 17, 5, 44, 86))
    )


def bench(A: int, D: int = 15, kind: str = "lab_bench", top: str = "bench_top") -> Template:
    return Template(A, D, ((kind, 0, 0, A, D, 0, 88), (top, 0, 0, A, D, 88, 92)))


def student_row(n: int) -> Template:
    """``n`` school desks side by side (0.6 x 0.6 m), each with a chair behind it."""
    parts: list[PartSpec] = []
    for i in range(n):
        a = 13 * i
        parts += [("desk", a, 0, a + 12, 12, 70, 75), ("desk_side", a, 0, a + 12, 1, 0, 70)]
        parts += [("desk_side", a, 11, a + 1, 12, 0, 70), ("desk_side", a + 11, 11, a + 12, 12, 0, 70)]
        parts += chair(a + 1, 12)
    return Template(13 * n - 1, 22, tuple(parts))


def lecture_row(L: int) -> Template:
    parts: list[PartSpec] = [("desk", 0, 0, L, 9, 72, 77), ("desk_side", 0, 0, L, 1, 0, 72)]
    for a in range(2, L - 10, 13):
        parts += chair(a, 9)
    return Template(L, 19, tuple(parts))


def racks(n: int) -> Template:
    return Template(12 * n, 20, tuple(("rack", 12 * i, 0, 12 * i + 12, 20, 0, 200) for i in range(n)))


def washers(n: int) -> Template:
    return Template(12 * n, 12, tuple(("washer", 12 * i, 0, 12 * i + 12, 12, 0, 86) for i in range(n)))


def treadmill() -> Template:
    return Template(
        16, 36, (("treadmill", 0, 4, 16, 36, 0, 22), ("console", 0, 0, 16, 4, 95, 135), ("console", 0, 0, 2, 4, 0, 95),
                 ("console", 14, 0, 16, 4, 0, 95))
    )


# ------------------------------------------------------------------------------------ a room
class Room:
    """One room being furnished: its interior, its doors' zones, the groups placed so far."""

    def __init__(self, interior: Rect, zones: list[Rect], probes: list[tuple[int, int]], rng: np.random.Generator):
        self.I = interior
        self.zones = zones
        self.probes = probes
        self.rng = rng
        self.groups: list[tuple[Rect, list[Part], bool]] = []  # rectangle, parts, solid

    @property
    def w(self) -> int:
        return self.I[2] - self.I[0]

    @property
    def h(self) -> int:
        return self.I[3] - self.I[1]

    @property
    def long_axis(self) -> str:
        return "x" if self.w >= self.h else "y"

    def randint(self, lo: int, hi: int) -> int:
        return lo if hi <= lo else int(self.rng.integers(lo, hi + 1))

    def chance(self, percent: int) -> bool:
        return int(self.rng.integers(0, 100)) < percent

    def _valid(self, cand: np.ndarray, free_standing: bool, touch: bool) -> np.ndarray:
        """Which candidate rectangles (N, 4) obey the rules against walls, zones and groups;
        ``touch``: the candidate may touch other groups that allow it."""
        x0, y0, x1, y1 = (cand[:, k] for k in range(4))
        X0, Y0, X1, Y1 = self.I
        ok = (x0 >= X0) & (y0 >= Y0) & (x1 <= X1) & (y1 <= Y1)
        for g in (x0 - X0, y0 - Y0, X1 - x1, Y1 - y1):
            ok &= (g >= PASSAGE) if free_standing else ((g == 0) | (g >= PASSAGE))
        for zx0, zy0, zx1, zy1 in self.zones:
            ok &= (x1 <= zx0) | (x0 >= zx1) | (y1 <= zy0) | (y0 >= zy1)
        for (gx0, gy0, gx1, gy1), _, solid in self.groups:
            gx = np.maximum(gx0 - x1, x0 - gx1)
            gy = np.maximum(gy0 - y1, y0 - gy1)
            overlap = (gx < 0) & (gy < 0)
            d2 = np.maximum(gx, 0) ** 2 + np.maximum(gy, 0) ** 2
            far_ok = d2 >= PASSAGE * PASSAGE
            ok &= ~overlap & (far_ok | ((d2 == 0) if touch and solid else False))
        return ok

    def _choose(self, cand: np.ndarray, ok: np.ndarray, first: bool) -> int | None:
        idx = np.flatnonzero(ok)
        if idx.size == 0:
            return None
        return int(idx[0]) if first else int(idx[self.randint(0, idx.size - 1)])

    def against(self, t: Template, sides: str = "BTLR", first: bool = False, touch: bool = True) -> bool:
        """Place ``t`` with its back to one of ``sides`` (tried in a random order); most of the
        time in a corner when one is free (a piece beside a corner leaves a nook that the camera
        sees only from close by)."""
        order = list(sides)
        for i in range(len(order) - 1, 0, -1):  # Fisher-Yates with integer draws
            j = self.randint(0, i)
            order[i], order[j] = order[j], order[i]
        cornered = self.chance(CORNER_FIRST)
        X0, Y0, X1, Y1 = self.I
        for side in order:
            w, h = _size(t, side)
            if side in "BT":
                xs = np.unique(np.append(np.arange(X0, X1 - w + 1, STEP), X1 - w))
                xs = xs[xs >= X0]
                gy = Y0 if side == "B" else Y1 - h
                cand = np.stack([xs, np.full_like(xs, gy), xs + w, np.full_like(xs, gy + h)], axis=1)
                at_corner = (xs == X0) | (xs + w == X1)
            else:
                ys = np.unique(np.append(np.arange(Y0, Y1 - h + 1, STEP), Y1 - h))
                ys = ys[ys >= Y0]
                gx = X0 if side == "L" else X1 - w
                cand = np.stack([np.full_like(ys, gx), ys, np.full_like(ys, gx + w), ys + h], axis=1)
                at_corner = (ys == Y0) | (ys + h == Y1)
            if cand.size == 0:
                continue
            ok = self._valid(cand, False, touch and _solid(t))
            k = self._choose(cand, ok & at_corner, first) if cornered else None
            if k is None:
                k = self._choose(cand, ok, first)
            if k is not None:
                gx0, gy0 = int(cand[k, 0]), int(cand[k, 1])
                self.groups.append(((gx0, gy0, gx0 + w, gy0 + h), _place(t, side, gx0, gy0), _solid(t)))
                return True
        return False

    def corner(self, t: Template) -> bool:
        """Place ``t`` against a wall, in one of the room's corners."""
        X0, Y0, X1, Y1 = self.I
        options = []
        for side in "BTLR":
            w, h = _size(t, side)
            for gx in (X0, X1 - w):
                for gy in (Y0, Y1 - h):
                    options.append((side, gx, gy, w, h))
        start = self.randint(0, len(options) - 1)
        for k in range(len(options)):
            side, gx, gy, w, h = options[(start + k) % len(options)]
            cand = np.array([[gx, gy, gx + w, gy + h]])
            if self._valid(cand, False, _solid(t))[0]:
                self.groups.append(((gx, gy, gx + w, gy + h), _place(t, side, gx, gy), _solid(t)))
                return True
        return False

    def free(self, t: Template, axis: str | None = None, first: bool = False, touch: bool = False,
             centre: bool = False) -> bool:
        """Place ``t`` free-standing (0.8 m from every wall), its long side along ``axis`` (x / y;
        None: the room's long axis). ``first``: the lowest free position (rows fill the room in
        order); ``centre``: the position nearest the middle."""
        axis = axis or self.long_axis
        side = "B" if axis == "x" else "L"
        if self.chance(50):
            side = "T" if side == "B" else "R"  # which way the group faces
        w, h = _size(t, side)
        X0, Y0, X1, Y1 = self.I
        xs = np.arange(X0 + PASSAGE, X1 - PASSAGE - w + 1, STEP)
        ys = np.arange(Y0 + PASSAGE, Y1 - PASSAGE - h + 1, STEP)
        if xs.size == 0 or ys.size == 0:
            return False
        grid_y, grid_x = np.meshgrid(ys, xs, indexing="ij")
        gx, gy = grid_x.ravel(), grid_y.ravel()
        cand = np.stack([gx, gy, gx + w, gy + h], axis=1)
        ok = self._valid(cand, True, touch and _solid(t))
        if centre and ok.any():
            mx, my = X0 + X1 - w, Y0 + Y1 - h  # twice the centred corner
            d = np.abs(2 * gx - mx) + np.abs(2 * gy - my)
            d = np.where(ok, d, np.iinfo(np.int64).max)
            k: int | None = int(np.argmin(d))
        else:
            k = self._choose(cand, ok, first)
        if k is None:
            return False
        gx0, gy0 = int(cand[k, 0]), int(cand[k, 1])
        self.groups.append(((gx0, gy0, gx0 + w, gy0 + h), _place(t, side, gx0, gy0), _solid(t)))
        return True

    def wall_len(self) -> int:
        return max(self.w, self.h)

    def usable(self) -> bool:
        """The robot fits (clearance 0.30 m) in one region that reaches every door probe."""
        X0, Y0, X1, Y1 = self.I
        grid = np.zeros((Y1 - Y0 + 2, X1 - X0 + 2), dtype=np.uint8)
        grid[1:-1, 1:-1] = 1
        for _, parts, _ in self.groups:
            for p in parts:
                x0, y0, x1, y1 = p.rect
                grid[y0 - Y0 + 1 : y1 - Y0 + 1, x0 - X0 + 1 : x1 - X0 + 1] = 0
        dist = cv2.distanceTransform(grid, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
        ok = (dist >= CHECK_CLEARANCE + 0.5).astype(np.uint8)  # centre-to-centre >= clearance + half a unit
        _, lab = cv2.connectedComponents(ok, connectivity=4)
        seen = {int(lab[py - Y0 + 1, px - X0 + 1]) for px, py in self.probes}
        if not seen or 0 in seen or len(seen) != 1:
            return False
        (region,) = seen
        if np.any(ok.astype(bool) & (lab != region)):
            return False
        # and no free pocket shut in behind furniture (all free space stays one region)
        n, _ = cv2.connectedComponents(grid, connectivity=4)
        return bool(n <= 2)


# ------------------------------------------------------------------------------------ recipes
def _office(r: Room) -> None:
    n = 1 + r.w * r.h // 3200  # one desk per 8 m2
    for _ in range(min(n, 4)):
        r.against(desk(2 * r.randint(12, 16)))
    if r.chance(70):
        r.against(shelving(2 * r.randint(8, 12), 8, "bookshelf", 190))
    if r.chance(40):
        r.corner(plant())


def _open_office(r: Room) -> None:
    A = 2 * r.randint(13, 15)
    for _ in range(8):
        if not r.free(desk_pair(A), first=True):
            break
    for _ in range(3):
        r.against(desk(A))
    r.corner(plant())
    r.against(cabinet(16, 10, 120))


def _meeting(r: Room, big: bool = False) -> None:
    long_, short = max(r.w, r.h), min(r.w, r.h)
    top = min(long_ - 2 * PASSAGE - 4, 140 if big else 100)
    done = False
    for L in range(top - top % 4, 23, -8):  # the longest table that fits
        for W, near, far in ((24, True, True), (20, True, True), (20, False, True), (16, False, False)):
            D = W + (10 if near else 0) + (10 if far else 0)
            if short - 2 * PASSAGE < D:
                continue
            chairs = max(1, L // 14)
            if r.free(table(L, W, chairs if near else 0, chairs if far else 0), centre=True):
                done = True
                break
        if done:
            break
    wb = 2 * r.randint(14, 20)
    r.against(Template(wb, 1, (("whiteboard", 0, 0, wb, 1, 90, 200),)))
    if r.chance(50):
        r.corner(plant())


def _kitchen(r: Room) -> None:
    L = min(r.wall_len() - 30, 2 * r.randint(24, 44))
    placed = False
    while L >= 24 and not placed:
        placed = r.against(counter(L), first=False)
        L -= 12
    r.against(fridge())
    if r.w * r.h >= 4800:  # 12 m2
        r.free(table(24, 16, 2, 2), centre=True)
    elif r.chance(50):
        r.against(counter(2 * r.randint(12, 18)))


def _toilet(r: Room) -> None:
    """Cubicles in a toilet of 8 m2 or more (an office's), else one toilet and a basin (a home's)."""
    placed = False
    if r.w * r.h >= 3200:
        n = min(3, (r.wall_len() - 2 * ZONE_SIDE) // 18)
        while n >= 1 and not placed:
            placed = r.against(toilet_stall(n))
            n -= 1
    if not placed:
        r.against(toilet())
    r.against(vanity(2 * r.randint(10, 20)))


def _bathroom(r: Room) -> None:
    r.against(bathtub())
    r.against(toilet())
    r.against(vanity(2 * r.randint(10, 14)))


def _bedroom(r: Room) -> None:
    width = 32 if r.w * r.h >= 3600 and r.chance(70) else 18
    options = [bed(width), bed(width, stands=False), bed(18), bed(18, stands=False), bed_along(18), bed_along(16)]
    for t in options:  # the widest bed that fits
        if r.against(t):
            break
    r.against(wardrobe(2 * r.randint(12, 20)))
    if r.w * r.h >= 5200 and r.chance(60):
        r.against(desk(24))


def _living(r: Room) -> None:
    if not r.against(sofa(2 * r.randint(18, 22))):
        r.against(sofa(36, coffee_table=False))
    r.against(tv_unit())
    if r.chance(60):
        r.against(armchair())
    if r.chance(60):
        r.against(shelving(2 * r.randint(8, 14), 8, "bookshelf", 190))
    if r.w * r.h >= 8000:  # 20 m2: a dining corner too
        r.free(table(28, 16, 2, 2))
    r.corner(plant())


def _dining(r: Room) -> None:
    for L, W, n in ((36, 18, 3), (28, 16, 2), (20, 16, 1)):
        if r.free(table(L, W, n, n), centre=True):
            break
    r.against(cabinet(2 * r.randint(14, 20), 10, 90, "sideboard"))
    if r.chance(50):
        r.corner(plant())


def _storage(r: Room) -> None:
    for _ in range(3):
        L = min(r.wall_len(), 2 * r.randint(16, 30))
        while L >= 16 and not r.against(shelving(L)):
            L -= 8
    if r.chance(50):
        r.against(cabinet(10, 10, 40, "boxes"))


def _server(r: Room) -> None:
    n = max(1, min(6, (r.wall_len() - 2 * PASSAGE) // 12))
    while n >= 1 and not r.against(racks(n)):
        n -= 1
    r.against(racks(max(1, n // 2)))


def _copy(r: Room) -> None:
    r.against(Template(20, 13, (("copier", 0, 0, 20, 13, 0, 110),)))
    r.against(shelving(24))


def _laundry(r: Room) -> None:
    r.against(washers(2)) or r.against(washers(1))
    r.against(shelving(2 * r.randint(10, 16), 8))


def _lab(r: Room, kind: str = "lab_bench", top: str = "bench_top") -> None:
    long_ = max(r.w, r.h)
    L = min(long_ - 2 * PASSAGE - 10, 2 * r.randint(40, 70))
    for _ in range(5):
        if L < 30 or not r.free(bench(L, 30, kind, top), first=True):
            break
    for _ in range(3):
        r.against(bench(2 * r.randint(20, 36), 15, kind, top))
    r.against(cabinet(20, 12, 200, "tall_cabinet"))


def _classroom(r: Room) -> None:
    r.against(desk(28, seat=True, screen=False))
    n = max(1, min(4, (max(r.w, r.h) - 2 * PASSAGE) // 30))
    for _ in range(12):
        if not r.free(student_row(n), first=True):
            break
    r.against(Template(40, 1, (("whiteboard", 0, 0, 40, 1, 90, 200),)))


def _lecture(r: Room) -> None:
    L = min(max(r.w, r.h) - 2 * PASSAGE - 10, 160)
    for _ in range(12):
        if L < 30 or not r.free(lecture_row(L), first=True):
            break
    r.against(desk(32, seat=False, screen=False))
    r.against(Template(60, 1, (("whiteboard", 0, 0, 60, 1, 90, 220),)))


def _library(r: Room) -> None:
    L = min(max(r.w, r.h) - 2 * PASSAGE - 10, 2 * r.randint(24, 40))
    for _ in range(10):
        if L < 20 or not r.free(shelving(L, 12, "bookshelf", 200), first=True, axis="y" if r.w >= r.h else "x"):
            break
    for _ in range(3):
        r.against(shelving(2 * r.randint(16, 30), 8, "bookshelf", 200))
    r.free(table(28, 18, 2, 2))


def _cafeteria(r: Room) -> None:
    r.against(counter(min(r.wall_len() - 40, 2 * r.randint(30, 50)), wall_cabinets=False, kind="serving_counter"))
    for _ in range(12):
        if not r.free(table(24, 16, 2, 2), first=True):
            break


def _gym(r: Room) -> None:
    for _ in range(4):
        r.against(treadmill())
    r.against(Template(30, 12, (("weight_rack", 0, 0, 30, 12, 0, 150),)))
    for _ in range(2):
        r.free(Template(24, 8, (("gym_bench", 0, 0, 24, 8, 0, 45),)))


def _lobby(r: Room) -> None:
    r.free(Template(40, 14, (("reception", 0, 0, 40, 14, 0, 108), ("worktop", 0, 0, 40, 3, 108, 112))), centre=True)
    r.against(sofa(40, coffee_table=False))
    r.against(sofa(40, coffee_table=False))
    r.corner(plant())
    r.corner(plant())


def _study(r: Room) -> None:
    r.against(desk(28))
    r.against(shelving(2 * r.randint(10, 16), 8, "bookshelf", 200))
    r.corner(plant())


def _generic(r: Room) -> None:
    r.free(table(24, 16, 1, 1), centre=True) or r.against(cabinet(20, 10, 110))
    r.corner(plant())


RECIPES: dict[str, Callable[[Room], None]] = {
    "office": _office,
    "open office": _open_office,
    "meeting room": _meeting,
    "conference room": lambda r: _meeting(r, big=True),
    "kitchen": _kitchen,
    "toilet": _toilet,
    "bathroom": _bathroom,
    "bedroom": _bedroom,
    "living room": _living,
    "family room": _living,
    "dining room": _dining,
    "storage": _storage,
    "closet": _storage,
    "cleaning room": _storage,
    "server room": _server,
    "copy room": _copy,
    "laundry": _laundry,
    "lab": _lab,
    "workshop": lambda r: _lab(r, "workbench", "wood_top"),
    "classroom": _classroom,
    "lecture room": _lecture,
    "lecture hall": _lecture,
    "library": _library,
    "cafeteria": _cafeteria,
    "gym": _gym,
    "lobby": _lobby,
    "study": _study,
}

FALLBACKS = (plant, lambda: cabinet(10, 10, 110), lambda: cabinet(6, 6, 90, "boxes"))


def _zones(interior: Rect, openings: list[tuple[str, int, int, int]]) -> tuple[list[Rect], list[tuple[int, int]]]:
    """Keep-clear zones and probe points (0.55 m inside, mid-door) of a room's openings.
    An opening is (axis, edge, lo, hi): axis 'v' a wall at x = edge spanning y in [lo, hi)."""
    X0, Y0, X1, Y1 = interior
    zones: list[Rect] = []
    probes: list[tuple[int, int]] = []
    for axis, edge, lo, hi in openings:
        mid = (lo + hi) // 2
        if axis == "v":
            if edge <= X0:
                zones.append((X0, lo - ZONE_SIDE, X0 + ZONE_DEPTH, hi + ZONE_SIDE))
                probes.append((X0 + ZONE_DEPTH // 2, mid))
            else:
                zones.append((X1 - ZONE_DEPTH, lo - ZONE_SIDE, X1, hi + ZONE_SIDE))
                probes.append((X1 - 1 - ZONE_DEPTH // 2, mid))
        else:
            if edge <= Y0:
                zones.append((lo - ZONE_SIDE, Y0, hi + ZONE_SIDE, Y0 + ZONE_DEPTH))
                probes.append((mid, Y0 + ZONE_DEPTH // 2))
            else:
                zones.append((lo - ZONE_SIDE, Y1 - ZONE_DEPTH, hi + ZONE_SIDE, Y1))
                probes.append((mid, Y1 - 1 - ZONE_DEPTH // 2))
    return zones, probes


def furnish_room(name: str, interior: Rect, openings: list[tuple[str, int, int, int]],
                 rng: np.random.Generator) -> list[Part]:
    """The parts furnishing one room (never empty), by its name."""
    zones, probes = _zones(interior, openings)
    room = Room(interior, zones, probes, rng)
    RECIPES.get(name, _generic)(room)
    while room.groups and not room.usable():
        room.groups.pop()
    for make in FALLBACKS:
        if room.groups:
            break
        if room.corner(make()) or room.against(make()):
            if not room.usable():
                room.groups.pop()
    return [p for _, parts, _ in room.groups for p in parts]


def pick_dark(names: list[str], rng: np.random.Generator) -> list[bool]:
    """Which rooms are unlit (seeded); storage-like rooms are more often."""
    return [int(rng.integers(0, 100)) < DARK_LIKELY.get(n, DARK_OTHER) for n in names]
