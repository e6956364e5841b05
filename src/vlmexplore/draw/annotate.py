"""The annotated occupancy map: the paper's Figure 3, drawn with OpenCV.

What it shows (colours in RGB):

- the map in grey: unknown 127, occupied 0, free 255;
- every frontier contour point in yellow;
- each candidate frontier's number at its goal point, magenta with a black outline, large enough
  to read at the size sent (digits at least ~14 px tall whatever the map's size);
- the trajectory so far as a blue polyline, the 360-degree scan points as green dots;
- the robot as a red dot with an orange 0.5 m heading arrow;
- optionally the decision points (cyan rings), the blacklisted points (dark red crosses) and the
  current goal (a magenta ring);
- a footer with a scale bar, ticks every 0.5 m, labelled in metres.

Orientation. The grid's row 0 is the lowest y (nav_msgs). The paper's code flips the image
horizontally, which mirrors the map (its pictures are a mirror image of the building). We follow
DESIGN.md instead: the image is flipped vertically so that +x points right and +y points up on the
page, a true top-down view in the world frame (yaw 0 points right, CCW is CCW on the page).

Size. The cropped map is scaled so that its longest side fills ``max_px`` (up or down); every
mark is then drawn at that final resolution, so the text stays legible whatever the map's size.
With ``max_px=None`` the map is scaled up by an integer factor to at least 600 px and never down.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from vlmexplore.core.grid import OccupancyGrid
from vlmexplore.core.ports import Frontier, Pose

# RGB colours.
YELLOW = (255, 220, 0)
MAGENTA = (255, 0, 255)
BLACK = (0, 0, 0)
BLUE = (0, 0, 255)
GREEN = (0, 180, 0)
RED = (230, 0, 0)
ORANGE = (255, 140, 0)
CYAN = (0, 170, 200)
DARK_RED = (140, 0, 0)
WHITE = (255, 255, 255)

GREY_UNKNOWN = 127
GREY_OCCUPIED = 0
GREY_FREE = 255

MARGIN_CELLS = 10  # the paper's 10 px crop margin, at the map's own resolution
FOOTER_PX = 44
MIN_UNCAPPED_PX = 600
FONT = cv2.FONT_HERSHEY_SIMPLEX
LABEL_HEIGHT_PX = 20  # digit height of the frontier numbers (>= 14 px asked)
HEADING_ARROW_M = 0.5
SCALE_TICK_M = 0.5


@dataclass(frozen=True)
class PixelFrame:
    """World (x, y) -> pixel (u, v) of an annotated map (v grows downward, +y is up)."""

    origin_x: float
    origin_y: float
    resolution: float
    grid_height: int
    col0: int  # first column of the crop
    row0: int  # first row of the crop in the flipped image
    scale: float  # pixels per cell
    width: int  # map area, without the footer
    height: int

    def to_px(self, x: float, y: float) -> tuple[int, int]:
        col = (x - self.origin_x) / self.resolution
        row_flipped = self.grid_height - (y - self.origin_y) / self.resolution
        return int(round((col - self.col0) * self.scale)), int(round((row_flipped - self.row0) * self.scale))

    def many_to_px(self, xy: np.ndarray) -> np.ndarray:
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        u = ((xy[:, 0] - self.origin_x) / self.resolution - self.col0) * self.scale
        v = (self.grid_height - (xy[:, 1] - self.origin_y) / self.resolution - self.row0) * self.scale
        return np.round(np.stack([u, v], axis=1)).astype(np.int32)

    @property
    def px_per_m(self) -> float:
        return self.scale / self.resolution


def grey_map(grid: OccupancyGrid) -> np.ndarray:
    """The grid as a grey uint8 image, flipped so that +y is up (row 0 of the image = highest y)."""
    img = np.full(grid.data.shape, GREY_UNKNOWN, dtype=np.uint8)
    img[grid.data == 0] = GREY_FREE
    img[grid.data >= 50] = GREY_OCCUPIED  # 100 (and any "likely occupied" value)
    return np.ascontiguousarray(np.flipud(img))


def _crop_box(grid: OccupancyGrid, extra_xy: np.ndarray, crop: bool) -> tuple[int, int, int, int]:
    """(row0, row1, col0, col1) in the flipped image, end-exclusive."""
    h, w = grid.height, grid.width
    if not crop:
        return 0, h, 0, w
    known = np.flipud(grid.data != -1)
    rows = np.flatnonzero(known.any(axis=1))
    cols = np.flatnonzero(known.any(axis=0))
    if rows.size:
        r0, r1, c0, c1 = int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1
    else:
        r0, r1, c0, c1 = h, 0, w, 0
    if extra_xy.size:  # the robot, its path and the goals stay in the picture
        ccol = (extra_xy[:, 0] - grid.origin[0]) / grid.resolution
        crow = h - (extra_xy[:, 1] - grid.origin[1]) / grid.resolution
        c0 = min(c0, int(math.floor(ccol.min())))
        c1 = max(c1, int(math.ceil(ccol.max())) + 1)
        r0 = min(r0, int(math.floor(crow.min())))
        r1 = max(r1, int(math.ceil(crow.max())) + 1)
    if r1 <= r0 or c1 <= c0:
        return 0, h, 0, w
    r0, c0 = max(0, r0 - MARGIN_CELLS), max(0, c0 - MARGIN_CELLS)
    r1, c1 = min(h, r1 + MARGIN_CELLS), min(w, c1 + MARGIN_CELLS)
    if r1 <= r0 or c1 <= c0:
        return 0, h, 0, w
    return r0, r1, c0, c1


def _font_scale_for_height(height_px: int, thickness: int) -> float:
    (_, h0), _ = cv2.getTextSize("0123456789", FONT, 1.0, thickness)
    return float(height_px) / max(1, h0)


def _label_size(text: str, height_px: int) -> tuple[int, int, float, int]:
    thick = max(2, round(height_px / 7))
    scale = _font_scale_for_height(height_px, thick)
    (tw, th), _ = cv2.getTextSize(text, FONT, scale, thick)
    return tw + 4, th + 4, scale, thick  # with the outline


def _place_label(center: tuple[int, int], size: tuple[int, int], bounds: tuple[int, int],
                 placed: list[tuple[int, int, int, int]]) -> tuple[int, int]:
    """A centre near ``center`` whose box stays inside ``bounds`` and off the labels already placed."""
    w, h = size
    bw, bh = bounds

    def clamp(c: tuple[float, float]) -> tuple[int, int]:
        return (int(min(max(c[0], w / 2 + 1), bw - w / 2 - 1)), int(min(max(c[1], h / 2 + 1), bh - h / 2 - 1)))

    def free(c: tuple[int, int]) -> bool:
        x0, y0 = c[0] - w / 2, c[1] - h / 2
        return all(x0 + w <= a or a + aw <= x0 or y0 + h <= b or b + ah <= y0 for a, b, aw, ah in placed)

    candidates = [clamp(center)]
    for ring in range(1, 4):
        dx, dy = 1.1 * w * ring, 1.1 * h * ring
        for ox, oy in ((0, -dy), (0, dy), (dx, 0), (-dx, 0), (dx, -dy), (-dx, -dy), (dx, dy), (-dx, dy)):
            candidates.append(clamp((center[0] + ox, center[1] + oy)))
    best = next((c for c in candidates if free(c)), candidates[0])
    placed.append((int(best[0] - w / 2), int(best[1] - h / 2), w, h))
    return best


def _put_outlined(img: np.ndarray, text: str, center: tuple[int, int], height_px: int,
                  colour: tuple[int, int, int], outline: tuple[int, int, int] = BLACK) -> None:
    _, _, scale, thick = _label_size(text, height_px)
    (tw, th), _ = cv2.getTextSize(text, FONT, scale, thick)
    org = (int(center[0] - tw / 2), int(center[1] + th / 2))
    cv2.putText(img, text, org, FONT, scale, outline, thick + 4, cv2.LINE_AA)
    cv2.putText(img, text, org, FONT, scale, colour, thick, cv2.LINE_AA)


def _nice_bar_length(map_width_m: float) -> float:
    """A bar of about a third of the map's width, a multiple of 0.5 m, at least 1 m."""
    target = max(1.0, map_width_m / 3.0)
    for step in (0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0):
        if target / step <= 8:
            return max(1.0, round(target / step) * step)
    return round(target / 50.0) * 50.0


def _fmt_m(v: float) -> str:
    return f"{v:g}"


def _draw_footer(footer: np.ndarray, px_per_m: float) -> None:
    width = footer.shape[1]
    usable_m = (width - 40) / px_per_m
    bar_m = min(_nice_bar_length(width / px_per_m), max(SCALE_TICK_M, math.floor(usable_m / SCALE_TICK_M) * SCALE_TICK_M))
    x0, y0 = 16, 14
    x1 = x0 + int(round(bar_m * px_per_m))
    cv2.line(footer, (x0, y0), (x1, y0), RED, 2)
    n_ticks = int(round(bar_m / SCALE_TICK_M))
    tick_px = SCALE_TICK_M * px_per_m
    label_scale = 0.42
    (lw, _), _ = cv2.getTextSize(_fmt_m(bar_m) + " m", FONT, label_scale, 1)
    every = 1
    while every * tick_px < lw * 0.8 + 6 and every < n_ticks:
        every *= 2
    for k in range(n_ticks + 1):
        x = x0 + int(round(k * tick_px))
        major = k % every == 0 or k == n_ticks
        cv2.line(footer, (x, y0 - (6 if major else 3)), (x, y0 + (6 if major else 3)), RED, 1 if not major else 2)
        if major:
            text = _fmt_m(k * SCALE_TICK_M) + (" m" if k == n_ticks else "")
            (tw, th), _ = cv2.getTextSize(text, FONT, label_scale, 1)
            tx = min(max(0, x - tw // 2), width - tw - 1)
            cv2.putText(footer, text, (tx, y0 + 10 + th), FONT, label_scale, BLACK, 1, cv2.LINE_AA)


def annotate_map_frame(
    grid: OccupancyGrid,
    pose: Pose,
    trajectory: np.ndarray | Sequence[tuple[float, float]] = (),
    scan_points: Sequence[tuple[float, float]] = (),
    frontiers: Sequence[Frontier] = (),
    decision_points: Sequence[tuple[float, float]] = (),
    blacklist: Sequence[tuple[float, float]] = (),
    goal: tuple[float, float] | None = None,
    max_px: int | None = 768,
    crop: bool = True,
    frontier_points: np.ndarray | None = None,
) -> tuple[np.ndarray, PixelFrame]:
    """:func:`annotate_map`, also returning the world-to-pixel frame (for tests and overlays)."""
    traj = np.asarray(trajectory, dtype=float).reshape(-1, 2)
    extra = [traj, np.array([[pose.x, pose.y]])]
    if frontiers:
        extra.append(np.array([f.goal for f in frontiers], dtype=float))
    extra_xy = np.concatenate(extra, axis=0)
    extra_xy = extra_xy[np.isfinite(extra_xy).all(axis=1)]
    r0, r1, c0, c1 = _crop_box(grid, extra_xy, crop)
    base = grey_map(grid)
    # Marks may lie outside the grid (a robot off the map): pad with unknown.
    pad_top, pad_left = max(0, -r0), max(0, -c0)
    pad_bottom, pad_right = max(0, r1 - grid.height), max(0, c1 - grid.width)
    if pad_top or pad_left or pad_bottom or pad_right:
        base = cv2.copyMakeBorder(base, pad_top, pad_bottom, pad_left, pad_right, cv2.BORDER_CONSTANT,
                                  value=GREY_UNKNOWN)
    sub = base[r0 + pad_top:r1 + pad_top, c0 + pad_left:c1 + pad_left]
    h, w = sub.shape
    longest = max(h, w)
    if max_px is None:
        scale = float(max(1, math.ceil(MIN_UNCAPPED_PX / longest)))
    else:
        limit = max(64, int(max_px))
        scale = min(limit / w, (limit - FOOTER_PX) / h)
    out_w, out_h = max(1, int(round(w * scale))), max(1, int(round(h * scale)))
    interp = cv2.INTER_NEAREST if scale >= 1 else cv2.INTER_AREA
    grey = cv2.resize(sub, (out_w, out_h), interpolation=interp)
    img = np.ascontiguousarray(np.repeat(grey[:, :, None], 3, axis=2))
    frame = PixelFrame(grid.origin[0], grid.origin[1], grid.resolution, grid.height, c0, r0,
                       float(scale), out_w, out_h)
    ppm = frame.px_per_m
    dot = max(2, int(round(0.04 * ppm)))  # ~one 0.05 m cell, never below 2 px

    # Frontier contour points (yellow): every frontier cell given, plus each candidate's contour.
    pts_list = []
    if frontier_points is not None and np.size(frontier_points):
        pts_list.append(np.asarray(frontier_points, dtype=float).reshape(-1, 2))
    pts_list.extend(np.asarray(f.points, dtype=float).reshape(-1, 2) for f in frontiers if np.size(f.points))
    if pts_list:
        half = max(1, int(math.ceil(scale / 2)))
        for u, v in frame.many_to_px(np.concatenate(pts_list, axis=0)):
            cv2.rectangle(img, (int(u) - half, int(v) - half), (int(u) + half - 1, int(v) + half - 1), YELLOW, -1)

    # Trajectory (blue polyline).
    if len(traj) >= 2:
        cv2.polylines(img, [frame.many_to_px(traj).reshape(-1, 1, 2)], False, BLUE, 2, cv2.LINE_AA)

    # Scan points (green), decision points (cyan rings), blacklist (dark red crosses).
    for x, y in scan_points:
        cv2.circle(img, frame.to_px(x, y), dot + 2, GREEN, -1, cv2.LINE_AA)
    for x, y in decision_points:
        cv2.circle(img, frame.to_px(x, y), dot + 6, CYAN, 2, cv2.LINE_AA)
    for x, y in blacklist:
        u, v = frame.to_px(x, y)
        k = dot + 3
        cv2.line(img, (u - k, v - k), (u + k, v + k), DARK_RED, 2, cv2.LINE_AA)
        cv2.line(img, (u - k, v + k), (u + k, v - k), DARK_RED, 2, cv2.LINE_AA)
    if goal is not None:
        cv2.circle(img, frame.to_px(goal[0], goal[1]), dot + 9, MAGENTA, 2, cv2.LINE_AA)

    # Robot: red dot, orange 0.5 m heading arrow (longer on big maps, so that it shows past the dot).
    ru, rv = frame.to_px(pose.x, pose.y)
    arrow_px = max(3.0 * (dot + 4) + 8, HEADING_ARROW_M * ppm)
    tip = (int(round(ru + arrow_px * math.cos(pose.yaw))), int(round(rv - arrow_px * math.sin(pose.yaw))))
    cv2.arrowedLine(img, (ru, rv), tip, ORANGE, 3, cv2.LINE_AA, tipLength=0.3)
    cv2.circle(img, (ru, rv), dot + 4, RED, -1, cv2.LINE_AA)

    # Frontier numbers last, so that nothing covers them.
    # A label pushed off its goal (another label, the image edge) gets a thin leader line.
    placed: list[tuple[int, int, int, int]] = []
    for f in frontiers:
        gu, gv = frame.to_px(f.goal[0], f.goal[1])
        text = str(f.index)
        tw, th, _, _ = _label_size(text, LABEL_HEIGHT_PX)
        cu, cv_ = _place_label((gu, gv), (tw, th), (out_w, out_h), placed)
        if math.hypot(cu - gu, cv_ - gv) > max(tw, th) / 2:  # pushed off its goal: dot + leader line
            cv2.line(img, (gu, gv), (cu, cv_), BLACK, 1, cv2.LINE_AA)
            cv2.circle(img, (gu, gv), 3, MAGENTA, -1, cv2.LINE_AA)
        _put_outlined(img, text, (cu, cv_), LABEL_HEIGHT_PX, MAGENTA)

    footer = np.full((FOOTER_PX, out_w, 3), 255, dtype=np.uint8)
    _draw_footer(footer, ppm)
    return np.ascontiguousarray(np.concatenate([img, footer], axis=0)), frame


def annotate_map(
    grid: OccupancyGrid,
    pose: Pose,
    trajectory: np.ndarray | Sequence[tuple[float, float]] = (),
    scan_points: Sequence[tuple[float, float]] = (),
    frontiers: Sequence[Frontier] = (),
    decision_points: Sequence[tuple[float, float]] = (),
    blacklist: Sequence[tuple[float, float]] = (),
    goal: tuple[float, float] | None = None,
    max_px: int | None = 768,
    crop: bool = True,
    frontier_points: np.ndarray | None = None,
) -> np.ndarray:
    """The annotated map as an RGB uint8 image (H, W, 3), +y up (see the module docstring).

    ``trajectory`` is (N, 2) world xy; ``frontiers`` are the numbered candidates (their contour
    points are drawn in yellow); ``frontier_points`` optionally adds the world xy of every other
    frontier cell (yellow, unnumbered), as the paper draws all contours.
    """
    img, _ = annotate_map_frame(grid, pose, trajectory, scan_points, frontiers, decision_points,
                                blacklist, goal, max_px, crop, frontier_points)
    return img


def encode_png(rgb: np.ndarray) -> bytes:
    """PNG bytes of an RGB uint8 image."""
    ok, buf = cv2.imencode(".png", cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2BGR))
    if not ok:  # pragma: no cover - cv2 only fails on an empty image
        raise ValueError("could not encode image as PNG")
    return bytes(buf.tobytes())


def save_png(path: str, rgb: np.ndarray) -> None:
    """Write an RGB image as a PNG file."""
    with open(path, "wb") as fh:
        fh.write(encode_png(rgb))
