"""Start poses: choosing a safe one, checking one a user gives, and the one an episode uses.

``resolve_start`` is the single rule shared by ``explore`` / ``bench`` (the runner), ``oracle`` and
``ros-sim``: a ``--start`` given by the user (checked), else the world's own start (which
``load_world`` sets: the source's, or one chosen for the seed).
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from vlmexplore.util.text import clip
from vlmexplore.worlds.world import FREE, OUT_OF_BOUNDS, WALL, World, WorldError

DEFAULT_ROBOT_RADIUS_M = 0.18  # the paper's robot
START_MARGIN_M = 0.05  # extra clearance asked of a chosen start beyond the robot radius


def clearance_map(world: World) -> np.ndarray:
    """float32 (height, width): metres from each FREE cell's centre to the nearest non-free cell.

    Cells beyond the grid's edge count as non-free. Non-free cells have clearance 0. The distance is
    measured to the nearest edge of the blocking cell (centre distance minus half a cell).
    """
    free = np.zeros((world.height + 2, world.width + 2), dtype=np.uint8)
    free[1:-1, 1:-1] = world.cells == FREE
    dist = cv2.distanceTransform(free, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)[1:-1, 1:-1]
    out = np.maximum(dist - 0.5, 0.0) * np.float32(world.resolution)
    out[world.cells != FREE] = 0.0
    return out.astype(np.float32)


def point_clearance(world: World, x: float, y: float, search_m: float = 1.0) -> float:
    """Exact distance (m) from world point (x, y) to the nearest non-free cell (or grid edge).

    Returns ``search_m`` when nothing blocked lies within that distance.
    """
    res = world.resolution
    row, col = world.world_to_cell(x, y)
    k = int(math.ceil(search_m / res)) + 1
    r0, r1 = row - k, row + k + 1
    c0, c1 = col - k, col + k + 1
    window = np.ones((r1 - r0, c1 - c0), dtype=bool)  # True = blocked (outside the grid too)
    rr0, rr1 = max(r0, 0), min(r1, world.height)
    cc0, cc1 = max(c0, 0), min(c1, world.width)
    if rr0 < rr1 and cc0 < cc1:
        window[rr0 - r0 : rr1 - r0, cc0 - c0 : cc1 - c0] = world.cells[rr0:rr1, cc0:cc1] != FREE
    rows, cols = np.nonzero(window)
    if rows.size == 0:
        return float(search_m)
    # box distance from the point to each blocked cell [x0, x0 + res) x [y0, y0 + res)
    x0 = world.origin[0] + (cols + c0) * res
    y0 = world.origin[1] + (rows + r0) * res
    dx = np.maximum(np.maximum(x0 - x, x - (x0 + res)), 0.0)
    dy = np.maximum(np.maximum(y0 - y, y - (y0 + res)), 0.0)
    return float(min(np.sqrt(dx * dx + dy * dy).min(), search_m))


def reachable_region(world: World, robot_radius_m: float, margin_m: float = 0.0) -> np.ndarray:
    """Labels (int32) of 8-connected regions of cells whose clearance is >= radius + margin (0 = none)."""
    safe = (clearance_map(world) >= robot_radius_m + margin_m).astype(np.uint8)
    _, labels = cv2.connectedComponents(safe, connectivity=8, ltype=cv2.CV_32S)
    return labels


def _open_yaw(world: World, row: int, col: int) -> float:
    """The multiple of 45 degrees with the longest free run from (row, col); ties go to the first."""
    best, best_len = 0.0, -1.0
    max_steps = max(world.height, world.width)
    for k in range(8):
        ang = k * math.pi / 4
        dr, dc = round(math.sin(ang)), round(math.cos(ang))
        n = 0
        r, c = row, col
        while n < max_steps:
            r += dr
            c += dc
            if not (0 <= r < world.height and 0 <= c < world.width) or world.cells[r, c] != FREE:
                break
            n += 1
        length = n * (math.sqrt(2.0) if dr and dc else 1.0)
        if length > best_len + 1e-9:
            best, best_len = ang, length
    return math.atan2(math.sin(best), math.cos(best))


def choose_start(
    world: World, robot_radius_m: float = DEFAULT_ROBOT_RADIUS_M, seed: int | None = None
) -> tuple[float, float, float]:
    """A start pose (x, y, yaw) on a FREE cell with clearance >= radius + margin.

    The cell lies in the largest connected region of such cells. Without a seed: among the cells of
    good clearance (at least half the region's best, and at least radius + margin), the one nearest
    the region's centroid, facing the most open of eight directions. With a seed: a seeded random
    cell among the same candidates and a random yaw.
    """
    need = robot_radius_m + START_MARGIN_M
    clear = clearance_map(world)
    safe = (clear >= need).astype(np.uint8)
    count, labels, stats, centroids = cv2.connectedComponentsWithStats(safe, connectivity=8, ltype=cv2.CV_32S)
    if count <= 1:
        raise WorldError(
            f"{world.name}: no free cell has a clearance of {need:.2f} m for a robot of radius "
            f"{robot_radius_m:.2f} m"
        )
    areas = stats[1:, cv2.CC_STAT_AREA]
    region = 1 + int(np.argmax(areas))  # first largest on ties
    rows, cols = np.nonzero(labels == region)
    values = clear[rows, cols]
    good = values >= max(need, 0.5 * float(values.max()))
    rows, cols = rows[good], cols[good]
    if seed is None:
        cy, cx = float(rows.mean()), float(cols.mean())
        d2 = (rows - cy) ** 2 + (cols - cx) ** 2
        i = int(np.argmin(d2))  # nonzero() order (row-major) breaks ties
        row, col = int(rows[i]), int(cols[i])
        yaw = _open_yaw(world, row, col)
    else:
        rng = np.random.Generator(np.random.PCG64(seed))
        i = int(rng.integers(0, rows.size))
        row, col = int(rows[i]), int(cols[i])
        yaw = float(rng.uniform(-math.pi, math.pi))
    x, y = world.cell_to_world(row, col)
    return (x, y, yaw)


def _metres(v: float) -> str:
    """A coordinate for a message: two decimals, or three significant digits when it is huge."""
    return f"{v:.2f}" if abs(v) < 1e7 else f"{v:.3g}"


def validate_start(
    world: World, x: float, y: float, yaw: float = 0.0, robot_radius_m: float = DEFAULT_ROBOT_RADIUS_M
) -> tuple[float, float, float]:
    """Check a start pose; return it (yaw normalised to (-pi, pi]) or raise WorldError."""
    if not all(math.isfinite(v) for v in (x, y, yaw)):
        raise WorldError(f"start pose ({x}, {y}, {yaw}) is not a finite number")
    where = f"start pose ({_metres(x)}, {_metres(y)})"
    x0, y0 = world.origin[0], world.origin[1]
    x1, y1 = x0 + world.width * world.resolution, y0 + world.height * world.resolution
    extent = f"x in [{_metres(x0)}, {_metres(x1)}], y in [{_metres(y0)}, {_metres(y1)}]"
    if not (x0 <= x < x1 and y0 <= y < y1):  # before any cell arithmetic, which could overflow
        raise WorldError(f"{where} is outside the map of {world.name}: {extent} m")
    row, col = world.world_to_cell(x, y)
    row, col = min(max(row, 0), world.height - 1), min(max(col, 0), world.width - 1)
    cell = int(world.cells[row, col])
    if cell == WALL:
        raise WorldError(f"{where} is inside a wall")
    if cell == OUT_OF_BOUNDS:
        raise WorldError(
            f"{where} is out of bounds (outside the building in {world.name}; the map spans {extent} m)"
        )
    clearance = point_clearance(world, x, y, search_m=robot_radius_m + 1.0)
    if clearance < robot_radius_m:
        raise WorldError(
            f"{where} is too close to a wall (clearance {clearance:.2f} m < robot radius {robot_radius_m:.2f} m)"
        )
    yaw = math.atan2(math.sin(yaw), math.cos(yaw))
    return (float(x), float(y), float(yaw))


def parse_start(text: str) -> tuple[float, float, float]:
    """``--start X,Y[,YAW]`` (metres, radians; yaw 0 when left out) as three finite floats."""
    parts = [p.strip() for p in text.split(",")]
    if len(parts) not in (2, 3):
        raise WorldError(f"--start expects X,Y or X,Y,YAW (metres, radians), got {clip(text, 60)}")
    try:
        vals = [float(p) for p in parts]
    except ValueError:
        raise WorldError(f"--start expects numbers, got {clip(text, 60)}") from None
    if not all(math.isfinite(v) for v in vals):
        raise WorldError(f"--start expects finite numbers, got {clip(text, 60)}")
    if len(vals) == 2:
        vals.append(0.0)
    return vals[0], vals[1], vals[2]


def resolve_start(
    world: World, start: tuple[float, float, float] | None, robot_radius_m: float = DEFAULT_ROBOT_RADIUS_M
) -> tuple[float, float, float]:
    """The start pose of an episode on ``world``: ``start`` when given, else ``world.start``, else
    one chosen by :func:`choose_start`. A given or stored start is checked with
    :func:`validate_start` for a robot of ``robot_radius_m`` (a :class:`WorldError` says why it
    cannot be used); its yaw is kept as given."""
    if start is None:
        if world.start is None:
            return choose_start(world, robot_radius_m)
        start = world.start
    x, y, yaw = (float(v) for v in start)
    validate_start(world, x, y, yaw, robot_radius_m)
    return (x, y, yaw)
