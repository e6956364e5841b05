"""What a frontier can reveal: unknown area in line of sight of its goal, on the robot's map."""

from __future__ import annotations

import numpy as np
import pytest

from vlmexplore.core.frontiers import sight_box, visible_unknown_area
from vlmexplore.core.grid import FREE, OCCUPIED, UNKNOWN, OccupancyGrid
from vlmexplore.nav.gridops import TiledInflation, inflate

RES = 0.05
RADIUS = 0.18


def _room_with_wall_gap(gap_m: float) -> OccupancyGrid:
    """A known 4 x 4 m room (x < 4) whose east wall has a gap of ``gap_m``; unknown beyond."""
    data = np.full((80, 160), UNKNOWN, dtype=np.int8)
    data[:, :80] = FREE
    data[:, 80] = OCCUPIED
    g = int(round(gap_m / RES))
    if g:
        data[40 - g // 2: 40 - g // 2 + g, 80] = FREE
    return OccupancyGrid(data, RES, (0.0, 0.0, 0.0))


def _area(grid: OccupancyGrid, goal: tuple[float, float]) -> float:
    walls = inflate(grid.data == OCCUPIED, RADIUS / RES)
    return visible_unknown_area(grid, walls, goal, 5.0, reach_m=0.5)


def test_a_wide_opening_reveals_much_a_gap_narrower_than_the_robot_almost_nothing() -> None:
    goal = (4.025, 2.0)  # the frontier lies in the gap
    wide = _area(_room_with_wall_gap(1.0), goal)
    narrow = _area(_room_with_wall_gap(0.25), goal)  # 25 cm: the 36 cm robot cannot pass
    assert wide > 5.0
    assert narrow < 1.0
    assert _area(_room_with_wall_gap(0.0), goal) < narrow + 1e-9


def test_a_sliver_reveals_less_than_an_open_room() -> None:
    data = np.full((80, 80), FREE, dtype=np.int8)
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = OCCUPIED
    data[38:40, 20:40] = UNKNOWN  # a 1 m x 10 cm pocket the sensor never saw
    grid = OccupancyGrid(data, RES, (0.0, 0.0, 0.0))
    sliver = _area(grid, (1.5, 1.95))
    assert 0.0 < sliver <= 20 * 2 * RES * RES + 1e-9
    open_room = np.full((80, 80), UNKNOWN, dtype=np.int8)
    open_room[:, :10] = FREE
    assert _area(OccupancyGrid(open_room, RES, (0.0, 0.0, 0.0)), (0.45, 2.0)) > 10.0


def test_walls_stop_sight_and_range_bounds_it() -> None:
    data = np.full((200, 200), UNKNOWN, dtype=np.int8)
    data[95:105, 95:105] = FREE
    grid = OccupancyGrid(data, RES, (0.0, 0.0, 0.0))
    none = np.zeros(data.shape, dtype=bool)
    a2 = visible_unknown_area(grid, none, (5.0, 5.0), 2.0)
    assert visible_unknown_area(grid, np.ones(data.shape, dtype=bool), (5.0, 5.0), 2.0) == 0.0  # no place to stand
    a4 = visible_unknown_area(grid, none, (5.0, 5.0), 4.0)
    assert a2 == pytest.approx(np.pi * 2.0**2 - 0.25, rel=0.08)
    assert a4 > 3.5 * a2
    boxed = none.copy()
    boxed[90, 90:110] = boxed[110, 90:110] = boxed[90:111, 90] = boxed[90:111, 110] = True
    inside = (19 * 19 - 10 * 10) * RES * RES  # the unknown ring inside the box, nothing beyond its walls
    assert visible_unknown_area(grid, boxed, (5.0, 5.0), 4.0) == pytest.approx(inside, rel=0.05)


def test_a_long_frontier_whose_goal_is_blacklisted_gets_a_new_goal_a_short_one_is_dropped() -> None:
    from vlmexplore.core.frontiers import RawFrontier, filter_frontiers
    from vlmexplore.core.memory import Blacklist

    def line(n: int) -> RawFrontier:
        pts = np.stack([np.full(n, 2.0), np.arange(n) * RES], axis=1)
        c = (2.0, float(pts[n // 2, 1]))
        return RawFrontier(goal=c, centroid=c, points=pts, size=n)

    long_f, short_f = line(60), line(24)
    bl = Blacklist(0.5, "radius")
    bl.add(long_f.goal)
    assert filter_frontiers([long_f], 0.0, 0.0, 10.0, 5, bl.contains) == []
    out = filter_frontiers([long_f], 0.0, 0.0, 10.0, 5, bl.contains, retarget_min_points=20)
    assert len(out) == 1 and not bl.contains(out[0].goal)
    assert np.hypot(out[0].goal[0] - long_f.goal[0], out[0].goal[1] - long_f.goal[1]) == pytest.approx(0.5, abs=RES + 1e-9)
    bl2 = Blacklist(0.5, "radius")
    bl2.add(short_f.goal)  # 24 points, 20 of them within 0.5 m of its goal: nothing left worth keeping
    assert filter_frontiers([short_f], 0.0, 0.0, 10.0, 5, bl2.contains, retarget_min_points=20) == []


def _speckled(seed: int, h: int = 300, w: int = 420) -> OccupancyGrid:
    """Free space with scattered wall specks and unknown blocks (sight ends at specks, far out)."""
    rng = np.random.default_rng(seed)
    data = np.full((h, w), FREE, dtype=np.int8)
    data[rng.random((h, w)) < 0.004] = OCCUPIED
    for _ in range(40):
        r, c = int(rng.integers(0, h - 20)), int(rng.integers(0, w - 20))
        data[r:r + int(rng.integers(3, 20)), c:c + int(rng.integers(3, 20))] = UNKNOWN
    data.setflags(write=False)
    return OccupancyGrid(data, RES, (0.0, 0.0, 0.0))


def _walls(seed: int) -> tuple[OccupancyGrid, np.ndarray, TiledInflation]:
    """A speckled map, its whole inflated walls, and the same walls to be inflated tile by tile."""
    grid = _speckled(seed)
    return grid, inflate(grid.data == OCCUPIED, RADIUS / RES), TiledInflation(grid.data, OCCUPIED, RADIUS / RES)


def test_tiled_inflation_equals_the_whole_inflation_where_asked() -> None:
    rng = np.random.default_rng(5)
    for seed in range(3):
        grid, whole, tiled = _walls(seed)
        asked = np.zeros(whole.shape, dtype=bool)
        for _ in range(12):  # boxes anywhere, some past the edges, overlapping earlier ones
            r0, c0 = int(rng.integers(-40, 300)), int(rng.integers(-40, 420))
            r1, c1 = r0 + int(rng.integers(1, 150)), c0 + int(rng.integers(1, 150))
            out = tiled.ready(r0, r1, c0, c1)
            asked[max(0, r0):max(0, r1), max(0, c0):max(0, c1)] = True
            assert np.array_equal(out[asked], whole[asked])
        assert not asked.all() and out.sum() < whole.sum()  # the rest was never inflated


def test_new_area_with_walls_ready_on_its_sight_box_equals_whole_walls() -> None:
    rng = np.random.default_rng(9)
    for seed in range(3):
        grid, whole, tiled = _walls(seed)
        for _ in range(15):
            goal = (float(rng.uniform(0.0, 21.0)), float(rng.uniform(0.0, 15.0)))
            r0, r1, c0, c1 = sight_box(grid, goal, 5.0, reach_m=0.5)
            only_box = np.zeros(whole.shape, dtype=bool)  # walls known in the box alone
            only_box[max(0, r0):r1, max(0, c0):c1] = whole[max(0, r0):r1, max(0, c0):c1]
            want = visible_unknown_area(grid, whole, goal, 5.0, reach_m=0.5)
            assert visible_unknown_area(grid, only_box, goal, 5.0, reach_m=0.5) == want
            ready = tiled.ready(r0, r1, c0, c1)
            assert visible_unknown_area(grid, ready, goal, 5.0, reach_m=0.5) == want
