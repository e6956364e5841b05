"""The annotated map (paper Figure 3): orientation, crop, marks, legibility, size."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from vlmexplore.core.grid import OccupancyGrid
from vlmexplore.core.ports import Frontier, Pose
from vlmexplore.draw.annotate import (
    BLUE,
    GREEN,
    MAGENTA,
    ORANGE,
    RED,
    YELLOW,
    annotate_map,
    annotate_map_frame,
    encode_png,
)

RES = 0.05


def _room(known_x: tuple[float, float] = (1.0, 6.0), known_y: tuple[float, float] = (1.0, 4.0)) -> OccupancyGrid:
    """A 10 x 8 m grid, unknown except a free box with a wall along its top (high y) edge."""
    data = np.full((160, 200), -1, dtype=np.int8)
    r0, r1 = int(known_y[0] / RES), int(known_y[1] / RES)
    c0, c1 = int(known_x[0] / RES), int(known_x[1] / RES)
    data[r0:r1, c0:c1] = 0
    data[r1 - 2:r1, c0:c1] = 100  # wall at high y
    return OccupancyGrid(data, RES, (0.0, 0.0, 0.0))


def _frontier(i: int, x: float, y0: float, y1: float, pose: Pose) -> Frontier:
    ys = np.arange(y0, y1, RES)
    pts = np.stack([np.full_like(ys, x), ys], axis=1)
    goal = (x, float(ys[len(ys) // 2]))
    return Frontier(i, goal, goal, pts, len(pts), pose.dist(*goal))


def _mask(img: np.ndarray, colour: tuple[int, int, int], tol: int = 40) -> np.ndarray:
    return np.all(np.abs(img.astype(int) - np.array(colour)) <= tol, axis=2)


def test_grey_levels_orientation_and_crop() -> None:
    grid = _room()
    pose = Pose(3.0, 2.0, 0.0)
    img, frame = annotate_map_frame(grid, pose, max_px=600)
    assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3
    assert max(img.shape[:2]) <= 600
    # Cropped: the known box (5 x 3 m) plus a small margin, not the whole 10 x 8 m grid.
    map_h, map_w = frame.height, frame.width
    assert map_w / map_h == pytest.approx((5.0 + 1.0) / (3.0 + 1.0), rel=0.1)
    # +y up: the wall (high y) is near the top of the image, free space below it.
    u, v_wall = frame.to_px(3.0, 3.95)
    _, v_free = frame.to_px(3.0, 1.5)
    assert v_wall < v_free
    assert tuple(img[v_wall, u + 40]) == (0, 0, 0)
    assert tuple(img[v_free, u + 40]) == (255, 255, 255)
    # Unknown grey in the margin.
    assert tuple(img[2, 2]) == (127, 127, 127)
    # +x right.
    assert frame.to_px(5.0, 2.0)[0] > frame.to_px(2.0, 2.0)[0]


def test_marks_drawn_where_expected() -> None:
    grid = _room()
    pose = Pose(3.0, 2.0, math.pi / 2)  # facing +y: arrow points up on the page
    traj = np.array([[1.5, 1.5], [2.0, 2.0], [3.0, 2.0]])
    frontiers = [_frontier(0, 1.05, 1.2, 2.8, pose), _frontier(1, 5.95, 1.2, 2.8, pose)]
    img, frame = annotate_map_frame(grid, pose, traj, [(1.5, 1.5)], frontiers, max_px=768)
    assert _mask(img, YELLOW, 30).sum() > 50
    assert _mask(img, BLUE, 30).sum() > 20
    su, sv = frame.to_px(1.5, 1.5)
    assert _mask(img[sv - 3:sv + 4, su - 3:su + 4], GREEN, 30).any()
    ru, rv = frame.to_px(3.0, 2.0)
    assert _mask(img[rv - 2:rv + 3, ru - 2:ru + 3], RED, 40).any()
    orange = np.argwhere(_mask(img, ORANGE, 40))
    assert orange.size and orange[:, 0].mean() < rv  # the arrow goes up (toward +y)
    # Each number sits at its goal, in magenta, and is at least 14 px tall.
    magenta = _mask(img, MAGENTA, 40).astype(np.uint8)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(magenta)
    for f in frontiers:
        gu, gv = frame.to_px(*f.goal)
        near = [k for k in range(1, n) if abs(stats[k, 0] + stats[k, 2] / 2 - gu) < 30
                and abs(stats[k, 1] + stats[k, 3] / 2 - gv) < 30]
        assert near, f"no label near frontier {f.index}"
        assert max(stats[k, cv2.CC_STAT_HEIGHT] for k in near) >= 14


def test_digits_stay_legible_on_a_big_map() -> None:
    """A 40 m map squeezed into 512 px still gets >= 14 px digits, and the footer has a scale bar."""
    data = np.zeros((800, 800), dtype=np.int8)
    grid = OccupancyGrid(data, RES, (-20.0, -20.0, 0.0))
    pose = Pose(0.0, 0.0, 0.0)
    fr = [_frontier(3, 10.0, -1.0, 1.0, pose)]
    img, frame = annotate_map_frame(grid, pose, frontiers=fr, max_px=512)
    assert max(img.shape[:2]) <= 512
    magenta = _mask(img[: frame.height], MAGENTA, 40).astype(np.uint8)
    ys = np.flatnonzero(magenta.any(axis=1))
    assert ys.size and ys.max() - ys.min() + 1 >= 14
    footer = img[frame.height:]
    assert _mask(footer, RED, 40).sum() > 30  # the bar and its ticks
    assert (footer < 100).all(axis=2).sum() > 20  # labels in black


def test_labels_near_the_edge_and_overlapping_are_separated() -> None:
    grid = _room()
    pose = Pose(3.0, 2.0, 0.0)
    a = Frontier(0, (5.99, 3.99), (5.99, 3.99), np.array([[5.99, 3.99]]), 1, 1.0)
    b = Frontier(1, (5.97, 3.97), (5.97, 3.97), np.array([[5.97, 3.97]]), 1, 1.0)
    img, frame = annotate_map_frame(grid, pose, frontiers=[a, b], max_px=400)
    magenta = _mask(img[: frame.height], MAGENTA, 40).astype(np.uint8)
    n, _, stats, _ = cv2.connectedComponentsWithStats(magenta)
    big = [k for k in range(1, n) if stats[k, cv2.CC_STAT_HEIGHT] >= 14]
    assert len(big) >= 2  # two readable labels, not one blob


def test_uncapped_scales_up_and_png_round_trips() -> None:
    grid = _room()
    img = annotate_map(grid, Pose(3.0, 2.0, 0.0), max_px=None)
    assert max(img.shape[:2]) >= 600
    png = encode_png(img)
    back = cv2.cvtColor(cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
    assert np.array_equal(back, img)


def test_no_crop_and_empty_map() -> None:
    grid = OccupancyGrid(np.full((40, 60), -1, dtype=np.int8), RES, (0.0, 0.0, 0.0))
    img, frame = annotate_map_frame(grid, Pose(1.0, 1.0, 0.0), crop=True, max_px=300)
    assert frame.width > 0 and img.shape[2] == 3
    img2, frame2 = annotate_map_frame(_room(), Pose(3.0, 2.0, 0.0), crop=False, max_px=300)
    assert frame2.width / frame2.height == pytest.approx(200 / 160, rel=0.05)
