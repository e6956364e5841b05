"""The baselines' progress watch: goals pursued without the map growing or the robot nearing them."""

from __future__ import annotations

import numpy as np

from vlmexplore.core.grid import OccupancyGrid
from vlmexplore.core.ports import Pose
from vlmexplore.methods.base import ProgressWatch

RES = 0.05


def known(cols: int) -> OccupancyGrid:
    """A 10 m square map, its first ``cols`` columns known."""
    d = np.full((200, 200), -1, np.int8)
    d[:, :cols] = 0
    return OccupancyGrid(d, RES)


A, B = (2.0, 5.0), (8.0, 5.0)


def test_swapping_between_two_goals_without_reaching_either_gives_them_up_one_at_a_time() -> None:
    w = ProgressWatch(60.0)
    g = known(100)
    w.start(0.0, g)
    here = Pose(5.0, 5.0, 0.0)
    dropped: list[tuple[float, tuple[float, float]]] = []
    t = 0.0
    while len(dropped) < 2 and t < 300.0:
        t += 3.0
        target = A if int(t) % 2 else B
        dropped += [(t, p) for p in w.update(t, g, here, target)]
    # the goal pursued when the timeout ran out, then the other one a timeout later
    assert len(dropped) == 2 and {dropped[0][1], dropped[1][1]} == {A, B}
    assert 60.0 < dropped[0][0] <= 66.0 and 120.0 < dropped[1][0] <= 132.0


def test_a_growing_map_or_a_nearing_robot_is_progress() -> None:
    w = ProgressWatch(60.0)
    w.start(0.0, known(100))
    for i in range(1, 60):  # the map grows by 0.5 m^2 every 3 s
        assert w.update(3.0 * i, known(100 + i), Pose(5.0, 5.0, 0.0), A) == []
    w = ProgressWatch(60.0)
    g = known(100)
    w.start(0.0, g)
    for i in range(1, 60):  # a long drive through known space toward A: 0.12 m nearer every 3 s
        assert w.update(3.0 * i, g, Pose(9.9 - 0.12 * i, 5.0, 0.0), A) == []
    # the robot then stands still: after the timeout A is given up, once
    assert w.update(300.0, g, Pose(9.9 - 0.12 * 59, 5.0, 0.0), A) == [A]
    assert w.update(303.0, g, Pose(9.9 - 0.12 * 59, 5.0, 0.0), A) == []


def test_switched_off_it_never_gives_up() -> None:
    w = ProgressWatch(0.0)
    g = known(100)
    w.start(0.0, g)
    assert all(w.update(float(t), g, Pose(5.0, 5.0, 0.0), A) == [] for t in range(0, 5000, 10))


def test_nearness_counts_again_once_the_map_has_grown() -> None:
    # the robot once stood next to A; after the map grew elsewhere it drives back toward A from
    # far away: that approach is progress although it never gets as near as before
    w = ProgressWatch(60.0)
    w.start(0.0, known(100))
    w.update(1.0, known(100), Pose(2.5, 5.0, 0.0), A)
    w.update(2.0, known(100), Pose(2.1, 5.0, 0.0), A)
    w.update(10.0, known(120), Pose(9.5, 5.0, 0.0), B)  # the map grew
    t, dropped = 10.0, []
    for i in range(1, 25):  # back toward A from 9.5 m: 0.3 m nearer every 3 s, never nearer than 2.1 m
        t += 3.0
        dropped += w.update(t, known(120), Pose(9.5 - 0.3 * i, 5.0, 0.0), A)
    assert dropped == []


def test_the_map_not_growing_for_stale_s_is_stale_however_the_robot_nears_its_goals() -> None:
    w = ProgressWatch(60.0, stale_s=300.0)
    w.start(0.0, known(100))
    for i in range(1, 50):  # the map grows by 0.5 m^2 every 3 s: never stale
        assert not w.stale(3.0 * i, known(100 + i))
    g = known(149)
    for i in range(1, 100):  # then it stops growing; the robot nears one goal after another, 0.3 m a look
        t = 147.0 + 3.0 * i
        w.update(t, g, Pose(5.0, 9.9 - 0.3 * (i % 10), 0.0), (5.0, 0.5) if (i // 10) % 2 else (4.0, 0.5))
        assert not w.stale(t, g)
    assert w.stale(147.0 + 300.0, g)
    assert not ProgressWatch(60.0, stale_s=0.0).stale(1e6, g)  # 0 switches it off
