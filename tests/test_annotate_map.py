"""The annotated map (paper Figure 3): orientation, crop, marks, legibility, size, the driven path,
every frontier, the memory marks, map.png's legend and the frontier strip (Figure 4(e))."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from fakes.worlds import frontier, vertical_frontier
from vlmexplore.core.config import make_config
from vlmexplore.core.frontiers import detect_frontiers
from vlmexplore.core.grid import OccupancyGrid
from vlmexplore.core.ports import DecisionContext, Frontier, Pose
from vlmexplore.draw import colours
from vlmexplore.draw.annotate import (
    annotate_map,
    annotate_map_frame,
    encode_png,
    final_map,
    prompt_map,
)
from vlmexplore.draw.legend import legend_panel
from vlmexplore.draw.path import thin_path
from vlmexplore.draw.strip import frontier_strip, save_strip, strip_name

YELLOW, MAGENTA, BLUE = colours.FRONTIER, colours.CANDIDATE, colours.TRAJECTORY
GREEN, RED, ORANGE = colours.SCAN_POINT, colours.ROBOT, colours.HEADING
RES = 0.05


def _room(known_x: tuple[float, float] = (1.0, 6.0), known_y: tuple[float, float] = (1.0, 4.0)) -> OccupancyGrid:
    """A 10 x 8 m grid, unknown except a free box with a wall along its top (high y) edge."""
    data = np.full((160, 200), -1, dtype=np.int8)
    r0, r1 = int(known_y[0] / RES), int(known_y[1] / RES)
    c0, c1 = int(known_x[0] / RES), int(known_x[1] / RES)
    data[r0:r1, c0:c1] = 0
    data[r1 - 2:r1, c0:c1] = 100  # wall at high y
    return OccupancyGrid(data, RES, (0.0, 0.0, 0.0))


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
    frontiers = [vertical_frontier(0, 1.05, 1.2, 2.8, pose), vertical_frontier(1, 5.95, 1.2, 2.8, pose)]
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
    fr = [vertical_frontier(3, 10.0, -1.0, 1.0, pose)]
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
    a, b = frontier(0, (5.99, 3.99)), frontier(1, (5.97, 3.97))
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


# -- the driven path --------------------------------------------------------------------------


def _wall_world() -> OccupancyGrid:
    """A 6 x 5 m free room with a wall from the bottom edge up to y = 3.5 m at x = 3 m."""
    data = np.zeros((100, 120), dtype=np.int8)
    data[:2, :] = data[-2:, :] = 100
    data[:, :2] = data[:, -2:] = 100
    data[0:70, 58:62] = 100  # the wall: x 2.9-3.1 m, y 0-3.5 m
    return OccupancyGrid(data, RES, (0.0, 0.0, 0.0))


def _around_the_wall(step_m: float = 0.03) -> np.ndarray:
    """A dense driven path: up the left of the wall, round its end on an arc, down the right."""
    up = np.stack([np.full(100, 2.4), np.linspace(0.6, 3.5, 100)], axis=1)
    a = np.linspace(math.pi, 0.0, 60)
    arc = np.stack([3.0 + 0.6 * np.cos(a), 3.5 + 0.6 * np.sin(a)], axis=1)
    down = np.stack([np.full(100, 3.6), np.linspace(3.5, 0.6, 100)], axis=1)
    path = np.concatenate([up, arc, down])
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    t = np.arange(0.0, s[-1], step_m)
    return np.stack([np.interp(t, s, path[:, 0]), np.interp(t, s, path[:, 1])], axis=1)


def _trajectory_cells(img: np.ndarray, frame: object) -> list[tuple[int, int]]:
    m = img[: frame.height].astype(int)  # type: ignore[attr-defined]
    blue = m[:, :, 2] - np.maximum(m[:, :, 0], m[:, :, 1]) > 40  # blue, anti-aliased edges included
    return [frame.cell_at(int(u), int(v)) for v, u in np.argwhere(blue)]  # type: ignore[attr-defined]


@pytest.mark.parametrize("orientation,scale", [("north_up", "fit"), ("code", "native"), ("north_up", "native")])
def test_trajectory_never_on_a_wall_cell(orientation: str, scale: str) -> None:
    grid = _wall_world()
    path = _around_the_wall()
    img, frame = annotate_map_frame(grid, Pose(3.6, 0.6, -math.pi / 2), path, orientation=orientation,
                                    scale=scale, max_px=768)
    cells = _trajectory_cells(img, frame)
    assert len(cells) > 100  # the path is drawn ...
    assert not any(grid.data[r, c] >= 50 for r, c in cells)  # ... and none of it over the wall
    # It goes round the wall's end: some of it above the wall (y > 3.5 m), none below y = 0.5 m between.
    assert any(r >= 72 for r, _ in cells)


def test_thinning_keeps_the_points_where_a_chord_would_cut_a_wall() -> None:
    grid = _wall_world()
    path = _around_the_wall()
    pieces = thin_path(path, grid, tolerance_cells=1.0)
    assert len(pieces) == 1 and 4 < len(pieces[0]) < len(path) / 4  # thinned a lot, still round the arc
    # A huge tolerance would join the two ends straight through the wall: the originals are kept instead.
    wide = thin_path(path, grid, tolerance_cells=200.0)
    assert len(wide[0]) > 10
    img, frame = annotate_map_frame(grid, Pose(3.6, 0.6, 0.0), np.concatenate(wide), max_px=600)
    assert not any(grid.data[r, c] >= 50 for r, c in _trajectory_cells(img, frame))


def test_a_record_that_jumps_a_wall_is_not_drawn_across_it() -> None:
    """Stop points only (no driven path between them): the segment through the wall is left out."""
    grid = _wall_world()
    stops = np.array([[2.4, 1.0], [2.4, 2.0], [3.6, 2.0], [3.6, 1.0]])
    pieces = thin_path(stops, grid)
    assert [len(p) for p in pieces] == [2, 2]
    img, frame = annotate_map_frame(grid, Pose(3.6, 1.0, 0.0), stops, max_px=600)
    assert not any(grid.data[r, c] >= 50 for r, c in _trajectory_cells(img, frame))


# -- every frontier, only the candidates numbered -------------------------------------------------


def _explored_room() -> tuple[OccupancyGrid, list[Frontier], list[Frontier]]:
    """A known box with three openings onto unknown space: three frontier contours of >20 points."""
    data = np.full((160, 200), -1, dtype=np.int8)
    data[20:140, 20:180] = 0
    data[20:22, 20:180] = data[138:140, 20:180] = 100
    data[20:140, 20:22] = data[20:140, 178:180] = 100
    data[60:100, 20:22] = 0  # west opening
    data[20:22, 60:100] = 0  # south opening
    data[138:140, 120:160] = 0  # north opening
    grid = OccupancyGrid(data, RES, (0.0, 0.0, 0.0))
    raw = detect_frontiers(grid, 20)
    assert len(raw) == 3 and all(r.size > 20 for r in raw)
    pose = Pose(5.0, 4.0, 0.0)
    every = [Frontier(-1, r.goal, r.centroid, r.points, r.size, pose.dist(*r.goal)) for r in raw]
    cands = [Frontier(i, f.goal, f.centroid, f.points, f.size, f.distance_m) for i, f in enumerate(every[:2])]
    return grid, every, cands


def _labels(img: np.ndarray, frame: object) -> list[tuple[float, float]]:
    """Centres of the magenta blobs at least 14 px tall (the numbers)."""
    magenta = _mask(img[: frame.height], MAGENTA, 40).astype(np.uint8)  # type: ignore[attr-defined]
    n, _, stats, cent = cv2.connectedComponentsWithStats(magenta)
    return [tuple(cent[k]) for k in range(1, n) if stats[k, cv2.CC_STAT_HEIGHT] >= 14]


def test_every_frontier_is_drawn_and_only_candidates_numbered() -> None:
    grid, every, cands = _explored_room()
    pose = Pose(5.0, 4.0, 0.0)
    img, frame = annotate_map_frame(grid, pose, frontiers=cands, all_frontiers=every, max_px=768)
    yellow = _mask(img[: frame.height], YELLOW, 30)
    for f in every:  # all three contours, the one that is no candidate included
        uv = frame.many_to_px(f.points)
        hit = np.mean([yellow[max(0, v - 1):v + 2, max(0, u - 1):u + 2].any() for u, v in uv])
        assert hit > 0.8, f"frontier at {f.goal} not drawn"  # a number may cover a few points
    labels = _labels(img, frame)
    assert len(labels) == len(cands) == 2
    third = frame.to_px(*every[2].goal)
    assert all(math.hypot(u - third[0], v - third[1]) > 30 for u, v in labels)
    # Without all_frontiers only the candidates' contours are yellow.
    img2, _ = annotate_map_frame(grid, pose, frontiers=cands, max_px=768)
    assert _mask(img2, YELLOW, 30).sum() < 0.8 * _mask(img, YELLOW, 30).sum()


def _ctx(grid: OccupancyGrid, every: list[Frontier], cands: list[Frontier]) -> DecisionContext:
    return DecisionContext(
        step=3, pose=Pose(5.0, 4.0, 0.3), grid=grid, frontiers=cands, trajectory=_around_the_wall() + [1.5, 1.5],
        scan_points=[(5.0, 4.0)], decision_points=[(3.0, 3.0), (6.0, 5.0)], blacklist=[(7.0, 2.0)], history=[],
        rng=np.random.default_rng(0), robot_radius_m=0.18, capture=lambda i: np.zeros((4, 4, 3), np.uint8),
        path_distances=lambda: [1.0, 2.0], all_frontiers=every)


def test_memory_marks_are_an_option_off_in_both_presets() -> None:
    grid, every, cands = _explored_room()
    ctx = _ctx(grid, every, cands)
    cyan = colours.DECISION_POINT
    for preset in ("paper", "default"):
        cfg = make_config(preset)
        assert cfg.vlm.map_show_memory is False
        assert _mask(prompt_map(ctx, cfg.vlm), cyan, 25).sum() == 0
    cfg = make_config("default")
    cfg.vlm.map_show_memory = True
    assert _mask(prompt_map(ctx, cfg.vlm), cyan, 25).sum() > 20


def test_paper_preset_draws_the_codes_map() -> None:
    grid, every, cands = _explored_room()
    ctx = _ctx(grid, every, cands)
    paper, default = make_config("paper").vlm, make_config("default").vlm
    assert (paper.map_orientation, paper.map_scale) == ("code", "native")
    assert (default.map_orientation, default.map_scale) == ("north_up", "fit")
    native = prompt_map(ctx, paper)
    fit = prompt_map(ctx, default)
    assert native.shape[1] <= grid.width and max(fit.shape[:2]) == default.map_image_px
    assert _mask(native, YELLOW, 30).sum() > 100 and _mask(native, BLUE, 60).sum() > 50


def test_code_orientation_is_the_north_up_map_turned_180_degrees() -> None:
    grid, every, _ = _explored_room()
    pose = Pose(5.0, 4.0, 0.6)
    args = dict(trajectory=_around_the_wall() + [0.5, 0.0], scan_points=[(5.0, 4.0), (3.0, 3.0)],
                all_frontiers=every, decision_points=[(4.0, 3.0)], blacklist=[(6.0, 5.0)])
    for scale in ("fit", "native"):
        up, fu = annotate_map_frame(grid, pose, scale=scale, orientation="north_up", **args)  # type: ignore[arg-type]
        code, fc = annotate_map_frame(grid, pose, scale=scale, orientation="code", **args)  # type: ignore[arg-type]
        assert (fu.width, fu.height) == (fc.width, fc.height)
        a, b = up[: fu.height].astype(int), code[: fc.height][::-1, ::-1].astype(int)
        same = np.abs(a - b).max(axis=2) <= 60  # anti-aliased edges may differ by a shade
        assert same.mean() > 0.995
        assert np.array_equal(up[fu.height:], code[fc.height:])  # the footer stays upright
        # Not a mirror image: a mirror would put the path where it is not.
        mirror = np.abs(a - up[: fu.height][:, ::-1].astype(int)).max(axis=2) <= 60
        assert mirror.mean() < same.mean() - 0.01
    # World +x points left and +y down in "code"; the heading arrow turns with the map.
    _, fc = annotate_map_frame(grid, pose, orientation="code", **args)  # type: ignore[arg-type]
    assert fc.to_px(6.0, 4.0)[0] < fc.to_px(4.0, 4.0)[0] and fc.to_px(5.0, 5.0)[1] > fc.to_px(5.0, 3.0)[1]
    assert fc.direction(0.0) == pytest.approx((-1.0, 0.0))


def test_native_scale_is_one_pixel_per_cell_with_small_digits() -> None:
    grid, every, cands = _explored_room()
    img, frame = annotate_map_frame(grid, Pose(5.0, 4.0, 0.0), frontiers=cands, all_frontiers=every,
                                    scale="native")
    assert frame.scale == 1.0 and frame.width <= grid.width
    magenta = _mask(img[: frame.height], MAGENTA, 40)
    for f in cands:  # each number is there, small: cv2 font scale 0.4
        u, v = frame.to_px(*f.goal)
        rows = np.flatnonzero(magenta[max(0, v - 12):v + 13, max(0, u - 12):u + 13].any(axis=1))
        assert rows.size and 5 <= rows.max() - rows.min() + 1 <= 13
    with pytest.raises(ValueError, match="orientation"):
        annotate_map(grid, Pose(5.0, 4.0, 0.0), orientation="mirror")


# -- map.png: legend ---------------------------------------------------------------------------


def test_final_map_has_a_legend_of_what_is_drawn() -> None:
    grid, every, cands = _explored_room()
    pose = Pose(5.0, 4.0, 0.0)
    plain = annotate_map(grid, pose, _around_the_wall(), [(5.0, 4.0)], max_px=1024)
    full = final_map(grid, pose, _around_the_wall(), [(5.0, 4.0)], cands, [(3.0, 3.0)], [(6.0, 5.0)])
    assert full.shape[1] == plain.shape[1] and full.shape[0] > plain.shape[0] + 40
    legend = full[plain.shape[0]:]
    for rgb in (BLUE, GREEN, RED, ORANGE, YELLOW, MAGENTA, colours.DECISION_POINT, colours.BLACKLIST):
        assert _mask(legend, rgb, 30).sum() > 3, rgb
    assert (np.abs(legend.astype(int) - 127).max(axis=2) <= 2).sum() > 50  # the unknown swatch
    # Entries not drawn are not listed: no decision points, no blacklist.
    short = final_map(grid, pose, _around_the_wall(), [(5.0, 4.0)])
    assert _mask(short[plain.shape[0]:], colours.DECISION_POINT, 30).sum() == 0
    assert legend_panel(200, ["trajectory", "free", "occupied", "unknown"]).shape[0] > legend_panel(
        2000, ["trajectory", "free", "occupied", "unknown"]).shape[0]  # wraps into rows


# -- Figure 4(e): the frontier strip ------------------------------------------------------------


def test_strip_borders_the_chosen_image_in_red(tmp_path: object) -> None:
    from pathlib import Path

    shots = [np.full((480, 640, 3), 40 * (i + 1), dtype=np.uint8) for i in range(4)]
    strip = frontier_strip(shots, chosen=2, height=120)
    tile_w = 160 + 12
    assert strip.shape[0] == 120 + 12 and strip.shape[1] == 4 * tile_w + 3 * 4
    red = _mask(strip, colours.CHOSEN, 30)
    cols = np.flatnonzero(red.any(axis=0))
    assert cols.min() >= 2 * (tile_w + 4) and cols.max() < 3 * (tile_w + 4)  # only around image 2
    assert not _mask(frontier_strip(shots, chosen=-1, height=120), colours.CHOSEN, 30).any()
    path = save_strip(Path(str(tmp_path)) / "vlm" / "images", 7, shots, 1)
    assert path.name == strip_name(7) == "decision_0007_strip.jpg"
    back = cv2.imread(str(path))
    assert back is not None and back.shape[0] == 240 + 12


@pytest.mark.parametrize("res", [1e9, 1e-6])
def test_scale_bar_of_an_extreme_resolution_is_bounded(res: float) -> None:
    """Ticks every 0.5 m would be billions of ticks (or none): the tick step grows, the bar still shows."""
    grid = OccupancyGrid(np.zeros((50, 60), dtype=np.int8), res, (0.0, 0.0, 0.0))
    img, frame = annotate_map_frame(grid, Pose(res, res, 0.0), max_px=400)
    assert _mask(img[frame.height:], RED, 40).sum() > 20
