import math

from vlmexplore.core.memory import Blacklist, DecisionPointList


def test_blacklist_true_radius():
    bl = Blacklist(radius_m=0.5)
    bl.add((1.0, 1.0))
    assert bl.contains((1.0, 1.0))
    assert bl.contains((1.3, 1.4))  # 0.5 m away exactly: inside (<=)
    assert not bl.contains((1.36, 1.36))  # 0.509 m: outside
    assert (1.2, 1.0) in bl
    # a true radius test, not an axis-aligned box: a corner point of the box is outside
    assert not bl.contains((1.45, 1.45))


def test_blacklist_grid_mode_is_the_papers_exact_key_match():
    bl = Blacklist(mode="grid")
    bl.add((1.0, 1.0))
    assert bl.contains((1.02, 0.98))  # same 0.15 m cell
    assert not bl.contains((1.2, 1.0))  # 0.2 m away: a different key, unlike the 0.5 m radius
    assert len(bl) == 1


def test_decision_points_nearest_first():
    dps = DecisionPointList()
    for p in [(0.0, 0.0), (5.0, 0.0), (2.0, 0.0), (-1.5, 0.0)]:
        dps.push(p)
    order = dps.by_distance(2.4, 0.0)
    assert order == [(2.0, 0.0), (0.0, 0.0), (5.0, 0.0), (-1.5, 0.0)]
    d = [math.hypot(q[0] - 2.4, q[1]) for q in order]
    assert d == sorted(d)
    dps.remove((2.0, 0.0))
    assert dps.by_distance(4.0, 0.0)[0] == (5.0, 0.0)
    assert len(dps) == 3 and bool(dps)
    for p in list(dps.points):
        dps.remove(p)
    assert not dps
