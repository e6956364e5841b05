"""Numbers a model can read: in ``fit`` they cover no wall and no contour (a crowded decision); in
``native`` the picture scales as a whole; map.png tells reached goals from failed ones."""

from __future__ import annotations

import numpy as np
import pytest

from vlmexplore.core.config import make_config
from vlmexplore.core.frontiers import detect_frontiers
from vlmexplore.core.grid import OccupancyGrid
from vlmexplore.core.ports import Frontier, Pose
from vlmexplore.draw import annotate
from vlmexplore.draw import colours as C
from vlmexplore.draw.annotate import annotate_map, annotate_map_frame, final_map
from vlmexplore.runner.record import EpisodeRecorder

RES = 0.05


def crowded() -> tuple[OccupancyGrid, list[Frontier], list]:  # type: ignore[type-arg]
    """A 2.5 x 3 m room whose east and north walls open onto unknown space in five 1 m gaps: five
    frontiers hard by the walls and by each other."""
    data = np.full((90, 90), -1, dtype=np.int8)
    data[10:70, 10:60] = 0
    data[10:70, 60] = 100
    data[70, 10:61] = 100
    data[9, 10:61] = 100
    data[10:70, 9] = 100
    for r0 in (12, 32, 52):  # gaps in the east wall
        data[r0 : r0 + 13, 60] = -1
    for c0 in (14, 36):  # gaps in the north wall
        data[70, c0 : c0 + 14] = -1
    grid = OccupancyGrid(data, RES, (0.0, 0.0, 0.0))
    raw = detect_frontiers(grid, 10)
    fr = [Frontier(i, f.goal, f.centroid, f.points, f.size, 1.0) for i, f in enumerate(raw)]
    return grid, fr, raw


def magenta_over_marks(numbered: np.ndarray, plain: np.ndarray, goals_px: list[tuple[int, int]]) -> int:
    """Pixels of the numbers (magenta) that lie on a wall or a contour of the picture without them,
    not counting the dot on each goal."""
    mag = np.all(numbered == C.CANDIDATE, axis=2)
    vv, uu = np.mgrid[0 : mag.shape[0], 0 : mag.shape[1]]
    for u, v in goals_px:
        mag &= (uu - u) ** 2 + (vv - v) ** 2 > 25
    under = np.all(plain == C.OCCUPIED, axis=2) | np.all(plain == C.FRONTIER, axis=2)
    return int((mag & under).sum())


def test_numbers_cover_no_wall_and_no_contour_on_a_crowded_decision() -> None:
    grid, fr, raw = crowded()
    assert len(fr) == 5
    pose = Pose(1.5, 2.0, 0.0)
    numbered, frame = annotate_map_frame(grid, pose, (), (), fr, all_frontiers=raw, crop=False)
    plain, _ = annotate_map_frame(grid, pose, (), (), (), all_frontiers=raw, crop=False)
    goals = [frame.to_px(*f.goal) for f in fr]
    assert np.all(numbered == C.CANDIDATE, axis=2).sum() > 5 * 40  # every number is drawn
    assert magenta_over_marks(numbered, plain, goals) == 0
    # the old rule, a number centred on its goal, covered the contour it names
    old = annotate._place_label
    try:
        annotate._place_label = lambda c, s, b, p, busy=None: old(c, s, b, p, None)  # type: ignore[assignment]
        centred, _ = annotate_map_frame(grid, pose, (), (), fr, all_frontiers=raw, crop=False)
    finally:
        annotate._place_label = old  # type: ignore[assignment]
    assert magenta_over_marks(centred, plain, goals) > 0


def test_the_native_map_scales_as_a_whole() -> None:
    grid, fr, raw = crowded()
    pose = Pose(1.5, 2.0, 0.0)
    one = annotate_map(grid, pose, (), (), fr, all_frontiers=raw, scale="native")
    three, frame = annotate_map_frame(grid, pose, (), (), fr, all_frontiers=raw, scale="native", native_scale=3)
    assert np.array_equal(three, np.repeat(np.repeat(one, 3, axis=0), 3, axis=1))  # the same marks, 3x
    u, v = frame.to_px(*fr[0].goal)
    assert 0 <= u < three.shape[1] and 0 <= v < frame.height
    assert make_config("paper").vlm.map_native_scale == 1  # the authors' drawing unless asked
    assert make_config("paper", overrides=["vlm.map_native_scale=2"]).vlm.map_native_scale == 2
    fit = annotate_map(grid, pose, (), (), fr, all_frontiers=raw, scale="fit", native_scale=3)
    assert np.array_equal(fit, annotate_map(grid, pose, (), (), fr, all_frontiers=raw, scale="fit"))


def colour_near(img: np.ndarray, uv: tuple[int, int], colour: tuple[int, int, int], r: int = 8) -> bool:
    u, v = uv
    return bool(np.all(img[max(0, v - r) : v + r, max(0, u - r) : u + r] == colour, axis=2).any())


def test_map_png_draws_reached_and_failed_goals_apart() -> None:
    grid, _, _ = crowded()
    pose = Pose(1.5, 2.0, 0.0)
    reached, failed, dropped = (1.0, 1.5), (2.0, 2.5), (1.5, 3.0)
    rec = EpisodeRecorder()
    rec.event({"event": "nav", "decision": 1, "goal": list(reached), "success": True})
    rec.event({"event": "nav", "decision": 2, "goal": list(failed), "success": False})
    assert rec.goals_reached == [reached] and rec.goals_failed == [failed]
    img = final_map(grid, pose, blacklist=[reached, failed, dropped], reached=rec.goals_reached,
                    failed=rec.goals_failed, max_px=768)
    _, frame = annotate_map_frame(grid, pose, blacklist=[reached], max_px=768)
    assert colour_near(img, frame.to_px(*reached), C.REACHED) and not colour_near(img, frame.to_px(*reached), C.BLACKLIST)
    assert colour_near(img, frame.to_px(*failed), C.BLACKLIST) and not colour_near(img, frame.to_px(*failed), C.REACHED)
    assert colour_near(img, frame.to_px(*dropped), C.DROPPED)
    legend = img[frame.height + 44 :]  # below the map and its footer: the legend, with the same three marks
    for colour in (C.REACHED, C.BLACKLIST, C.DROPPED):
        assert np.all(legend == colour, axis=2).any()
    # without outcomes (a baseline's map) every blacklisted goal is one kind of cross, as before
    plain = final_map(grid, pose, blacklist=[reached, failed], max_px=768)
    assert not np.all(plain == C.REACHED, axis=2).any()


@pytest.mark.parametrize("scale", ["fit", "native"])
def test_labels_stay_inside_the_picture(scale: str) -> None:
    grid, fr, raw = crowded()
    img, frame = annotate_map_frame(grid, Pose(1.5, 2.0, 0.0), (), (), fr, all_frontiers=raw, scale=scale)
    assert np.all(img[: frame.height] == C.CANDIDATE, axis=2).any()
