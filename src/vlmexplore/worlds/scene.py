"""What the occupied cells of a map are, for the camera: clutter, walls, doors, corridors and rooms.

A SLAM map (map_server) or a HouseExpo plan says only which cells are occupied. The camera needs
more to draw a building a model can read, and this module guesses it from size and shape alone
(deterministic, a few connected-component passes):

- :func:`classify_occupied`: each 8-connected component of WALL cells is *clutter* when its area
  is at most ``clutter_max_area_m2`` (chair and table legs, scan specks: a few cells each) and no
  side of its bounding box is longer than ``CLUTTER_MAX_LENGTH_M``, and a *wall* otherwise (walls,
  pillars, shelving, a thin line of any length). Clutter becomes one low box per blob
  (``clutter_height_m``, a table's height); walls keep the full height, one component id each.
- :func:`find_doors`: openings of door width (``door_min_width_m`` .. ``door_max_width_m``) across
  a wall: a row (or column) of free cells between two wall components, as thick as a wall
  (at most ``DOOR_MAX_DEPTH_M``), opening into free space on both faces that is wider than it
  (``DOOR_WIDER_M``), with walls (not posts)
  at both ends, and the way between its faces: closed, they are apart within ``DOOR_AROUND_M``. Each is an (x0, y0, x1, y1) rectangle like ``World.doors`` of a generated building.
- :func:`space_kinds`: each free region is a corridor (long and narrow) or a room; a map whose
  largest region is a hall (``HALL_AREA_M2``) is a warehouse-like building (concrete), else a
  dwelling (wood floors, painted walls). One set of building materials per map, by shape.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from scipy import ndimage

from vlmexplore.worlds.world import FREE, WALL, Box, World

CLUTTER_MAX_LENGTH_M = 0.25  # a longer blob, however thin, is a piece of wall
DOOR_MAX_DEPTH_M = 0.45  # an opening this deep or less is through a wall, deeper is a passage
DOOR_JAMB_MIN_M = 0.6  # the wall at each side of a door is at least this long (not a post)
DOOR_SIDE_OPEN = 0.7  # share of free cells just beyond each face of the opening
DOOR_WIDER_M = 0.5  # each face opens into a space at least this much wider than the opening
DOOR_AROUND_M = 1.0  # closed, an opening parts its two faces within this distance of it
CORRIDOR_MAX_WIDTH_M = 2.4  # a region this narrow ...
CORRIDOR_MIN_ASPECT = 3.0  # ... and this many times as long as wide is a corridor
HALL_AREA_M2 = 150.0  # a map whose largest region is this large is a hall (warehouse, depot)
ROOM_KIND = {"hall": "storage", "dwelling": "living"}  # the room type of a map's rooms, by its building


@dataclass(frozen=True)
class Occupied:
    """The occupied cells of a map, split for the camera."""

    clutter: np.ndarray  # bool (H, W): WALL cells drawn as low objects
    boxes: tuple[Box, ...]  # one low box per clutter blob (its bounding box)
    wall_ids: np.ndarray  # int32 (H, W): the component of each wall cell (1..n), 0 elsewhere
    n_walls: int


def classify_occupied(world: World, clutter_max_area_m2: float, clutter_height_m: float) -> Occupied:
    """Split the WALL cells into clutter (small blobs) and walls (everything larger)."""
    occ = (world.cells == WALL).astype(np.uint8)
    n, lab, stats, _ = cv2.connectedComponentsWithStats(occ, connectivity=8)
    area_m2 = stats[:, cv2.CC_STAT_AREA] * world.resolution**2
    small = np.zeros(n, dtype=bool)
    longest_m = np.maximum(stats[:, cv2.CC_STAT_WIDTH], stats[:, cv2.CC_STAT_HEIGHT]) * world.resolution
    small[1:] = (area_m2[1:] <= clutter_max_area_m2) & (longest_m[1:] <= CLUTTER_MAX_LENGTH_M)
    clutter = small[lab]
    boxes = []
    res, ox, oy = world.resolution, world.origin[0], world.origin[1]
    for k in np.flatnonzero(small).tolist():
        c, r, w, h = (int(v) for v in stats[k, :4])
        boxes.append(Box("clutter", ox + c * res, oy + r * res, ox + (c + w) * res, oy + (r + h) * res,
                         0.0, clutter_height_m))
    walls = (occ > 0) & ~clutter
    n_walls, wall_ids = cv2.connectedComponents(walls.astype(np.uint8), connectivity=8)
    return Occupied(clutter, tuple(boxes), wall_ids.astype(np.int32), int(n_walls) - 1)


def _gaps_along_rows(walls: np.ndarray, free: np.ndarray, lo: int, hi: int) -> tuple[np.ndarray, np.ndarray]:
    """bool mask of the free cells in a row run of ``lo``..``hi`` free cells between two wall cells
    (not out of bounds), and the length of the run of free cells through each cell."""
    h, w = walls.shape
    blocker = ~free
    code = np.arange(w, dtype=np.int32)[None, :] * 2 + walls.astype(np.int32)  # column * 2 + is a wall
    last = np.maximum.accumulate(np.where(blocker, code, -2), axis=1)  # the last blocker at or left of each cell
    nxt = np.minimum.accumulate(np.where(blocker, code, 2 * w)[:, ::-1], axis=1)[:, ::-1]  # the next one
    gap = (nxt >> 1) - (last >> 1) - 1
    ok = free & (last >= 0) & (nxt < 2 * w) & ((last & nxt & 1) == 1) & (gap >= lo) & (gap <= hi)
    return ok, np.where(free, gap, 0)


def _doors_along_rows(walls: np.ndarray, wall_ids: np.ndarray, free: np.ndarray, res: float, min_w: float,
                      max_w: float) -> list[tuple[int, int, int, int]]:
    """(row0, row1, col0, col1), end exclusive, of each door opening crossed along the rows (a
    wall that runs along the rows)."""
    lo = max(1, int(math.ceil(min_w / res - 1e-6)))
    hi = int(math.floor(max_w / res + 1e-6))
    if hi < lo:
        return []
    cand, run = _gaps_along_rows(walls, free, lo, hi)
    n, lab, stats, _ = cv2.connectedComponentsWithStats(cand.astype(np.uint8), connectivity=4)
    h, w = walls.shape
    depth_max = max(1, int(round(DOOR_MAX_DEPTH_M / res)))
    jamb = DOOR_JAMB_MIN_M / res
    pad = max(3, int(round(DOOR_AROUND_M / res)))
    wider = max(2, int(round(DOOR_WIDER_M / res)))
    solid = cv2.dilate((~free).astype(np.uint8), np.ones((3, 3), np.uint8)) > 0  # pinholes in walls closed
    ys, xs, hs, ws = stats[:, cv2.CC_STAT_TOP], stats[:, cv2.CC_STAT_LEFT], stats[:, cv2.CC_STAT_HEIGHT], stats[:, cv2.CC_STAT_WIDTH]
    ext = {int(k): ext for k, ext in enumerate(ndimage.find_objects(wall_ids), 1) if ext is not None}
    out = []
    for k in range(1, n):
        r0, c0, hh, ww = int(ys[k]), int(xs[k]), int(hs[k]), int(ws[k])
        r1, c1 = r0 + hh, c0 + ww
        if hh > depth_max or ww > hi + 1 or ww < lo:
            continue
        # it opens into free space on both faces (not into another wall of a double line), wider
        # than itself (not a stretch of a corridor about a door wide)
        if r0 < 1 or r1 >= h or min(free[r0 - 1, c0:c1].mean(), free[r1, c0:c1].mean()) < DOOR_SIDE_OPEN:
            continue
        if min(run[r0 - 1, c0:c1].max(), run[r1, c0:c1].max()) < ww + wider:
            continue
        # walls, not posts, at both ends
        ends = []
        for c in (c0 - 1, c1):
            ids = wall_ids[r0:r1, max(0, min(w - 1, c))]
            ids = ids[ids > 0]
            ends.append(int(np.bincount(ids).argmax()) if ids.size else 0)
        if not all(e in ext for e in ends) or any(max(sl.stop - sl.start for sl in ext[e]) < jamb for e in ends):
            continue
        # and it is the way between its two faces: closed, they are apart nearby
        wr0, wr1, wc0, wc1 = max(0, r0 - pad), min(h, r1 + pad), max(0, c0 - pad), min(w, c1 + pad)
        closed = ~solid[wr0:wr1, wc0:wc1]
        closed[r0 - wr0 : r1 - wr0, c0 - wc0 : c1 - wc0] = False
        _, parts = cv2.connectedComponents(closed.astype(np.uint8), connectivity=4)
        a = parts[r0 - 1 - wr0, c0 - wc0 : c1 - wc0]
        b = parts[r1 - wr0, c0 - wc0 : c1 - wc0]
        if np.intersect1d(a[a > 0], b[b > 0]).size:
            continue
        out.append((r0, r1, c0, c1))
    return out


def find_doors(world: World, walls: np.ndarray, wall_ids: np.ndarray, min_width_m: float,
               max_width_m: float) -> tuple[tuple[float, float, float, float], ...]:
    """Door openings of the map, as (x0, y0, x1, y1) rectangles through the wall (see the module).
    ``walls``: the occupied cells that are walls; the others (clutter: a speck in a doorway) count
    as free here."""
    free = (world.cells == FREE) | ((world.cells == WALL) & ~walls)
    res, ox, oy = world.resolution, world.origin[0], world.origin[1]
    rects = []
    for r0, r1, c0, c1 in _doors_along_rows(walls, wall_ids, free, res, min_width_m, max_width_m):
        rects.append((c0, r0, c1, r1))
    for c0, c1, r0, r1 in _doors_along_rows(walls.T, wall_ids.T, free.T, res, min_width_m, max_width_m):
        rects.append((c0, r0, c1, r1))
    return tuple((ox + c0 * res, oy + r0 * res, ox + c1 * res, oy + r1 * res) for c0, r0, c1, r1 in sorted(rects))


def space_kinds(regions: np.ndarray, res: float) -> tuple[str, dict[int, str]]:
    """The building ("hall" or "dwelling") and a room type per region id (``regions``: a region id
    per free cell, 0 elsewhere): "corridor" where the region is long and narrow, else the
    building's room type (:data:`ROOM_KIND`)."""
    ids = np.unique(regions[regions > 0])
    if ids.size == 0:
        return "dwelling", {}
    flat = regions.ravel()
    area = np.bincount(flat, minlength=int(ids.max()) + 1)[ids] * res * res
    dist = cv2.distanceTransform((regions > 0).astype(np.uint8), cv2.DIST_L2, 5).ravel() * res
    deepest = np.zeros(int(ids.max()) + 1, dtype=np.float32)
    np.maximum.at(deepest, flat, dist)
    width = 2.0 * deepest[ids]  # twice its deepest clearance
    building = "hall" if float(area.max()) >= HALL_AREA_M2 else "dwelling"
    room = ROOM_KIND[building]
    out = {}
    for i, a, wd in zip(ids.tolist(), area.tolist(), width.tolist(), strict=True):
        long = wd > 0 and a / (wd * wd) >= CORRIDOR_MIN_ASPECT
        out[int(i)] = "corridor" if wd <= CORRIDOR_MAX_WIDTH_M and long else room
    return building, out
