"""The annotated occupancy map: the paper's Figure 3, drawn with OpenCV.

What it shows (colours in RGB, from :mod:`vlmexplore.draw.colours`):

- the map in grey: unknown 127, occupied 0, free 255;
- every frontier contour (``all_frontiers``: each contour the detector kept, i.e. with more than
  20 points, as Figure 3 and the paper's code draw them) and each candidate's contour, in yellow;
- each candidate frontier's number at its goal point, magenta with a black outline; only the
  candidates are numbered;
- the driven trajectory as a blue polyline, thinned for drawing and never crossing a wall
  (:func:`vlmexplore.draw.path.thin_path`), the 360-degree scan points as green dots;
- the robot as a red dot with an orange 0.5 m heading arrow;
- optionally the decision points (cyan rings), the blacklisted points (dark red crosses) and the
  current goal (a magenta ring); ``map.png`` tells the blacklisted goals apart: reached (small dark
  green rings), not reached (dark red crosses), dropped unvisited (grey crosses);
- a footer with a scale bar, ticks every 0.5 m, labelled in metres.

Orientation (``orientation``). The grid's row 0 is the lowest y (nav_msgs).

- ``"north_up"`` (ours): the image is flipped vertically so that +x points right and +y points up
  on the page, a true top-down view in the world frame.
- ``"code"`` (the paper's code): its ``cv2.flip(img, 1)`` flips an array whose row 0 is the lowest
  y around its vertical axis. Shown with row 0 at the top, that is the north-up picture turned by
  180 degrees (+x left, +y down), not a mirror image: turning left is still counter-clockwise on
  the page. Text and the footer stay upright.

Scale (``scale``).

- ``"fit"`` (ours): the cropped map is scaled so that its longest side fills ``max_px`` (up or
  down, at most 4096 px); every mark is drawn at that final resolution, digits 20 px tall whatever the map's size.
  With ``max_px=None`` the map is scaled up by an integer factor to at least 600 px, never down.
  A number is placed next to its goal where its box covers no wall and no frontier contour (the
  nearest such place in rings around the goal, off the other numbers), with a thin leader line
  to a dot on the goal; only where no such place is near does it cover the fewest such pixels.
- ``"native"`` (the paper's code): one pixel per map cell, thin marks and OpenCV's 0.4 font, each
  number centred on its goal as the code puts it. ``native_scale`` (``vlm.map_native_scale``) > 1
  enlarges the finished picture that many times, pixel for pixel: the same marks, readable digits.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import cv2
import numpy as np

from vlmexplore.core.config import VlmConfig
from vlmexplore.core.frontiers import detect_frontiers
from vlmexplore.core.grid import FREE, OccupancyGrid
from vlmexplore.core.ports import DecisionContext, Frontier, Pose
from vlmexplore.draw import colours as C
from vlmexplore.draw.legend import with_legend
from vlmexplore.draw.path import thin_path

ORIENTATIONS = ("north_up", "code")
SCALES = ("fit", "native")
MARGIN_CELLS = 10  # the paper's 10 px crop margin, at the map's own resolution
MIN_UNCAPPED_PX = 600
MAX_PX = 4096  # the longest side is never drawn larger, whatever max_px asks
FONT = cv2.FONT_HERSHEY_SIMPLEX
LABEL_HEIGHT_PX = 20  # digit height of the frontier numbers at scale "fit" (>= 14 px asked)
HEADING_ARROW_M = 0.5
SCALE_TICK_M = 0.5
PATH_TOLERANCE_CELLS = 0.5  # Douglas-Peucker tolerance of the drawn trajectory (cells)
FOOTER_PX = 44  # footer height at scale "fit"


class HasPoints(Protocol):
    """Anything with the (N, 2) world points of a frontier contour (Frontier, RawFrontier)."""

    @property
    def points(self) -> np.ndarray: ...


@dataclass(frozen=True)
class _Style:
    """Sizes of the marks for one scale mode (pixels)."""

    path_px: int
    label_px: int | None  # digit height; None: the code's fixed font
    font_scale: float
    font_thick: int
    outline_extra: int  # extra thickness of the black outline
    ring_px: int  # line width of rings, crosses
    arrow_px: int
    footer_px: int
    footer_font: float


FIT = _Style(path_px=2, label_px=LABEL_HEIGHT_PX, font_scale=0.0, font_thick=0, outline_extra=4, ring_px=2,
             arrow_px=3, footer_px=FOOTER_PX, footer_font=0.42)
NATIVE = _Style(path_px=1, label_px=None, font_scale=0.4, font_thick=1, outline_extra=2, ring_px=1,
                arrow_px=1, footer_px=30, footer_font=0.35)


@dataclass(frozen=True)
class PixelFrame:
    """World (x, y) -> pixel (u, v) of an annotated map (v grows downward).

    ``rotated`` is the ``"code"`` orientation: the north-up picture turned by 180 degrees."""

    origin_x: float
    origin_y: float
    resolution: float
    grid_height: int
    col0: int  # first column of the crop
    row0: int  # first row of the crop in the north-up image
    scale: float  # pixels per cell
    width: int  # map area, without the footer
    height: int
    rotated: bool = False

    def to_px(self, x: float, y: float) -> tuple[int, int]:
        col = (x - self.origin_x) / self.resolution
        row_flipped = self.grid_height - (y - self.origin_y) / self.resolution
        u = int(math.floor((col - self.col0) * self.scale))
        v = int(math.floor((row_flipped - self.row0) * self.scale))
        return (self.width - 1 - u, self.height - 1 - v) if self.rotated else (u, v)

    def many_to_px(self, xy: np.ndarray) -> np.ndarray:
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        u = ((xy[:, 0] - self.origin_x) / self.resolution - self.col0) * self.scale
        v = (self.grid_height - (xy[:, 1] - self.origin_y) / self.resolution - self.row0) * self.scale
        uv = np.floor(np.stack([u, v], axis=1)).astype(np.int32)  # pixel u covers [u, u + 1)
        if self.rotated:
            uv = np.stack([self.width - 1 - uv[:, 0], self.height - 1 - uv[:, 1]], axis=1).astype(np.int32)
        return uv

    def cell_at(self, u: int, v: int) -> tuple[int, int]:
        """(row, col) of the grid cell whose grey the map area shows at pixel (u, v)."""
        if self.rotated:
            u, v = self.width - 1 - u, self.height - 1 - v
        col = int(math.floor(u / self.scale)) + self.col0
        row_flipped = int(math.floor(v / self.scale)) + self.row0
        return self.grid_height - 1 - row_flipped, col

    def direction(self, yaw: float) -> tuple[float, float]:
        """The unit pixel vector of world heading ``yaw``."""
        du, dv = math.cos(yaw), -math.sin(yaw)
        return (-du, -dv) if self.rotated else (du, dv)

    @property
    def px_per_m(self) -> float:
        return self.scale / self.resolution


def grey_map(grid: OccupancyGrid) -> np.ndarray:
    """The grid as a grey uint8 image, flipped so that +y is up (row 0 of the image = highest y)."""
    img = np.full(grid.data.shape, C.GREY_UNKNOWN, dtype=np.uint8)
    img[grid.data == FREE] = C.GREY_FREE
    img[grid.data >= 50] = C.GREY_OCCUPIED  # 100 (and any "likely occupied" value)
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


def _font(style: _Style) -> tuple[float, int]:
    if style.label_px is None:
        return style.font_scale, style.font_thick
    thick = max(2, round(style.label_px / 7))
    return _font_scale_for_height(style.label_px, thick), thick


def _label_size(text: str, style: _Style) -> tuple[int, int]:
    scale, thick = _font(style)
    (tw, th), _ = cv2.getTextSize(text, FONT, scale, thick)
    pad = style.outline_extra
    return tw + pad, th + pad  # with the outline


def _busy_integral(img: np.ndarray) -> np.ndarray:
    """Summed-area table of the pixels a number must not cover: walls (occupied, black) and
    frontier contours (yellow)."""
    busy = np.all(img == C.OCCUPIED, axis=2) | np.all(img == C.FRONTIER, axis=2)
    return np.asarray(cv2.integral(busy.astype(np.uint8)))


LABEL_RINGS = 6  # rings of places tried around a goal


def _place_label(center: tuple[int, int], size: tuple[int, int], bounds: tuple[int, int],
                 placed: list[tuple[int, int, int, int]], busy: np.ndarray | None = None) -> tuple[int, int]:
    """A centre near ``center`` whose box stays inside ``bounds`` and off the labels already placed;
    with ``busy`` (:func:`_busy_integral`), the nearest place whose box covers none of its pixels
    (else the fewest), the goal itself never (its number would cover its own contour)."""
    w, h = size
    bw, bh = bounds

    def clamp(c: tuple[float, float]) -> tuple[int, int]:
        return (int(min(max(c[0], w / 2 + 1), bw - w / 2 - 1)), int(min(max(c[1], h / 2 + 1), bh - h / 2 - 1)))

    def free(c: tuple[int, int]) -> bool:
        x0, y0 = c[0] - w / 2, c[1] - h / 2
        return all(x0 + w <= a or a + aw <= x0 or y0 + h <= b or b + ah <= y0 for a, b, aw, ah in placed)

    def covered(c: tuple[int, int]) -> int:
        assert busy is not None
        x0, y0 = max(0, int(c[0] - w / 2) - 1), max(0, int(c[1] - h / 2) - 1)
        x1, y1 = min(bw, int(c[0] + w / 2) + 2), min(bh, int(c[1] + h / 2) + 2)
        return int(busy[y1, x1] - busy[y0, x1] - busy[y1, x0] + busy[y0, x0])

    candidates = [] if busy is not None else [clamp(center)]
    rings = LABEL_RINGS if busy is not None else 3
    for ring in range(1, rings + 1):
        dx, dy = 1.1 * w * ring, 1.1 * h * ring
        steps = 8 * ring if busy is not None else 8
        offsets = [(0, -dy), (0, dy), (dx, 0), (-dx, 0), (dx, -dy), (-dx, -dy), (dx, dy), (-dx, dy)]
        if busy is not None:  # every place on the ring's rectangle, nearest first
            offsets = sorted({(round(dx * math.cos(a) * 1.42), round(dy * math.sin(a) * 1.42))
                              for a in np.linspace(0, 2 * math.pi, steps, endpoint=False)},
                             key=lambda o: (math.hypot(o[0], o[1]), o))
            offsets = [(max(-dx, min(dx, ox)), max(-dy, min(dy, oy))) for ox, oy in offsets]
        for ox, oy in offsets:
            candidates.append(clamp((center[0] + ox, center[1] + oy)))
    open_ = [c for c in candidates if free(c)] or candidates
    if busy is None:
        best = open_[0]
    else:
        best = min(open_, key=lambda c: (covered(c) > 0, covered(c), math.hypot(c[0] - center[0], c[1] - center[1])))
    placed.append((int(best[0] - w / 2), int(best[1] - h / 2), w, h))
    return best


def put_outlined(img: np.ndarray, text: str, center: tuple[int, int], colour: tuple[int, int, int],
                 style: _Style = FIT, outline: tuple[int, int, int] = C.LABEL_OUTLINE) -> None:
    """``text`` centred on ``center`` in ``colour`` with a black outline (the frontier numbers)."""
    scale, thick = _font(style)
    (tw, th), _ = cv2.getTextSize(text, FONT, scale, thick)
    org = (int(center[0] - tw / 2), int(center[1] + th / 2))
    cv2.putText(img, text, org, FONT, scale, outline, thick + style.outline_extra, cv2.LINE_AA)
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


def _draw_footer(footer: np.ndarray, px_per_m: float, label_scale: float = 0.42) -> None:
    """A red scale bar with ticks every 0.5 m (every 1, 2, 4 ... m where 0.5 m is under 3 px)."""
    if not (math.isfinite(px_per_m) and px_per_m > 0):
        return
    width, height = footer.shape[1], footer.shape[0]
    tick_m = SCALE_TICK_M
    while tick_m * px_per_m < 3:
        tick_m *= 2
    usable_m = (width - 40) / px_per_m
    bar_m = min(_nice_bar_length(width / px_per_m), max(tick_m, math.floor(usable_m / tick_m) * tick_m))
    bar_m = max(tick_m, round(bar_m / tick_m) * tick_m)
    x0, y0 = 16, max(8, height // 3)
    n_ticks = int(round(bar_m / tick_m))
    tick_px = tick_m * px_per_m
    (lw, _), _ = cv2.getTextSize(_fmt_m(bar_m) + " m", FONT, label_scale, 1)
    every = 1
    while every * tick_px < lw * 0.8 + 6 and every < n_ticks:
        every *= 2
    if n_ticks > every and n_ticks % every:  # end the bar on a labelled tick
        n_ticks -= n_ticks % every
        bar_m = n_ticks * tick_m
    cv2.line(footer, (x0, y0), (x0 + int(round(bar_m * px_per_m)), y0), C.SCALE_BAR, 2)
    big = max(3, height // 7)
    for k in range(n_ticks + 1):
        x = x0 + int(round(k * tick_px))
        major = k % every == 0 or k == n_ticks
        t = big if major else big // 2
        cv2.line(footer, (x, y0 - t), (x, y0 + t), C.SCALE_BAR, 2 if major else 1)
        if major:
            text = _fmt_m(k * tick_m) + (" m" if k == n_ticks else "")
            (tw, th), _ = cv2.getTextSize(text, FONT, label_scale, 1)
            tx = min(max(0, x - tw // 2), width - tw - 1)
            cv2.putText(footer, text, (tx, y0 + big + 4 + th), FONT, label_scale, C.TEXT, 1, cv2.LINE_AA)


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
    all_frontiers: Sequence[HasPoints] = (),
    orientation: str = "north_up",
    scale: str = "fit",
    path_tolerance_cells: float = PATH_TOLERANCE_CELLS,
    native_scale: int = 1,
    reached: Sequence[tuple[float, float]] = (),
    failed: Sequence[tuple[float, float]] = (),
) -> tuple[np.ndarray, PixelFrame]:
    """:func:`annotate_map`, also returning the world-to-pixel frame (for tests and overlays).
    ``reached`` and ``failed`` are blacklisted goals drawn as such (``map.png``)."""
    if orientation not in ORIENTATIONS:
        raise ValueError(f"orientation must be one of {', '.join(ORIENTATIONS)}, got {orientation!r}")
    if scale not in SCALES:
        raise ValueError(f"scale must be one of {', '.join(SCALES)}, got {scale!r}")
    style = NATIVE if scale == "native" else FIT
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
                                  value=C.GREY_UNKNOWN)
    sub = base[r0 + pad_top:r1 + pad_top, c0 + pad_left:c1 + pad_left]
    h, w = sub.shape
    longest = max(h, w)
    if scale == "native":
        px = 1.0
    elif max_px is None:
        px = float(max(1, math.ceil(MIN_UNCAPPED_PX / longest)))
    else:
        limit = min(max(64, int(max_px)), MAX_PX)
        px = min(limit / w, (limit - style.footer_px) / h)
    out_w, out_h = max(1, int(round(w * px))), max(1, int(round(h * px)))
    interp = cv2.INTER_NEAREST if px >= 1 else cv2.INTER_AREA
    grey = cv2.resize(sub, (out_w, out_h), interpolation=interp)
    if orientation == "code":
        grey = grey[::-1, ::-1]
    img = np.ascontiguousarray(np.repeat(grey[:, :, None], 3, axis=2))
    frame = PixelFrame(grid.origin[0], grid.origin[1], grid.resolution, grid.height, c0, r0,
                       float(px), out_w, out_h, rotated=orientation == "code")
    ppm = frame.px_per_m
    native = scale == "native"
    dot = 1 if native else max(2, int(round(0.04 * ppm)))  # ~one 0.05 m cell, never below 2 px

    # Frontier contour points (yellow): every contour detected, plus each candidate's.
    pts_list = [np.asarray(f.points, dtype=float).reshape(-1, 2) for f in all_frontiers if np.size(f.points)]
    pts_list.extend(np.asarray(f.points, dtype=float).reshape(-1, 2) for f in frontiers if np.size(f.points))
    if pts_list:
        half = max(1, int(math.ceil(px / 2)))
        uv = frame.many_to_px(np.concatenate(pts_list, axis=0))
        if half == 1 and px <= 1.0:
            ok = (uv[:, 0] >= 0) & (uv[:, 0] < out_w) & (uv[:, 1] >= 0) & (uv[:, 1] < out_h)
            img[uv[ok, 1], uv[ok, 0]] = C.FRONTIER
        else:
            for u, v in uv:
                cv2.rectangle(img, (int(u) - half, int(v) - half), (int(u) + half - 1, int(v) + half - 1),
                              C.FRONTIER, -1)

    # The driven trajectory (blue polyline), thinned, never over a wall.
    if len(traj) >= 2:
        pieces = thin_path(traj, grid, path_tolerance_cells)
        if pieces:
            cv2.polylines(img, [frame.many_to_px(p).reshape(-1, 1, 2) for p in pieces], False, C.TRAJECTORY,
                          style.path_px, cv2.LINE_AA)

    # Scan points (green), decision points (cyan rings), blacklist (dark red crosses).
    for x, y in scan_points:
        cv2.circle(img, frame.to_px(x, y), dot + (1 if native else 2), C.SCAN_POINT, -1, cv2.LINE_AA)
    for x, y in decision_points:
        cv2.circle(img, frame.to_px(x, y), dot + (3 if native else 6), C.DECISION_POINT, style.ring_px, cv2.LINE_AA)
    k = dot + (2 if native else 3)
    for x, y in reached:
        cv2.circle(img, frame.to_px(x, y), k, C.REACHED, style.ring_px, cv2.LINE_AA)
    for points, colour in ((blacklist, C.BLACKLIST if not (reached or failed) else C.DROPPED), (failed, C.BLACKLIST)):
        for x, y in points:
            u, v = frame.to_px(x, y)
            cv2.line(img, (u - k, v - k), (u + k, v + k), colour, style.ring_px, cv2.LINE_AA)
            cv2.line(img, (u - k, v + k), (u + k, v - k), colour, style.ring_px, cv2.LINE_AA)
    if goal is not None:
        cv2.circle(img, frame.to_px(goal[0], goal[1]), dot + (5 if native else 9), C.GOAL, style.ring_px,
                   cv2.LINE_AA)

    # Robot: red dot, orange 0.5 m heading arrow (longer on small pictures, so that it shows past the dot).
    ru, rv = frame.to_px(pose.x, pose.y)
    robot_r = dot + (2 if native else 4)
    arrow_len = max(3.0 * robot_r + (2 if native else 8), HEADING_ARROW_M * ppm)
    du, dv = frame.direction(pose.yaw)
    tip = (int(round(ru + arrow_len * du)), int(round(rv + arrow_len * dv)))
    cv2.arrowedLine(img, (ru, rv), tip, C.HEADING, style.arrow_px, cv2.LINE_AA, tipLength=0.3)
    cv2.circle(img, (ru, rv), robot_r, C.ROBOT, -1, cv2.LINE_AA)

    # Frontier numbers last, so that nothing covers them; only the candidates are numbered.
    # A label pushed off its goal (a wall, a contour, another label, the image edge) gets a thin
    # leader line.
    placed: list[tuple[int, int, int, int]] = []
    busy = None if native else _busy_integral(img)
    for f in frontiers:
        gu, gv = frame.to_px(f.goal[0], f.goal[1])
        text = str(f.index)
        tw, th = _label_size(text, style)
        cu, cv_ = _place_label((gu, gv), (tw, th), (out_w, out_h), placed, busy)
        if math.hypot(cu - gu, cv_ - gv) > max(tw, th) / 2:  # pushed off its goal: dot + leader line
            cv2.line(img, (gu, gv), (cu, cv_), C.LABEL_OUTLINE, 1, cv2.LINE_AA)
            cv2.circle(img, (gu, gv), 1 if native else 3, C.CANDIDATE, -1, cv2.LINE_AA)
        put_outlined(img, text, (cu, cv_), C.CANDIDATE, style)

    footer = np.full((style.footer_px, out_w, 3), 255, dtype=np.uint8)
    _draw_footer(footer, ppm, style.footer_font)
    out = np.concatenate([img, footer], axis=0)
    k = int(native_scale) if native else 1
    if k > 1:  # the same picture, each pixel k x k
        out = np.repeat(np.repeat(out, k, axis=0), k, axis=1)
        frame = dataclasses.replace(frame, scale=frame.scale * k, width=frame.width * k, height=frame.height * k)
    return np.ascontiguousarray(out), frame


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
    all_frontiers: Sequence[HasPoints] = (),
    orientation: str = "north_up",
    scale: str = "fit",
    native_scale: int = 1,
) -> np.ndarray:
    """The annotated map as an RGB uint8 image (H, W, 3) (see the module docstring).

    ``trajectory`` is the (N, 2) world xy of the driven path; ``frontiers`` are the numbered
    candidates; ``all_frontiers`` every detected frontier contour (yellow, unnumbered unless a
    candidate).
    """
    img, _ = annotate_map_frame(grid, pose, trajectory, scan_points, frontiers, decision_points, blacklist, goal,
                                max_px, crop, all_frontiers, orientation, scale, native_scale=native_scale)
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


def prompt_map(ctx: DecisionContext, vcfg: VlmConfig) -> np.ndarray:
    """The map the VLM is shown at a decision: every frontier, the numbered candidates, the driven
    path; orientation, scale and memory marks as ``vlm.map_orientation``, ``vlm.map_scale`` and
    ``vlm.map_show_memory`` say. A context that carries a prepared map (``ctx.map_image``) gets it back."""
    prepared = getattr(ctx, "map_image", None)
    if prepared is not None:
        return np.asarray(prepared)
    memory = vcfg.map_show_memory
    return annotate_map(ctx.grid, ctx.pose, ctx.trajectory, ctx.scan_points, ctx.frontiers,
                        ctx.decision_points if memory else (), ctx.blacklist if memory else (),
                        max_px=vcfg.map_image_px, all_frontiers=ctx.all_frontiers,
                        orientation=vcfg.map_orientation, scale=vcfg.map_scale, native_scale=vcfg.map_native_scale)


def final_map(
    grid: OccupancyGrid,
    pose: Pose,
    trajectory: np.ndarray | Sequence[tuple[float, float]] = (),
    scan_points: Sequence[tuple[float, float]] = (),
    frontiers: Sequence[Frontier] = (),
    decision_points: Sequence[tuple[float, float]] = (),
    blacklist: Sequence[tuple[float, float]] = (),
    max_px: int | None = 1024,
    min_contour_points: int = 20,
    reached: Sequence[tuple[float, float]] = (),
    failed: Sequence[tuple[float, float]] = (),
) -> np.ndarray:
    """An episode's ``map.png``: the annotated map north up, with every frontier still on the map,
    the decision points and blacklist, and a legend of what is drawn. ``reached`` and ``failed``
    are the goals the robot drove to with success and without: a blacklisted goal among them is
    drawn as reached or not reached, the others (dropped unvisited) as blacklisted."""
    everything = detect_frontiers(grid, min_contour_points)
    ok, bad, rest = _split_goals(blacklist, reached, failed)
    img, _ = annotate_map_frame(grid, pose, trajectory, scan_points, frontiers, decision_points, rest, None, max_px,
                                all_frontiers=everything, reached=ok, failed=bad)
    keys = []
    if len(np.asarray(trajectory, dtype=float).reshape(-1, 2)) >= 2:
        keys.append("trajectory")
    if len(scan_points):
        keys.append("scan_points")
    keys.append("robot")
    if everything or frontiers:
        keys.append("frontiers")
    if frontiers:
        keys.append("candidates")
    if len(decision_points):
        keys.append("decision_points")
    keys += [key for key, points in (("reached", ok), ("failed", bad)) if points]
    if rest:
        keys.append("dropped" if ok or bad else "blacklist")
    keys += ["unknown", "free", "occupied"]
    return with_legend(img, keys)


SAME_GOAL_M = 0.01


def _split_goals(blacklist: Sequence[tuple[float, float]], reached: Sequence[tuple[float, float]],
                 failed: Sequence[tuple[float, float]]) -> tuple[list[tuple[float, float]], ...]:
    """The blacklisted goals the robot reached, those it did not, and the rest (never driven to)."""
    def near(p: tuple[float, float], pts: Sequence[tuple[float, float]]) -> bool:
        return any(math.hypot(p[0] - q[0], p[1] - q[1]) <= SAME_GOAL_M for q in pts)

    ok: list[tuple[float, float]] = []
    bad: list[tuple[float, float]] = []
    rest: list[tuple[float, float]] = []
    for p in blacklist:
        (ok if near(p, reached) else bad if near(p, failed) else rest).append((float(p[0]), float(p[1])))
    return ok, bad, rest
