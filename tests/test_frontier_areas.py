"""The new-area estimates kept across map snapshots (``methods/frontier_areas.py``) are the ones
computed afresh on every snapshot."""

from __future__ import annotations

import numpy as np

from vlmexplore.core.frontiers import visible_unknown_area
from vlmexplore.core.grid import FREE, OCCUPIED, UNKNOWN, OccupancyGrid
from vlmexplore.methods import frontier_areas
from vlmexplore.methods.frontier_areas import SightMemo
from vlmexplore.nav.gridops import TiledInflation, inflate

RES = 0.05
RADIUS = 0.18


def test_kept_estimates_equal_fresh_ones_while_the_map_changes_near_and_far(monkeypatch) -> None:
    rng = np.random.default_rng(7)
    data = np.full((240, 260), UNKNOWN, dtype=np.int8)
    data[20:220, 20:130] = FREE
    data[rng.random(data.shape) < 0.01] = OCCUPIED
    goals = [(x * RES, y * RES) for x, y in rng.integers(25, 215, size=(12, 2))]
    memo = SightMemo(2.0, 0.5, RADIUS)
    computed = []
    real = frontier_areas.visible_unknown_area

    def counting(*args: object, **kwargs: object) -> float:
        computed.append(1)
        return real(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(frontier_areas, "visible_unknown_area", counting)
    asked = 0
    for step in range(40):
        # a few cells change each snapshot: sometimes far from every goal, sometimes beside one
        r, c = (int(v) for v in rng.integers(0, 240, size=2))
        if step % 3 == 0:
            gx, gy = goals[step % len(goals)]
            r, c = int(gy / RES) + int(rng.integers(-45, 46)), int(gx / RES) + int(rng.integers(-45, 46))
        data[max(0, r):r + 3, max(0, c):c + 3] = rng.choice([UNKNOWN, FREE, OCCUPIED])
        frozen = data.copy()
        frozen.setflags(write=False)
        grid = OccupancyGrid(frozen, RES)
        tiles = TiledInflation(grid.data, OCCUPIED, RADIUS / RES)
        walls = inflate(grid.data == OCCUPIED, RADIUS / RES)
        for goal in goals:
            asked += 1
            assert memo.area(grid, tiles, goal) == visible_unknown_area(grid, walls, goal, 2.0, reach_m=0.5)
    assert 0 < len(computed) < asked  # some estimates were kept, some computed again
    assert any(memo.area(grid, tiles, g) > 0 for g in goals)  # the estimates are not all empty


def test_a_wall_just_outside_the_sight_box_that_grows_into_it_is_seen() -> None:
    data = np.full((200, 200), UNKNOWN, dtype=np.int8)
    gr, gc = 100, 60
    data[gr, gc + 10] = FREE  # the only place to stand: the reach (10 cells) east of the goal
    goal = ((gc + 0.5) * RES, (gr + 0.5) * RES)
    memo = SightMemo(2.0, 0.5, RADIUS)

    def snapshot() -> OccupancyGrid:
        frozen = data.copy()
        frozen.setflags(write=False)
        return OccupancyGrid(frozen, RES)

    before = snapshot()
    assert memo.area(before, TiledInflation(before.data, OCCUPIED, RADIUS / RES), goal) > 0
    data[gr - 2:gr + 3, gc + 52] = OCCUPIED  # outside the box (51 cells), its inflation reaches the rays' ends
    after = snapshot()
    fresh = visible_unknown_area(after, inflate(after.data == OCCUPIED, RADIUS / RES), goal, 2.0, reach_m=0.5)
    assert fresh < memo.area(before, TiledInflation(before.data, OCCUPIED, RADIUS / RES), goal)
    assert memo.area(after, TiledInflation(after.data, OCCUPIED, RADIUS / RES), goal) == fresh
