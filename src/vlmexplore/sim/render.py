"""A first-person RGB camera: one ray per image column, walls, floor and ceiling (a ray caster).

Walls are extruded cells of the ground truth, ``wall_height_m`` tall, seen from an eye at
``camera_height_m`` through a pinhole of ``camera_hfov_deg`` (square pixels, level camera). Each
wall takes the colour of the room it faces (``World.labels`` when the world has them, else regions
found by cutting the free space at doorways), shaded by which way its face points and fogged with
distance; out-of-bounds space is drawn near-black (like the holes of a scanned mesh). Doorways are
gaps: the ray goes on into the next room, whose walls have another colour. The floor has 1 m
tiles so that perspective (a corridor's converging lines, a room's extent) is easy to read; dark
vertical lines mark wall corners and jambs, a dark skirting runs along the floor.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
from scipy import ndimage

from vlmexplore.core.config import SimConfig
from vlmexplore.sim.geometry import Geometry
from vlmexplore.sim.raycast import PaddedGrid, face_distance, first_blocked, uniform_table
from vlmexplore.worlds.world import OUT_OF_BOUNDS, World

N_DIRECTIONS = 8192

# Muted, well separated wall colours (RGB); a room gets one by its id.
PALETTE = np.array(
    [
        [214, 196, 160],  # sand
        [150, 186, 214],  # sky blue
        [200, 150, 150],  # dusty rose
        [160, 200, 160],  # sage
        [214, 214, 150],  # pale yellow
        [180, 160, 210],  # lavender
        [220, 175, 120],  # apricot
        [140, 200, 200],  # teal
        [210, 210, 210],  # light grey
        [190, 170, 140],  # taupe
        [230, 160, 190],  # pink
        [170, 190, 120],  # olive
    ],
    dtype=np.float32,
)
OOB_COLOUR = np.array([14, 14, 18], dtype=np.float32)
FLOOR_COLOUR = np.array([120, 100, 82], dtype=np.float32)  # wooden brown
CEILING_COLOUR = np.array([236, 236, 230], dtype=np.float32)
FOG_COLOUR = np.array([168, 168, 172], dtype=np.float32)


def room_regions(world: World, door_width_m: float = 1.2) -> np.ndarray:
    """int32 (H, W): a region id per free cell (0 elsewhere), cut at openings narrower than
    ``door_width_m``: free space eroded by half a door width, split into components, then every
    free cell takes the nearest component's id. Uses ``World.labels`` where they are non-zero."""
    free = world.cells == 0
    k = max(1, int(round(door_width_m / 2.0 / world.resolution)))
    ker = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * k + 1, 2 * k + 1))
    core = cv2.erode(free.astype(np.uint8), ker, borderType=cv2.BORDER_CONSTANT, borderValue=0)
    n, lab = cv2.connectedComponents(core, connectivity=8)
    if n > 1:
        _, (ir, ic) = ndimage.distance_transform_edt(lab == 0, return_indices=True)
        regions = lab[ir, ic].astype(np.int32)
    else:
        regions = np.ones(free.shape, dtype=np.int32)
    regions[~free] = 0
    if world.labels is not None and world.labels.shape == free.shape:
        labels = world.labels.astype(np.int32)
        has = (labels > 0) & free
        regions = np.where(has, labels, np.where(free, regions + int(labels.max()) + 1, 0))
    return regions


def _pack(rgb: np.ndarray) -> np.ndarray:
    """float RGB (..., 3) -> uint32 pixels whose bytes in memory are R, G, B, 255."""
    c = np.clip(rgb, 0, 255).astype(np.uint8)
    out = np.empty(c.shape[:-1] + (4,), dtype=np.uint8)
    out[..., :3] = c
    out[..., 3] = 255
    return out.view(np.uint32)[..., 0]


def _colour_of(region: np.ndarray) -> np.ndarray:
    # A fixed scramble so neighbouring ids get different colours.
    return PALETTE[(region.astype(np.int64) * 7 + 3) % len(PALETTE)]


class Renderer:
    def __init__(self, geom: Geometry, cfg: SimConfig, padded: PaddedGrid | None = None) -> None:
        self.geom = geom
        world = geom.world
        self.res = float(world.resolution)
        self.ox, self.oy = float(world.origin[0]), float(world.origin[1])
        self.w = int(cfg.rgb_width_px)
        self.h = int(cfg.rgb_height_px)
        hfov = math.radians(cfg.camera_hfov_deg)
        self.fx = (self.w / 2.0) / math.tan(hfov / 2.0)
        self.fy = self.fx
        self.cx = self.w / 2.0
        self.cy = self.h / 2.0
        self.eye = float(cfg.camera_height_m)
        self.wall_h = float(cfg.wall_height_m)
        self.range_m = float(cfg.render_range_m)
        self.fog_m = float(cfg.render_fog_m)
        u = np.arange(self.w, dtype=np.float64) + 0.5
        self.rel = -np.arctan((u - self.cx) / self.fx)  # column 0 = left = positive angle
        self.cos_rel = np.cos(self.rel)
        reach = int(math.ceil(self.range_m / self.res)) + 2
        self.table = uniform_table(N_DIRECTIONS, reach)
        pad = self.table.length + 2
        self.padded = padded if padded is not None and padded.pad >= pad else PaddedGrid(geom.blocked, pad)
        self.flat_off = self.padded.flat_offsets(self.table.dr, self.table.dc)
        self.cos_t = np.cos(self.table.angles)
        self.sin_t = np.sin(self.table.angles)
        cells = np.full((self.padded.hp, self.padded.wp), OUT_OF_BOUNDS, dtype=np.uint8)
        p = self.padded.pad
        cells[p : p + world.height, p : p + world.width] = world.cells
        self.cells_flat = cells.ravel()
        regions = np.zeros((self.padded.hp, self.padded.wp), dtype=np.int32)
        regions[p : p + world.height, p : p + world.width] = room_regions(world)
        self.regions_flat = regions.ravel()
        # Per-row geometry of the floor (below the horizon) and ceiling (above).
        v = np.arange(self.h, dtype=np.float64) + 0.5
        dv = v - self.cy
        with np.errstate(divide="ignore"):
            self.floor_z = np.where(dv > 0, self.fy * self.eye / dv, np.inf)
            self.ceil_z = np.where(dv < 0, self.fy * (self.wall_h - self.eye) / -dv, np.inf)
        self.rows = v[:, None]
        self.floor_rows = np.flatnonzero(dv > 0)
        fz = self.floor_z[self.floor_rows][:, None]
        self.floor_fwd = fz.astype(np.float32)  # forward distance of each floor row
        self.floor_lat = (fz * (-(u - self.cx) / self.fx)[None, :]).astype(np.float32)  # leftward
        self.rows = self.rows.astype(np.float32)
        # What does not depend on the pose: the ceiling, and the floor's fog for each tile tone.
        cf = self._fog(self.ceil_z)[:, None]
        ceil_rows = CEILING_COLOUR[None, :] * cf + FOG_COLOUR[None, :] * (1.0 - cf)
        bg = np.broadcast_to(ceil_rows[:, None, :], (self.h, self.w, 3))
        self.background32 = _pack(bg)
        ff = self._fog(self.floor_fwd / np.cos(self.rel)[None, :].astype(np.float32))[:, :, None]

        def tone(t: float) -> np.ndarray:
            return _pack(FLOOR_COLOUR[None, None, :] * (t * ff) + FOG_COLOUR[None, None, :] * (1.0 - ff))

        self.floor_a32 = tone(0.92)
        self.floor_b32 = tone(1.04)
        self.floor_g32 = tone(0.7)
        self.grout_ok = self.floor_fwd < 8.0  # no grout lines far away (they would alias)

    def _fog(self, d: np.ndarray) -> np.ndarray:
        return np.exp(-np.asarray(d) / self.fog_m).astype(np.float32)

    def render(self, x: float, y: float, yaw: float) -> np.ndarray:
        """uint8 (H, W, 3) RGB view from (x, y) facing ``yaw``."""
        res = self.res
        px = (x - self.ox) / res
        py = (y - self.oy) / res
        r0 = int(math.floor(py))
        c0 = int(math.floor(px))
        base = self.padded.flat(r0, c0)
        angles = yaw + self.rel
        dirs = self.table.direction_index(angles)
        first = first_blocked(self.padded.blocked, self.flat_off, dirs, base)
        no_hit = first < 0
        first = np.where(no_hit, self.table.length - 1, first)
        hit = self.flat_off[dirs, first] + np.int32(base)
        before = self.flat_off[dirs, np.maximum(first - 1, 0)] + np.int32(base)
        side = self.table.side[dirs, first]
        hr, hc = self.padded.unflat(hit)
        ca = np.cos(angles)
        sa = np.sin(angles)
        t_tab = self.table.t_enter[dirs, first] - ((px - (c0 + 0.5)) * ca + (py - (r0 + 0.5)) * sa)
        t = face_distance(self.padded, px, py, ca, sa, hr, hc, side, self.cos_t[dirs] < 0, self.sin_t[dirs] < 0, t_tab)
        dist = np.maximum(t, 0.02 / res) * res
        dist = np.where(no_hit, self.range_m, dist)
        z = np.maximum(dist * self.cos_rel, 1e-3)

        # Wall colour: the room on the viewer's side; out of bounds: near black; faces shaded.
        oob = self.cells_flat[hit] == OUT_OF_BOUNDS
        col = _colour_of(self.regions_flat[before])
        col = np.where(oob[:, None], OOB_COLOUR[None, :], col)
        shade = np.where(side == 0, 0.78, 1.0).astype(np.float32)
        f = self._fog(dist)
        wall = col * (shade * f)[:, None] + FOG_COLOUR[None, :] * (1.0 - f)[:, None]
        wall = np.where(no_hit[:, None], FOG_COLOUR[None, :], wall)
        # Corners and jambs: a dark line where the wall face changes between neighbouring columns.
        edge = np.zeros(self.w, dtype=bool)
        jump = np.abs(np.diff(z)) > 0.04 * np.minimum(z[1:], z[:-1]) + 0.02
        turn = side[1:] != side[:-1]
        e = jump | turn
        edge[1:] |= e
        edge[:-1] |= e & (z[:-1] < z[1:])  # draw the nearer side's line

        top = (self.cy - self.fy * (self.wall_h - self.eye) / z).astype(np.float32)
        bot = (self.cy + self.fy * self.eye / z).astype(np.float32)
        skirt_top = bot - (bot - top) * np.float32(0.04)
        wall32 = _pack(wall)
        dark32 = np.where(oob, wall32, _pack(wall * 0.55))
        # Floor: 1 m tiles in world coordinates (three tones, precomputed with the fog per pixel).
        cyaw, syaw = np.float32(math.cos(yaw)), np.float32(math.sin(yaw))
        wx = np.float32(x) + self.floor_fwd * cyaw - self.floor_lat * syaw
        wy = np.float32(y) + self.floor_fwd * syaw + self.floor_lat * cyaw
        fx = np.floor(wx)
        fy = np.floor(wy)
        checker = ((fx + fy).astype(np.int32) & 1).astype(bool)
        gx = wx - fx
        gy = wy - fy
        g = np.float32(0.012)
        grout = ((gx < g) | (gx > 1 - g) | (gy < g) | (gy > 1 - g)) & self.grout_ok
        # Compose on packed RGBA pixels (one uint32 each): far fewer element operations.
        img = self.background32.copy()
        fr0 = int(self.floor_rows[0])
        img[fr0:] = np.where(grout, self.floor_g32, np.where(checker, self.floor_b32, self.floor_a32))
        rows = self.rows
        in_wall = (rows >= top[None, :]) & (rows < bot[None, :])
        img = np.where(in_wall, np.where(rows >= skirt_top[None, :], dark32[None, :], wall32[None, :]), img)
        img = np.where(in_wall & edge[None, :], dark32[None, :], img)
        return np.ascontiguousarray(img.view(np.uint8).reshape(self.h, self.w, 4)[:, :, :3])
