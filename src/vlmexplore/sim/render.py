"""A first-person RGB camera: walls, floor, ceiling and furniture, by ray casting and plane warps.

The eye is ``camera_height_m`` above the floor and looks level through a pinhole of
``camera_hfov_deg`` (square pixels), ``rgb_width_px`` x ``rgb_height_px`` (640 x 480 by default,
Habitat's camera). What is drawn:

- **Walls**: one ray per image column through the ground truth's walls (furniture is not a wall
  here), ``wall_height_m`` tall. The hit is refined on a slightly blurred copy of the wall mask,
  so a rasterised diagonal wall is a smooth plane with one normal, not a row of cell faces.
  Faces are shaded by their normal, a dark line marks corners and jambs, and each wall shows the
  material of the room on the viewer's side (painted with a skirting, tiled, wood-panelled,
  concrete blocks, wallpaper: see ``sim.materials``).
- **Floor and ceiling**: the room's floor (carpet, planks, tiles, vinyl, concrete) and ceiling
  (suspended tiles, plaster), warped from top-down index images onto the screen (a floor seen
  through a pinhole is a homography of the plane); texture fades to each material's mean colour
  far away, where it could not be resolved.
- **Furniture** (``World.furniture``): boxes drawn with their own colours and heights (a desk top
  at 0.75 m seen from above, shelving 2 m tall), front to back over the walls; door openings
  (``World.doors``) get a lintel above 2.05 m and a dark wooden casing on the walls beside them.
- **Light**: a room in ``World.dark`` is unlit but not black: the robot's headlight shows it at
  ``render_dark_brightness`` (0.3) of its lit brightness near the camera, falling to 40 % of that
  with distance (scale ``HEADLIGHT_M``), its texture, edges and furniture still visible. Black is
  kept for what cannot be crossed: out-of-bounds space (outside the map, voids), drawn near black
  at any distance, like the holes of a scanned mesh. Everything else fades into grey fog with
  distance (``render_fog_m``; nothing past ``render_range_m``).
- **Maps** (a world with neither furniture nor doors: a SLAM map, a HouseExpo plan): the occupied
  cells are split by ``worlds.scene``: small blobs (at most ``render_clutter_max_area_m2``: chair
  and table legs, scan specks) are low boxes ``render_clutter_height_m`` tall, everything larger a
  wall; openings ``render_door_min_width_m`` to ``render_door_max_width_m`` wide through a wall get
  a door frame and lintel as a generated building's doors do.

Room types come from ``World.label_names`` (the generator's names or HouseExpo categories). Free
space without labels is cut into regions at openings narrower than 1.2 m, and each region is a
corridor (long and narrow) or a room of the map's building (a hall: concrete; else a dwelling:
wood floors, painted walls): one set of materials per map. On an unlabelled map each wall
component has one material (that of the space most of it faces), the same from every side.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
from scipy import ndimage

from vlmexplore.core.config import SimConfig
from vlmexplore.sim import materials as mat
from vlmexplore.sim.geometry import Geometry
from vlmexplore.sim.raycast import PaddedGrid, face_distance, first_blocked, uniform_table
from vlmexplore.worlds.scene import classify_occupied, find_doors, space_kinds
from vlmexplore.worlds.world import OUT_OF_BOUNDS, WALL, Box, World

N_DIRECTIONS = 8192
MAX_LAYERS = 6  # furniture boxes drawn per column (the nearest ones)
SHELF_HEIGHTS_M = (0.42, 0.84, 1.26, 1.68)  # shelf boards drawn on shelving fronts
FOG_LEVELS = 32
FLOOR_FINE_M = 3.5  # floor texture in full detail nearer than this ...
FLOOR_MEDIUM_M = 9.0  # ... without its thin lines up to this, and its mean colour beyond
CEILING_FINE_M = 5.0
MAX_TEXELS = 12_000_000  # floor / ceiling index images: the texel grows for very large maps
HEADLIGHT_M = 4.0  # unlit rooms: light falls from 1 to HEADLIGHT_FLOOR as exp(-d / HEADLIGHT_M)
HEADLIGHT_FLOOR = 0.4
MAP_NORMAL_BLUR_M = 0.15  # a map's wall normals: from its wall mask blurred this much
OOB_COLOUR = np.array([14, 14, 18], dtype=np.float32)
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


def _box_cells(world: World) -> list[tuple[int, int, int, int]]:
    """(row0, row1, col0, col1) of each furniture box: the cells whose centre lies within half a
    cell of it (exactly its cells when it is aligned with the grid, as generated boxes are)."""
    res = world.resolution
    ox, oy = world.origin[0], world.origin[1]
    eps = 0.01
    out = []
    for b in world.furniture:
        c0 = max(0, math.floor((b.x0 - ox) / res - 1 + eps) + 1)
        c1 = min(world.width, math.ceil((b.x1 - ox) / res - eps))
        r0 = max(0, math.floor((b.y0 - oy) / res - 1 + eps) + 1)
        r1 = min(world.height, math.ceil((b.y1 - oy) / res - eps))
        out.append((r0, max(r0, r1), c0, max(c0, c1)))
    return out


def furniture_cells(world: World) -> np.ndarray:
    """bool (H, W): WALL cells that belong to furniture."""
    out = np.zeros(world.cells.shape, dtype=bool)
    for r0, r1, c0, c1 in _box_cells(world):
        out[r0:r1, c0:c1] = True
    return out & (world.cells == WALL)


def _component_material(wall_ids: np.ndarray, cell_wall: np.ndarray, n_kinds: int) -> np.ndarray:
    """``cell_wall`` (a wall material per cell: that of the nearest free space) with each wall
    component's cells set to its most common material: one material per wall, on every face."""
    on = wall_ids > 0
    if not on.any():
        return cell_wall
    n = (int(wall_ids.max()) + 1) * n_kinds
    votes = np.bincount(wall_ids[on].astype(np.int64) * n_kinds + cell_wall[on], minlength=n)
    best = votes.reshape(-1, n_kinds).argmax(axis=1)
    return np.where(on, best[wall_ids], cell_wall).astype(cell_wall.dtype)


def _pack(rgb: np.ndarray) -> np.ndarray:
    """float RGB (..., 3) -> uint32 pixels whose bytes in memory are R, G, B, 255."""
    c = np.clip(rgb, 0, 255).astype(np.uint8)
    out = np.empty(c.shape[:-1] + (4,), dtype=np.uint8)
    out[..., :3] = c
    out[..., 3] = 255
    return out.view(np.uint32)[..., 0]


def headlight(d_m: np.ndarray) -> np.ndarray:
    """The share of an unlit surface's brightness the robot's headlight gives it at ``d_m``."""
    return (HEADLIGHT_FLOOR + (1.0 - HEADLIGHT_FLOOR) * np.exp(-np.asarray(d_m) / HEADLIGHT_M)).astype(np.float32)


def _fog_lut(pal: np.ndarray, void: np.ndarray, dark: np.ndarray, levels: int, fog_m: float,
             dim: float) -> np.ndarray:
    """uint32 (levels, M * 16): palette colours at ``levels`` fog factors f = exp(-d / fog_m) in
    0..1: fogged; ``void`` materials as they are; ``dark`` ones dimmed by the headlight instead."""
    pal = np.concatenate([pal, np.zeros((16 - pal.shape[0], 16, 3), dtype=np.float32)])  # 256 entries
    pad = np.zeros(16 - void.shape[0], dtype=bool)
    void, dark = np.concatenate([void, pad]), np.concatenate([dark, pad])
    f = np.linspace(0.0, 1.0, levels, dtype=np.float32)[:, None, None]
    flat = pal.reshape(-1, 3)[None, :, :]
    fogged = flat * f + FOG_COLOUR[None, None, :] * (1.0 - f)
    d = -fog_m * np.log(np.maximum(f, 1e-6))
    lit_dark = flat * (dim * headlight(d))
    out = np.where(np.repeat(dark, 16)[None, :, None], lit_dark, fogged)
    out = np.where(np.repeat(void, 16)[None, :, None], np.broadcast_to(flat, fogged.shape), out)
    return _pack(out)


def _spans(flat: np.ndarray, cols: np.ndarray, a: np.ndarray, b: np.ndarray, colours: np.ndarray, h: int,
           w: int) -> None:
    """Paint, in column ``cols[i]`` of a row-major (h, w) image, the rows whose centres lie in
    [a[i], b[i]) with ``colours[i]``."""
    lo = np.clip(np.ceil(a - 0.5), 0, h).astype(np.int64)
    hi = np.clip(np.ceil(b - 0.5), 0, h).astype(np.int64)
    n = np.maximum(hi - lo, 0)
    total = int(n.sum())
    if total == 0:
        return
    start = np.repeat(lo * w + cols, n)
    step = np.arange(total, dtype=np.int64) - np.repeat(np.cumsum(n) - n, n)
    flat[start + step * w] = np.repeat(colours, n)


class Renderer:
    def __init__(self, geom: Geometry, cfg: SimConfig, padded: PaddedGrid | None = None) -> None:
        self.geom = geom
        world = geom.world
        self.world = world
        self.res = float(world.resolution)
        self.ox, self.oy = float(world.origin[0]), float(world.origin[1])
        self.w = int(cfg.rgb_width_px)
        self.h = int(cfg.rgb_height_px)
        hfov = math.radians(cfg.camera_hfov_deg)
        self.hfov = hfov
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
        self.cols = np.arange(self.w)
        self.rows_f = (np.arange(self.h, dtype=np.float32) + 0.5)[:, None]
        self.dim = float(cfg.render_dark_brightness)

        # Walls: the ground truth less the furniture (on a map: less the clutter, see worlds.scene).
        furn = furniture_cells(world)
        self.doors = world.doors
        self.clutter: tuple[Box, ...] = ()
        wall_ids = None
        if not world.furniture and not world.doors:
            occ = classify_occupied(world, cfg.render_clutter_max_area_m2, cfg.render_clutter_height_m)
            furn = furn | occ.clutter
            self.clutter = occ.boxes
            wall_ids = occ.wall_ids
            self.doors = find_doors(world, occ.wall_ids > 0, occ.wall_ids, cfg.render_door_min_width_m,
                                    cfg.render_door_max_width_m)
        structural = geom.blocked & ~furn
        reach = int(math.ceil(self.range_m / self.res)) + 2
        self.table = uniform_table(N_DIRECTIONS, reach)
        pad = self.table.length + 2
        if padded is not None and padded.pad >= pad and not furn.any():  # the walls are all that blocks
            self.padded = padded
        else:
            self.padded = PaddedGrid(structural, pad)
        self.flat_off = self.padded.flat_offsets(self.table.dr, self.table.dc)
        self.cos_t = np.cos(self.table.angles)
        self.sin_t = np.sin(self.table.angles)
        # A softened wall mask: its 0.5 level is a smooth surface through rasterised diagonals.
        soft = cv2.GaussianBlur(structural.astype(np.float32), (0, 0), 0.8, borderType=cv2.BORDER_REPLICATE)
        self.soft = np.pad(soft, 2, constant_values=1.0)
        # Face normals from a wider blur on a map, whose scanned walls are jagged cell by cell: one
        # shade along a wall, not a curtain of stripes.
        self.soft_normal = self.soft
        if wall_ids is not None:
            sigma = max(0.8, MAP_NORMAL_BLUR_M / self.res)
            wide = cv2.GaussianBlur(structural.astype(np.float32), (0, 0), sigma, borderType=cv2.BORDER_REPLICATE)
            self.soft_normal = np.pad(wide, 2, constant_values=1.0)

        # Rooms and their materials.
        region_of = self._regions(world)
        n_regions = int(region_of.max()) + 1
        kinds = ["default"] * n_regions
        named = np.zeros(n_regions, dtype=bool)
        for rid, name in world.label_names.items():
            if 0 < rid < n_regions:
                kinds[rid] = mat.room_type(name)
                named[rid] = True
        free = world.cells == 0
        unnamed = np.where(free & ~named[region_of], region_of, 0)
        if unnamed.any():  # regions without a name: a corridor or a room of the map's building, by shape
            _, by_shape = space_kinds(unnamed, self.res)
            for rid, kind in by_shape.items():
                kinds[rid] = kind
        dark_region = np.zeros(n_regions, dtype=bool)
        dark_region[[r for r in world.dark if 0 < r < n_regions]] = True
        wall_index = np.array([mat.WALL_KINDS.index(k) for k in kinds], dtype=np.int16)
        floor_index = np.array([mat.FLOOR_KINDS.index(k) for k in kinds], dtype=np.int16)
        ceil_index = np.array([mat.CEILING_KINDS.index(mat.ceiling_kind(k)) for k in kinds], dtype=np.int16)
        dark_cell = dark_region[region_of]
        oob = world.cells == OUT_OF_BOUNDS
        # Per cell (unpadded, flat; cells outside the grid are out of bounds): the wall material of
        # the room a face looks into (on an unlabelled map: of the wall component it belongs to),
        # unlit, a door casing, out of bounds.
        self.void_wall = mat.WALL_KINDS.index(mat.VOID)
        cell_wall = wall_index[region_of]
        self.by_component = wall_ids is not None and not world.label_names
        if self.by_component and wall_ids is not None:
            cell_wall = _component_material(wall_ids, cell_wall, len(mat.WALL_KINDS))
        self.wall_mat_flat = np.where(oob, self.void_wall, cell_wall).astype(np.int16).ravel()
        self.dark_flat = dark_cell.ravel()
        self.oob_flat = oob.ravel()
        self.wall_pat, self.wall_pal = mat.wall_materials()
        n_rows = max(1, int(round(self.wall_h / mat.WALL_TEXEL_M)))  # the wall's texture rows, floor up
        self.wall_texel = self.wall_h / n_rows
        self.strip_off = np.minimum(np.arange(n_rows), mat.WALL_ROWS - 1) * mat.WALL_COLS
        self.cols16 = np.arange(self.w) * 16
        self.row_arm = (self.cy - (np.arange(self.h, dtype=np.float32) + 0.5))[:, None].astype(np.float32)
        self.map_x = np.ascontiguousarray(np.broadcast_to(np.arange(self.w, dtype=np.float32)[None, :], (self.h, self.w)))
        self.map_y = np.empty((self.h, self.w), dtype=np.float32)
        self.n_wall = len(mat.WALL_KINDS)
        self.wall_pat_flat = self.wall_pat.ravel()
        self.frame_flat = self._frame_cells(world, structural).ravel()

        # Floor and ceiling index images (row 0 at the lowest y, like the grid).
        span = max(world.width, 1) * self.res * max(world.height, 1) * self.res
        self.ts = max(mat.TEXEL_M, math.sqrt(span / MAX_TEXELS))
        fmat = np.where(oob, mat.FLOOR_KINDS.index(mat.VOID),
                        np.where(dark_cell, mat.FLOOR_KINDS.index(mat.DARK), floor_index[region_of])).astype(np.uint8)
        cmat = np.where(oob, mat.CEILING_KINDS.index(mat.VOID),
                        np.where(dark_cell, mat.CEILING_KINDS.index(mat.DARK), ceil_index[region_of])).astype(np.uint8)
        fine_p, fine_pal = mat.floor_materials(True)
        medium_p, _ = mat.floor_materials(False)
        self.floor_fine = self._index_image(fmat, fine_p)
        self.floor_medium = self._index_image(fmat, medium_p)
        ceil_p, ceil_pal = mat.ceiling_materials()
        self.ceiling_img = self._index_image(cmat, ceil_p)
        self.void_floor = mat.FLOOR_KINDS.index(mat.VOID) * 16
        self.void_ceiling = mat.CEILING_KINDS.index(mat.VOID) * 16
        def lut(pal: np.ndarray, kinds: tuple[str, ...]) -> np.ndarray:
            void, dark = np.array([k == mat.VOID for k in kinds]), np.array([k == mat.DARK for k in kinds])
            mean = np.repeat(pal[:, mat.MEAN : mat.MEAN + 1], 16, axis=1)
            return np.concatenate([_fog_lut(p, void, dark, FOG_LEVELS, self.fog_m, self.dim) for p in (pal, mean)],
                                  axis=1).ravel()  # (level, [detailed 256 | mean 256])

        self.floor_lut = lut(fine_pal, mat.FLOOR_KINDS)
        self.ceil_lut = lut(ceil_pal, mat.CEILING_KINDS)
        # Per-pixel fog level and band of the floor (below the horizon) and ceiling (above): fixed.
        v = np.arange(self.h, dtype=np.float64) + 0.5
        dv = v - self.cy
        with np.errstate(divide="ignore"):
            floor_z = np.where(dv > 0, self.fy * self.eye / dv, np.inf)
            ceil_z = np.where(dv < 0, self.fy * (self.wall_h - self.eye) / -dv, np.inf)
        self.floor_rows = np.flatnonzero(dv > 0)
        self.ceil_rows = np.flatnonzero(dv < 0)
        inv_cos = 1.0 / self.cos_rel[None, :]

        def offsets(z: np.ndarray, rows: np.ndarray, fine_m: float) -> np.ndarray:
            d = z[rows][:, None] * inv_cos
            level = np.rint(np.exp(-d / self.fog_m) * (FOG_LEVELS - 1)).astype(np.int32)
            mean = np.broadcast_to((z[rows] >= fine_m)[:, None], d.shape)
            return (level * 512 + mean * 256).astype(np.int32)

        self.floor_off = offsets(floor_z, self.floor_rows, FLOOR_MEDIUM_M)
        self.ceil_off = offsets(ceil_z, self.ceil_rows, CEILING_FINE_M)
        fz = floor_z[self.floor_rows]
        self.floor_split = int(np.searchsorted(-fz, -FLOOR_FINE_M))  # floor rows before: farther than fine

        # Furniture and lintels as boxes.
        self._boxes(world)

    # ------------------------------------------------------------------------------ setup helpers
    def _regions(self, world: World) -> np.ndarray:
        """A region id for every cell: its room (labels), or a region cut at narrow openings; cells
        that are not free take the nearest free cell's (the floor under a desk is the room's)."""
        regions = room_regions(world)
        free = world.cells == 0
        if world.labels is not None and world.labels.shape == free.shape and world.label_names:
            labelled = (world.labels > 0) & free
            if labelled.any():
                d, (ir, ic) = ndimage.distance_transform_edt(~labelled, return_indices=True)
                near = free & ~labelled & (d * self.res <= 0.3)  # doorways and thresholds join a room
                regions = np.where(near, world.labels[ir, ic], regions)
        if not free.any():
            return regions
        for b, (r0, r1, c0, c1) in zip(world.furniture, _box_cells(world), strict=True):
            if b.room > 0:  # under and behind furniture: its own room (the nearest free cell may lie across a wall)
                sub = regions[r0:r1, c0:c1]
                sub[~free[r0:r1, c0:c1]] = b.room
        _, (ir, ic) = ndimage.distance_transform_edt(regions == 0, return_indices=True)
        return np.asarray(regions[ir, ic], dtype=np.int32)

    def _frame_cells(self, world: World, structural: np.ndarray) -> np.ndarray:
        """Wall cells beside each door opening (0.1 m each side along the wall): the casing."""
        out = np.zeros(world.cells.shape, dtype=bool)
        res = self.res
        extra = max(0.1, 1.01 * res)
        for x0, y0, x1, y1 in self.doors:
            if x1 - x0 >= y1 - y0:
                x0, x1 = x0 - extra, x1 + extra
            else:
                y0, y1 = y0 - extra, y1 + extra
            c0 = max(0, int(math.floor((x0 - self.ox) / res + 0.01)))
            c1 = min(world.width, int(math.ceil((x1 - self.ox) / res - 0.01)))
            r0 = max(0, int(math.floor((y0 - self.oy) / res + 0.01)))
            r1 = min(world.height, int(math.ceil((y1 - self.oy) / res - 0.01)))
            if c0 < c1 and r0 < r1:
                out[r0:r1, c0:c1] = True
        return out & structural

    def _index_image(self, cell_mat: np.ndarray, patterns: np.ndarray) -> np.ndarray:
        """uint8 (rows, cols) texel image: material * 16 + pattern slot, in world texels."""
        world = self.world
        wt = int(math.ceil(world.width * self.res / self.ts))
        ht = int(math.ceil(world.height * self.res / self.ts))
        rc = np.minimum(((np.arange(ht) + 0.5) * self.ts / self.res).astype(np.int64), world.height - 1)
        cc = np.minimum(((np.arange(wt) + 0.5) * self.ts / self.res).astype(np.int64), world.width - 1)
        m = cell_mat[rc][:, cc]
        period = patterns.shape[1]
        reps = (ht // period + 1, wt // period + 1)
        out = np.zeros((ht, wt), dtype=np.uint8)
        for k in np.unique(cell_mat).tolist():
            tiled = np.tile(patterns[k], reps)[:ht, :wt] + np.uint8(16 * k)
            np.copyto(out, tiled, where=m == k)
        return out

    def _boxes(self, world: World) -> None:
        boxes = list(world.furniture) + list(self.clutter)
        kinds = [b.kind for b in boxes]
        geo = [(b.x0, b.y0, b.x1, b.y1, b.z0, b.z1) for b in boxes]
        dark = [b.room in world.dark for b in boxes]
        for x0, y0, x1, y1 in self.doors:  # the casing's head over the opening, the wall above it
            if mat.FRAME_TOP_M < self.wall_h:
                kinds += ["casing", "lintel"]
                geo += [(x0, y0, x1, y1, mat.DOOR_TOP_M, mat.FRAME_TOP_M), (x0, y0, x1, y1, mat.FRAME_TOP_M, self.wall_h)]
                dark += [False, False]
        self.n_boxes = len(geo)
        if not geo:
            return
        g = np.array(geo, dtype=np.float64)
        self.bx0, self.by0, self.bx1, self.by1, self.bz0, self.bz1 = (g[:, k] for k in range(6))
        spec = [mat.FURNITURE.get(k, mat.UNKNOWN_FURNITURE) for k in kinds]
        self.b_scale = np.where(np.array(dark), self.dim, 1.0).astype(np.float32)
        self.b_side = np.array([s[0] for s in spec], dtype=np.float32)
        self.b_top = np.array([s[1] for s in spec], dtype=np.float32) * self.b_scale[:, None]
        self.b_pattern = np.array([mat.PATTERNS.index(s[2]) for s in spec], dtype=np.int8)
        self.b_dark = np.array(dark)
        self.b_cx = (self.bx0 + self.bx1) / 2
        self.b_cy = (self.by0 + self.by1) / 2
        self.b_r = np.hypot(self.bx1 - self.bx0, self.by1 - self.by0) / 2

    def _fog(self, d: np.ndarray) -> np.ndarray:
        return np.exp(-np.asarray(d) / self.fog_m).astype(np.float32)

    # ---------------------------------------------------------------------------------- render
    def render(self, x: float, y: float, yaw: float) -> np.ndarray:
        """uint8 (H, W, 3) RGB view from (x, y) facing ``yaw``."""
        img = np.empty((self.h, self.w), dtype=np.uint32)
        self._floor_ceiling(img, x, y, yaw)
        wall_d = self._walls(img, x, y, yaw)
        if self.n_boxes:
            self._furniture(img, x, y, yaw, wall_d)
        return np.asarray(cv2.cvtColor(img.view(np.uint8).reshape(self.h, self.w, 4), cv2.COLOR_RGBA2RGB))

    def _homography(self, x: float, y: float, yaw: float, k: float, row0: int, up: bool) -> np.ndarray:
        """dst pixel (col, row - row0) -> texel of the floor (or ceiling, ``up``) plane."""
        c, s = math.cos(yaw), math.sin(yaw)
        ts = self.ts
        ax = (x - self.ox) / ts - 0.5
        ay = (y - self.oy) / ts - 0.5
        kk = k / ts
        b = row0 + 0.5 - self.cy
        sg = -1.0 if up else 1.0
        u0 = 0.5 - self.cx
        return np.array([
            [kk * s / self.fx, sg * ax, sg * ax * b + kk * (c + s * u0 / self.fx)],
            [-kk * c / self.fx, sg * ay, sg * ay * b + kk * (s - c * u0 / self.fx)],
            [0.0, sg, sg * b],
        ])

    def _warp(self, src: np.ndarray, m: np.ndarray, rows: int, border: int) -> np.ndarray:
        return cv2.warpPerspective(src, m, (self.w, rows), flags=cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP,
                                   borderMode=cv2.BORDER_CONSTANT, borderValue=border)

    def _floor_ceiling(self, img: np.ndarray, x: float, y: float, yaw: float) -> None:
        f0 = int(self.floor_rows[0])
        n = self.floor_rows.size
        split = self.floor_split
        k = self.fy * self.eye
        idx = np.empty((n, self.w), dtype=np.uint8)
        if split > 0:
            idx[:split] = self._warp(self.floor_medium, self._homography(x, y, yaw, k, f0, False), split, self.void_floor)
        if split < n:
            idx[split:] = self._warp(self.floor_fine, self._homography(x, y, yaw, k, f0 + split, False), n - split,
                                     self.void_floor)
        img[f0:] = np.take(self.floor_lut, self.floor_off + idx)
        nc = self.ceil_rows.size
        if nc:
            kc = self.fy * (self.wall_h - self.eye)
            cidx = self._warp(self.ceiling_img, self._homography(x, y, yaw, kc, 0, True), nc, self.void_ceiling)
            img[:nc] = np.take(self.ceil_lut, self.ceil_off + cidx)

    def _inner(self, r: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Flat indices into the unpadded grid (clipped) and whether (r, c) lies inside it."""
        h, w = self.world.height, self.world.width
        inside = (r >= 0) & (r < h) & (c >= 0) & (c < w)
        return np.clip(r, 0, h - 1) * w + np.clip(c, 0, w - 1), inside

    def _sample_soft(self, xs: np.ndarray, ys: np.ndarray, s: np.ndarray | None = None) -> np.ndarray:
        """Bilinear samples of the softened wall mask ``s`` (``self.soft``) at grid points (cells;
        centres at +0.5)."""
        s = self.soft if s is None else s
        u = xs + 1.5  # 2 cells of padding, centre convention
        v = ys + 1.5
        hs, ws = s.shape
        j0 = np.clip(np.floor(u).astype(np.int64), 0, ws - 2)
        i0 = np.clip(np.floor(v).astype(np.int64), 0, hs - 2)
        fu = np.clip(u - j0, 0.0, 1.0)
        fv = np.clip(v - i0, 0.0, 1.0)
        a = s[i0, j0] * (1 - fu) + s[i0, j0 + 1] * fu
        b = s[i0 + 1, j0] * (1 - fu) + s[i0 + 1, j0 + 1] * fu
        return np.asarray(a * (1 - fv) + b * fv)

    def _walls(self, img: np.ndarray, x: float, y: float, yaw: float) -> np.ndarray:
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

        # Smooth the surface: where the softened mask crosses its level near the face.
        steps = np.arange(-1.5, 1.3, 0.25)
        tt = t[:, None] + steps[None, :]
        vals = self._sample_soft(px + tt * ca[:, None], py + tt * sa[:, None])
        level = np.minimum(0.5, 0.6 * vals.max(axis=1))[:, None]
        above = vals >= level
        k = np.argmax(above, axis=1)
        rows = np.arange(self.w)
        ok = above[rows, k] & (k > 0) & ~no_hit
        km = np.maximum(k - 1, 0)
        v0, v1 = vals[rows, km], vals[rows, k]
        frac = np.clip((level[:, 0] - v0) / np.maximum(v1 - v0, 1e-6), 0.0, 1.0)
        t = np.where(ok, t + steps[km] + 0.25 * frac, t)
        hx, hy = px + t * ca, py + t * sa
        sn = self.soft_normal
        gx = self._sample_soft(hx + 1.0, hy, sn) - self._sample_soft(hx - 1.0, hy, sn)
        gy = self._sample_soft(hx, hy + 1.0, sn) - self._sample_soft(hx, hy - 1.0, sn)
        norm = np.hypot(gx, gy)
        flat_n = norm < 1e-3
        nx = np.where(flat_n, np.where(side == 0, -np.sign(ca), 0.0), -gx / np.maximum(norm, 1e-9))
        ny = np.where(flat_n, np.where(side == 0, 0.0, -np.sign(sa)), -gy / np.maximum(norm, 1e-9))

        dist = np.maximum(t, 0.02 / res) * res
        dist = np.where(no_hit, self.range_m, dist)
        z = np.maximum(dist * self.cos_rel, 1e-3)

        # Materials: the room on the viewer's side; out of bounds: void; a door casing beside openings.
        hit_in, hit_inside = self._inner(hr, hc)
        br, bc = self.padded.unflat(before)
        before_in, before_inside = self._inner(br, bc)
        oob = ~hit_inside | self.oob_flat[hit_in]
        own = hit_in if self.by_component else before_in
        m = np.where(oob | ~before_inside, self.void_wall, self.wall_mat_flat[own]).astype(np.int64)
        framed = self.frame_flat[hit_in] & ~oob
        pal = self.wall_pal[m]  # (W, 16, 3)
        dark = self.dark_flat[before_in] & before_inside & ~oob
        shade = (0.78 + 0.22 * ny * ny).astype(np.float32)
        shade *= np.where(dark, self.dim * headlight(dist), 1.0).astype(np.float32)
        f = np.where(dark | oob, 1.0, self._fog(dist)).astype(np.float32)
        # Corners and jambs: a dark line where the surface turns or jumps between columns.
        edge = np.zeros(self.w, dtype=bool)
        jump = np.abs(np.diff(z)) > 0.04 * np.minimum(z[1:], z[:-1]) + 0.02
        turn = (nx[1:] * nx[:-1] + ny[1:] * ny[:-1]) < 0.82
        e = jump | turn
        edge[1:] |= e
        edge[:-1] |= e & (z[:-1] < z[1:])  # draw the nearer side's line
        gain = shade * f * np.where(edge & ~oob, 0.55, 1.0).astype(np.float32)
        colours = pal * gain[:, None, None] + (FOG_COLOUR[None, :] * (1.0 - f)[:, None])[:, None, :]
        colours = np.where(no_hit[:, None, None], FOG_COLOUR[None, None, :], colours)

        # Each column's strip of wall texture in colour, then one remap: screen row -> texture row.
        # Rows that map above the wall or below the floor fall outside the strip and are left as
        # they are (transparent border), so the remap also draws only where the wall is.
        s_along = (-ny * hx + nx * hy) * (res / mat.WALL_TEXEL_M)
        tx = np.mod(np.floor(s_along).astype(np.int64), mat.WALL_COLS)
        variant = m + np.where(framed, self.n_wall, 0)
        colbase = variant * (mat.WALL_ROWS * mat.WALL_COLS) + tx
        slots = np.take(self.wall_pat_flat, self.strip_off[:, None] + colbase[None, :])  # (rows, W)
        packed = _pack(colours).ravel()  # (W * 16)
        strip = np.take(packed, slots + self.cols16[None, :])
        scale = (z / (self.fy * self.wall_texel)).astype(np.float32)
        np.multiply(self.row_arm, scale[None, :], out=self.map_y)
        self.map_y += np.float32(self.eye / self.wall_texel - 0.5)
        cv2.remap(strip.view(np.uint8).reshape(strip.shape[0], self.w, 4), self.map_x, self.map_y,
                  cv2.INTER_NEAREST, dst=img.view(np.uint8).reshape(self.h, self.w, 4),
                  borderMode=cv2.BORDER_TRANSPARENT)
        return np.where(no_hit, np.inf, dist)

    def _furniture(self, img: np.ndarray, x: float, y: float, yaw: float, wall_d: np.ndarray) -> None:
        dx, dy = self.b_cx - x, self.b_cy - y
        dc = np.hypot(dx, dy)
        ang = np.abs(np.mod(np.arctan2(dy, dx) - yaw + math.pi, 2 * math.pi) - math.pi)
        reach = float(np.max(np.where(np.isfinite(wall_d), wall_d, self.range_m)))
        spread = np.arcsin(np.clip(self.b_r / np.maximum(dc, 1e-6), 0.0, 1.0))
        keep = (dc - self.b_r < reach) & ((dc <= self.b_r + 0.05) | (ang <= self.hfov / 2 + spread + 0.02))
        ids = np.flatnonzero(keep)
        if ids.size == 0:
            return
        angles = yaw + self.rel
        ca = np.cos(angles)[:, None]
        sa = np.sin(angles)[:, None]
        with np.errstate(divide="ignore", invalid="ignore"):
            ica = 1.0 / np.where(np.abs(ca) < 1e-9, 1e-9, ca)
            isa = 1.0 / np.where(np.abs(sa) < 1e-9, 1e-9, sa)
            tx0 = (self.bx0[ids] - x)[None, :] * ica
            tx1 = (self.bx1[ids] - x)[None, :] * ica
            ty0 = (self.by0[ids] - y)[None, :] * isa
            ty1 = (self.by1[ids] - y)[None, :] * isa
        tminx, tmaxx = np.minimum(tx0, tx1), np.maximum(tx0, tx1)
        tminy, tmaxy = np.minimum(ty0, ty1), np.maximum(ty0, ty1)
        tin = np.maximum(tminx, tminy)
        tout = np.minimum(tmaxx, tmaxy)
        near = 0.03
        hit = (tout > np.maximum(tin, near)) & (tin < wall_d[:, None])
        key = np.where(hit, tin, np.inf)
        n = ids.size
        layers = min(MAX_LAYERS, n)
        if n > layers:
            order = np.argpartition(key, layers - 1, axis=1)[:, :layers]
            order = np.take_along_axis(order, np.argsort(np.take_along_axis(key, order, axis=1), axis=1), axis=1)
        else:
            order = np.argsort(key, axis=1)
        u, layer = np.nonzero(np.isfinite(np.take_along_axis(key, order, axis=1)))
        if u.size == 0:
            return
        j = order[u, layer]
        b = ids[j]
        raw_in = tin[u, j]
        inside = raw_in < near  # under a lintel: no front face
        t_in = np.maximum(raw_in, near)
        cosr = self.cos_rel[u]
        zin = np.maximum(t_in * cosr, 1e-3)
        zout = np.maximum(tout[u, j] * cosr, 1e-3)
        z0, z1 = self.bz0[b], self.bz1[b]
        cy, fy, eye = self.cy, self.fy, self.eye
        ftop = cy - fy * (z1 - eye) / zin
        fbot = cy - fy * (z0 - eye) / zin
        seen_top = z1 < eye
        seen_bottom = z0 > eye
        cap_top = np.where(seen_top, cy - fy * (z1 - eye) / zout, fbot)
        cap_bot = np.where(seen_top, ftop, np.where(seen_bottom, cy - fy * (z0 - eye) / zout, fbot))
        ftop = np.where(inside, -1.0, ftop)
        fbot = np.where(inside, -1.0, fbot)
        # colours: the entered face shaded by its direction, fogged; edges and patterns darker
        xface = tminx[u, j] >= tminy[u, j]
        shade = np.where(xface, 0.8, 1.0)
        f = np.where(self.b_dark[b], 1.0, np.exp(-t_in / self.fog_m))
        lamp = np.where(self.b_dark[b], headlight(t_in), 1.0)
        shade = shade * lamp
        ang = angles[u]
        along = np.where(xface, y + t_in * np.sin(ang) - self.by0[b], x + t_in * np.cos(ang) - self.bx0[b])
        length = np.where(xface, self.by1[b] - self.by0[b], self.bx1[b] - self.bx0[b])
        px_m = zin / self.fx  # metres per pixel at the face
        edge = (along < 1.3 * px_m) | (length - along < 1.3 * px_m)
        pat = self.b_pattern[b]
        side_col = self._face_pattern(self.b_side[b].astype(np.float64), pat, along, length, px_m)
        side_col *= self.b_scale[b][:, None]
        gain = shade * f * np.where(edge & ~inside, 0.62, 1.0)
        fog_add = FOG_COLOUR[None, :] * (1.0 - f)[:, None]
        front32 = _pack(side_col * gain[:, None] + fog_add)
        line32 = _pack(side_col * (gain * 0.6)[:, None] + fog_add)
        cap32 = _pack(self.b_top[b] * (f * lamp * np.where(seen_top, 1.04, 0.7))[:, None] + fog_add)
        line_bot = np.minimum(ftop + 1.5, fbot)
        starts = np.concatenate([cap_top, ftop, line_bot])
        ends = np.concatenate([cap_bot, line_bot, fbot])
        colours = np.concatenate([cap32, line32, front32])
        cols3 = np.concatenate([u, u, u])
        layer3 = np.concatenate([layer, layer, layer])
        shelves = ~inside & ((pat == mat.PATTERNS.index("books")) | (pat == mat.PATTERNS.index("boxes")))
        flat = img.reshape(-1)
        for k in range(layers - 1, -1, -1):  # far to near: nearer boxes paint over farther ones
            sel = layer3 == k
            _spans(flat, cols3[sel], starts[sel], ends[sel], colours[sel], self.h, self.w)
            sk = shelves & (layer == k)
            if sk.any():
                rows = [cy - fy * (hgt - eye) / zin[sk] for hgt in SHELF_HEIGHTS_M]
                ok = [(hgt > z0[sk]) & (hgt < z1[sk]) for hgt in SHELF_HEIGHTS_M]
                a = np.concatenate([r - 1.0 for r in rows])
                keep = np.concatenate(ok)
                _spans(flat, np.tile(u[sk], len(rows))[keep], a[keep], a[keep] + 2.0,
                       np.tile(line32[sk], len(rows))[keep], self.h, self.w)

    @staticmethod
    def _face_pattern(col: np.ndarray, pat: np.ndarray, along: np.ndarray, length: np.ndarray,
                      px_m: np.ndarray) -> np.ndarray:
        """Per-column colour of a box's front face: door seams, book spines, boxes, rack fronts."""
        out = col.copy()
        seams = pat == mat.PATTERNS.index("seams")
        racks = pat == mat.PATTERNS.index("racks")
        if seams.any() or racks.any():
            period = np.where(racks, 0.6, np.where(length > 0.9, 0.5, length / 2 + 1e-6))
            w = np.maximum(0.012, 0.8 * px_m)
            ph = np.mod(along, period)
            seam = (seams | racks) & (np.minimum(ph, period - ph) < w) & (along > w) & (length - along > w)
            out[seam] *= 0.55
            led = racks & (np.mod(along, 0.12) < 0.03)
            out[led] = out[led] * 0.5 + np.array([40.0, 160.0, 60.0]) * 0.5
        books = pat == mat.PATTERNS.index("books")
        if books.any():
            k = (np.floor(along[books] / 0.035).astype(np.int64) * 2654435761) % 2**32
            out[books] = mat.BOOK_COLOURS[(k >> 7) % len(mat.BOOK_COLOURS)] * 0.8 + out[books] * 0.2
        boxes = pat == mat.PATTERNS.index("boxes")
        if boxes.any():
            k = (np.floor(along[boxes] / 0.3).astype(np.int64) * 2654435761) % 2**32
            out[boxes] = mat.BOX_COLOURS[(k >> 9) % len(mat.BOX_COLOURS)]
        screen = pat == mat.PATTERNS.index("screen")
        if screen.any():
            rim = screen & ((along < 0.03) | (length - along < 0.03))
            out[rim] = out[rim] * 0.6 + 60
        return out
