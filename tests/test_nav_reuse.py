"""Costmaps patched from the previous build and planner searches kept on a costmap give the same
answers as building and searching from scratch."""

from __future__ import annotations

import math

import numpy as np
import pytest
from skimage.graph import MCP_Geometric

from vlmexplore.core.grid import OccupancyGrid
from vlmexplore.nav import costmap as costmap_mod
from vlmexplore.nav.costmap import Costmap
from vlmexplore.nav.planner import Planner


def _frozen(data: np.ndarray, res: float = 0.05) -> OccupancyGrid:
    d = data.copy()
    d.setflags(write=False)
    return OccupancyGrid(d, res)


def _room(h: int = 80, w: int = 120) -> np.ndarray:
    d = np.full((h, w), -1, np.int8)
    d[5:-5, 5:-5] = 0
    d[5, 5:-5] = d[-6, 5:-5] = 100
    d[5:-5, 5] = d[5:-5, -6] = 100
    return d


@pytest.mark.parametrize("zone_cost", [10.0, costmap_mod.LETHAL_ZONE_COST])
def test_patched_costmap_equals_a_build_from_scratch(zone_cost: float) -> None:
    rng = np.random.default_rng(3)
    d = _room()
    params = (0.18, 0.05, True, 2.0, zone_cost)
    Costmap.build(_frozen(d), *params)
    for _ in range(12):
        r, c = int(rng.integers(8, 70)), int(rng.integers(8, 110))
        d[r : r + 3, c : c + int(rng.integers(1, 6))] = rng.choice([-1, 0, 100])
        g = _frozen(d)
        patched = Costmap.build(g, *params)
        fresh = costmap_mod._from_scratch(g, params)
        assert np.array_equal(patched.clearance, fresh.clearance)
        assert np.array_equal(patched.traversable, fresh.traversable)
        assert np.array_equal(patched.cost, fresh.cost)
        assert np.array_equal(patched.comfortable, fresh.comfortable)


def test_same_read_only_grid_gives_the_same_costmap_and_an_editable_one_does_not() -> None:
    g = _frozen(_room())
    assert Costmap.build(g, 0.18) is Costmap.build(g, 0.18)
    assert Costmap.build(g, 0.18) is not Costmap.build(g, 0.2)
    editable = OccupancyGrid(_room(), 0.05)
    first = Costmap.build(editable, 0.18)
    editable.data[40, 20:100] = 100  # a wall drawn after the first build is seen by the second
    second = Costmap.build(editable, 0.18)
    assert first is not second
    assert not second.traversable[40, 60] and first.traversable[40, 60]


def test_unreachable_goal_does_not_change_the_lengths_to_the_others() -> None:
    d = _room()
    d[5:-5, 60] = 100  # a wall splits the room in two
    g = _frozen(d)
    cm = Costmap.build(g, 0.18, cost_near_wall=0.0)
    pl = Planner(cm)
    start = g.cell_to_world(40, 20)
    near, far, beyond = g.cell_to_world(20, 30), g.cell_to_world(60, 50), g.cell_to_world(40, 100)
    got = Planner(Costmap.build(_frozen(d), 0.18, cost_near_wall=0.0)).path_lengths(start, [near, beyond, far], 0.1)
    alone = pl.path_lengths(start, [near, far], 0.1)
    assert math.isinf(got[1])
    assert got[0] == alone[0] and got[2] == alone[1]
    # the same as one plain Dijkstra over the whole map (whole-number weights: to 1e-6)
    mcp = MCP_Geometric(np.where(cm.traversable, 1.0, np.inf), fully_connected=True)
    costs, _ = mcp.find_costs([(40, 20)])
    assert math.isclose(got[2], costs[60, 50] * 0.05, rel_tol=1e-6)


def test_path_lengths_match_mcp_on_a_cluttered_map() -> None:
    rng = np.random.default_rng(7)
    d = _room(120, 160)
    for _ in range(60):
        r, c = int(rng.integers(8, 110)), int(rng.integers(8, 150))
        d[r : r + int(rng.integers(1, 4)), c : c + int(rng.integers(1, 20))] = 100
    g = _frozen(d)
    cm = Costmap.build(g, 0.18, cost_near_wall=0.0)
    free = np.argwhere(cm.traversable)
    start = tuple(int(v) for v in free[len(free) // 2])
    goals = [tuple(int(v) for v in free[i]) for i in rng.integers(0, len(free), 12)]
    got = Planner(cm).path_lengths(g.cell_to_world(*start), [g.cell_to_world(*e) for e in goals], 0.01)
    mcp = MCP_Geometric(np.where(cm.traversable, 1.0, np.inf), fully_connected=True)
    costs, _ = mcp.find_costs([start])
    for e, v in zip(goals, got, strict=True):
        want = float(costs[e]) * 0.05
        assert (math.isinf(v) and math.isinf(want)) or math.isclose(v, want, rel_tol=1e-6)


def test_kept_search_answers_a_later_question_for_fewer_goals() -> None:
    g = _frozen(_room())
    cm = Costmap.build(g, 0.18)
    start = g.cell_to_world(40, 20)
    goals = [g.cell_to_world(20, 30), g.cell_to_world(60, 100), g.cell_to_world(40, 70)]
    all3 = Planner(cm).path_lengths(start, goals, 0.1)
    kept = dict(cm.searches)
    again = Planner(cm).path_lengths(start, goals[1:], 0.1)
    assert again == all3[1:]
    assert cm.searches.keys() == kept.keys()
    path = Planner(cm).plan(start, g.world_to_cell(*goals[1]))
    assert path is not None and math.dist(path[-1], goals[1]) < 0.05


def test_unit_lengths_and_reach_agree_with_the_whole_field() -> None:
    from vlmexplore.nav.gridops import distance_field
    from vlmexplore.nav.planner import unit_distance_field, unit_lengths, unit_reach

    rng = np.random.default_rng(11)
    ok = rng.random((90, 110)) > 0.25
    start = (45, 55)
    ok[start] = True
    window = (10, 80, 5, 100)
    want = distance_field(ok, start, 0.05, window)
    field = unit_distance_field(ok, start, 0.05, window)
    reach = unit_reach(ok, start, window)
    assert np.array_equal(np.isfinite(want), np.isfinite(field))
    assert np.array_equal(np.isfinite(want), np.isfinite(reach))
    fin = np.isfinite(want)
    assert np.allclose(field[fin], want[fin], rtol=1e-6, atol=0)
    targets = [tuple(int(v) for v in t) for t in rng.integers(0, 90, (15, 2))]
    got = unit_lengths(ok, start, targets, 0.05, reach, window)
    for t, v in zip(targets, got, strict=True):
        assert (math.isinf(v) and math.isinf(want[t])) or math.isclose(v, want[t], rel_tol=1e-6)


def test_tour_plan_is_the_same_with_its_viewpoints_kept() -> None:
    from vlmexplore.core.config import Config
    from vlmexplore.core.ports import Pose
    from vlmexplore.methods.tour import Tour

    d = _room(100, 140)
    d[40:60, 40:100] = -1  # an unknown block inside: frontiers around it
    d[80:95, 100:130] = -1
    g = _frozen(d)
    pose = Pose(*g.cell_to_world(20, 20), 0.0)
    tour = Tour(Config(), np.random.default_rng(0))
    first = tour.plan(g, pose)
    again = tour.plan(g, pose)
    fresh = Tour(Config(), np.random.default_rng(0)).plan(g, pose)
    assert first.order and [c.viewpoint for c in first.clusters] == [c.viewpoint for c in fresh.clusters]
    assert [c.viewpoint for c in again.clusters] == [c.viewpoint for c in fresh.clusters]
    assert again.order == fresh.order


def _cluttered(seed: int) -> tuple[OccupancyGrid, Costmap, list[tuple[float, float]], tuple[float, float]]:
    rng = np.random.default_rng(seed)
    d = _room(120, 160)
    for _ in range(60):
        r, c = int(rng.integers(8, 110)), int(rng.integers(8, 150))
        d[r : r + int(rng.integers(1, 4)), c : c + int(rng.integers(1, 20))] = 100
    d[5:60, 100] = 100  # a long wall: goals near in a straight line, far by path
    g = _frozen(d)
    cm = Costmap.build(g, 0.18, cost_near_wall=0.0)
    free = np.argwhere(cm.traversable)
    start = g.cell_to_world(*(int(v) for v in free[len(free) // 2]))
    goals = [g.cell_to_world(*(int(v) for v in free[i])) for i in rng.integers(0, len(free), 14)]
    return g, cm, goals, start


def _k_nearest(d: list[float], k: int, accept=None) -> list[int]:  # type: ignore[no-untyped-def]
    keep = [i for i in range(len(d)) if math.isfinite(d[i]) and (accept is None or accept(i, d[i]))]
    return sorted(keep, key=lambda i: d[i])[:k]


def test_nearest_lengths_give_the_k_nearest_by_path_and_exact_lengths() -> None:
    skipped = 0
    for seed in range(4):
        g, cm, goals, start = _cluttered(seed)
        full = Planner(cm).path_lengths(start, goals, 0.1)
        for k in (1, 3, 5):
            cm.searches.clear()
            got = Planner(cm).nearest_lengths(start, goals, 0.1, k=k)
            assert _k_nearest(got, k) == _k_nearest(full, k)
            kth = full[_k_nearest(full, k)[-1]]
            for v, want in zip(got, full, strict=True):
                if math.isnan(v):  # not searched: only goals farther than the k-th
                    skipped += 1
                    assert want > kth
                else:
                    assert v == want or (math.isinf(v) and math.isinf(want))
    assert skipped > 0  # it does stop early: far goals are left unsearched


def test_nearest_lengths_with_a_test_of_worth_keep_what_the_full_search_keeps() -> None:
    for seed in range(4):
        g, cm, goals, start = _cluttered(seed)
        area = np.random.default_rng(seed).uniform(0.0, 6.0, len(goals))

        def worth(i: int, d: float, area: np.ndarray = area) -> bool:  # a longer drive asks for more
            return bool(area[i] >= 0.25 * max(1.0, d))

        full = Planner(cm).path_lengths(start, goals, 0.1)
        cm.searches.clear()  # (the same grid gives the same costmap: no kept search may answer)
        got = Planner(cm).nearest_lengths(start, goals, 0.1, k=2, accept=worth)
        assert any(math.isnan(v) for v in got)
        assert _k_nearest(got, 2, worth) == _k_nearest(full, 2, worth)


def test_a_kept_search_that_stopped_early_does_not_answer_for_goals_it_left() -> None:
    g, cm, goals, start = _cluttered(1)
    pl = Planner(cm)
    part = pl.nearest_lengths(start, goals, 0.1, k=1)
    assert any(math.isnan(v) for v in part)
    later = pl.path_lengths(start, goals, 0.1)
    cm.searches.clear()
    fresh = Planner(cm).path_lengths(start, goals, 0.1)
    assert later == fresh and all(not math.isnan(v) for v in later)


def test_path_lengths_without_whole_number_weights_fall_back_to_mcp(monkeypatch: pytest.MonkeyPatch) -> None:
    from vlmexplore.nav import planner as planner_mod

    g, cm, goals, start = _cluttered(7)
    exact = Planner(cm).path_lengths(start, goals, 0.1)
    cm.searches.clear()
    monkeypatch.setattr(planner_mod, "SQRT2_CONVERGENTS", ())  # no weights fit: MCP on the uniform costs
    fallback = Planner(cm).path_lengths(start, goals, 0.1)
    assert sum(math.isfinite(v) for v in exact) >= 3
    for a, b in zip(exact, fallback, strict=True):
        assert (math.isinf(a) and math.isinf(b)) or abs(a - b) <= 1e-7 * max(1.0, a)
