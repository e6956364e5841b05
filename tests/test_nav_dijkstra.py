"""The compiled search for whole-number path lengths (``nav/dijkstra.py``) gives libtcod's lengths."""

from __future__ import annotations

import numpy as np
import pytest
import tcod.path

from vlmexplore.nav import planner
from vlmexplore.nav.dijkstra import UNREACHED, UnitSearch
from vlmexplore.util import jit


def _maze(seed: int, h: int = 90, w: int = 130) -> np.ndarray:
    rng = np.random.default_rng(seed)
    ok = rng.random((h, w)) > 0.3
    ok[:, w // 2] = False  # a wall with two gaps: long detours
    ok[5:7, w // 2] = ok[h - 8, w // 2] = True
    ok[h // 3, :] = False
    ok[h // 3, 3] = True
    ok[h - 1, w - 12:] = False
    ok[h - 12:, w - 1] = False
    ok[h - 11:, w - 12] = False
    ok[h - 12, w - 12:] = False  # a closed box in the corner: unreachable
    return ok


def _libtcod(ok: np.ndarray, start: tuple[int, int], goals: list[tuple[int, int]], diag: int, card: int) -> list[int]:
    pf = tcod.path.Pathfinder(tcod.path.SimpleGraph(cost=ok.view(np.int8), cardinal=card, diagonal=diag))
    pf.add_root(start)
    pf.resolve()
    return [int(pf.distance[g]) for g in goals]


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize(("diag", "card"), [(3363, 2378), (99, 70)])
def test_lengths_goal_by_goal_equal_a_whole_libtcod_search(seed: int, diag: int, card: int) -> None:
    if not jit.enabled():
        pytest.skip("numba is not installed here")
    ok = _maze(seed)
    rng = np.random.default_rng(seed + 10)
    cells = np.argwhere(ok)
    start = tuple(int(v) for v in cells[rng.integers(len(cells))])
    goals = [tuple(int(v) for v in cells[i]) for i in rng.integers(len(cells), size=40)]
    goals += [(ok.shape[0] - 5, ok.shape[1] - 5), start]  # inside the closed box; the start itself
    ok[goals[-2]] = True
    search = UnitSearch.open(ok, start, diag, card)
    assert search is not None
    # asked in an order that turns the search back and forth, and some twice
    got = [search.length(g) for g in goals + goals[::3]]
    want = _libtcod(ok, start, goals + goals[::3], diag, card)
    assert got == want
    assert got[len(goals) - 2] == UNREACHED and got[len(goals) - 1] == 0
    assert sum(v != UNREACHED for v in got) > 30  # most goals are reachable: the test compares lengths


def test_planner_lengths_are_the_same_with_and_without_the_compiled_search() -> None:
    ok = _maze(4)
    cells = np.argwhere(ok)
    rng = np.random.default_rng(5)
    start = tuple(int(v) for v in cells[0])
    fresh = [tuple(int(v) for v in cells[i]) for i in rng.integers(len(cells), size=25)]
    ok_ends = [e for e in fresh if np.isfinite(planner.unit_reach(ok, start)[e])]
    assert len(ok_ends) > 10
    with jit.numpy_only():
        plain_costs, plain_reached = planner._unit_lengths(ok, start, ok_ends)  # type: ignore[misc]
    costs, reached = planner._unit_lengths(ok, start, ok_ends)  # type: ignore[misc]
    assert reached == plain_reached
    assert np.array_equal(costs, plain_costs)
