import math

import numpy as np
import pytest

from vlmexplore.core.config import FrontierConfig
from vlmexplore.core.frontiers import detect_frontiers, filter_frontiers, find_frontiers, frontier_mask
from vlmexplore.core.grid import OccupancyGrid
from vlmexplore.core.memory import Blacklist


def grid_from(data, res=0.05):
    return OccupancyGrid(np.asarray(data, dtype=np.int8), res, (0.0, 0.0, 0.0))


def test_frontier_cell_is_free_with_unknown_in_3x3():
    d = np.zeros((5, 5), np.int8)
    d[0, 0] = -1  # unknown corner: only diagonal neighbour (1, 1) and (0,1), (1,0) see it
    m = frontier_mask(grid_from(d)) > 0
    assert m[0, 1] and m[1, 0] and m[1, 1]  # 8-connected: the diagonal counts
    assert not m[0, 0]  # unknown itself is not a frontier (the paper marks free cells)
    assert not m[2, 2] and not m[0, 2]
    assert m.sum() == 3


def test_occupied_cells_are_never_frontiers():
    d = np.zeros((5, 5), np.int8)
    d[:, 2] = 100
    d[:, 3:] = -1
    m = frontier_mask(grid_from(d)) > 0
    assert not m.any()  # a wall separates free from unknown


def _strip(length_cells, rows=60, cols=80):
    """Free area on the left, unknown on the right; the frontier column has ``length_cells`` cells."""
    d = np.full((rows, cols), 100, np.int8)
    r0 = 10
    d[r0:r0 + length_cells, 5:40] = 0
    d[r0:r0 + length_cells, 40:60] = -1
    return d


@pytest.mark.parametrize("length,kept", [(12, True), (11, False), (9, False), (30, True)])
def test_twenty_point_rule(length, kept):
    # A straight one-cell-wide frontier of L cells gives a closed contour of 2(L-1) points:
    # 11 cells -> 20 points (dropped: 20 or fewer), 12 cells -> 22 points (kept).
    g = grid_from(_strip(length))
    raw_all = detect_frontiers(g, min_contour_points=0)
    assert len(raw_all) == 1
    n = raw_all[0].size
    kept_now = bool(detect_frontiers(g, min_contour_points=20))
    assert kept_now == (n > 20)
    assert kept_now == kept


def test_goal_is_snapped_onto_a_curved_frontier():
    # A free disc inside unknown: the frontier is a ring, its centroid is the disc centre (off it).
    d = np.full((101, 101), -1, np.int8)
    yy, xx = np.mgrid[:101, :101]
    d[(yy - 50) ** 2 + (xx - 50) ** 2 <= 30 ** 2] = 0
    g = grid_from(d, 0.05)
    (f,) = detect_frontiers(g, 20, snap=True)
    cx, cy = f.centroid
    assert math.hypot(cx - 2.525, cy - 2.525) < 0.1  # the centroid is the centre of the disc
    gx, gy = f.goal
    assert abs(math.hypot(gx - 2.525, gy - 2.525) - 1.5) < 0.1  # the goal lies on the ring
    r, c = g.world_to_cell(gx, gy)
    assert frontier_mask(g)[r, c] > 0
    (f2,) = detect_frontiers(g, 20, snap=False)
    assert f2.goal == f2.centroid


def _many_frontiers():
    # Free room 0..10 m with 8 unknown pockets on a ring; each pocket gives one frontier.
    res = 0.05
    d = np.zeros((200, 200), np.int8)
    centres = []
    for k in range(8):
        a = 2 * math.pi * k / 8
        dist = 1.0 + 0.5 * k  # 1.0, 1.5, ..., 4.5 m from the centre
        cx, cy = 5 + dist * math.cos(a), 5 + dist * math.sin(a)
        r, c = int(cy / res), int(cx / res)
        d[r - 4:r + 4, c - 4:c + 4] = -1
        centres.append((cx, cy, dist))
    return grid_from(d, res), centres


def test_filter_radius_nearest_first_and_at_most_five():
    g, centres = _many_frontiers()
    raw = detect_frontiers(g, 20)
    assert len(raw) == 8
    out = filter_frontiers(raw, 5.0, 5.0, max_distance_m=3.0, max_frontiers=5)
    assert len(out) == 5  # 1.0 .. 3.0 m lie within 3 m (five of them)
    dists = [f.distance_m for f in out]
    assert dists == sorted(dists)
    assert all(d <= 3.0 for d in dists)
    assert [f.index for f in out] == list(range(5))
    out3 = filter_frontiers(raw, 5.0, 5.0, max_distance_m=3.0, max_frontiers=3)
    assert [f.goal for f in out3] == [f.goal for f in out[:3]]
    out_far = filter_frontiers(raw, 5.0, 5.0, max_distance_m=10.0, max_frontiers=10)
    assert len(out_far) == 8


def test_blacklisted_frontiers_are_skipped_before_the_limit():
    g, _ = _many_frontiers()
    raw = detect_frontiers(g, 20)
    first = filter_frontiers(raw, 5.0, 5.0, 3.0, 5)
    bl = Blacklist(radius_m=0.3)
    bl.add(first[0].goal)
    out = filter_frontiers(raw, 5.0, 5.0, 3.0, 5, bl.contains)
    assert first[0].goal not in [f.goal for f in out]
    assert out[0].goal == first[1].goal
    assert len(out) == 4  # only five lie within 3 m; one is blacklisted


def test_find_frontiers_uses_config():
    g, _ = _many_frontiers()
    cands, raw = find_frontiers(g, 5.0, 5.0, FrontierConfig(max_distance_m=2.0, max_frontiers=5))
    assert len(raw) == 8 and len(cands) == 3  # 1.0, 1.5, 2.0 m


def test_empty_map_has_no_frontiers():
    assert detect_frontiers(grid_from(np.zeros((20, 20), np.int8))) == []
    assert detect_frontiers(grid_from(np.full((20, 20), -1, np.int8))) == []


def test_distance_to_nearest_point_admits_a_frontier_whose_goal_is_far():
    # A long straight frontier starting 1 m from the robot and running away from it.
    d = np.full((100, 200), -1, np.int8)
    d[40:60, 0:150] = 0  # a free corridor, unknown above and below and beyond its end
    g = grid_from(d, 0.05)
    raw = detect_frontiers(g, 20)
    assert raw
    x, y = 0.5, 2.5
    far = [f for f in raw if math.hypot(f.goal[0] - x, f.goal[1] - y) > 3.0]
    assert far  # some frontier's goal lies beyond 3 m ...
    by_goal = filter_frontiers(raw, x, y, 3.0, 5, distance_to="goal")
    by_near = filter_frontiers(raw, x, y, 3.0, 5, distance_to="nearest_point")
    assert len(by_near) > len(by_goal)  # ... but its nearest point lies within it
    assert all(f.distance_m <= 3.0 for f in by_near)
    with pytest.raises(ValueError):
        filter_frontiers(raw, x, y, distance_to="middle")


def _key(found):
    return [(f.goal, f.centroid, f.size, f.points.tobytes()) for f in found]


def test_a_read_only_snapshot_is_searched_once_an_editable_map_every_time(monkeypatch):
    import vlmexplore.core.frontiers as frontiers

    data = np.full((60, 80), -1, np.int8)
    data[10:50, 10:40] = 0
    frozen = data.copy()
    frozen.setflags(write=False)
    snap = OccupancyGrid(frozen, 0.05)
    searched = []
    real = frontiers._detect
    monkeypatch.setattr(frontiers, "_detect", lambda *a: searched.append(1) or real(*a))
    first = _key(detect_frontiers(snap, 20))
    again = _key(detect_frontiers(snap, 20))
    assert len(searched) == 1 and first == again and first
    assert _key(detect_frontiers(snap, 5)) == _key(real(snap, 5, True, False)) and len(searched) == 2  # other parameters
    editable = OccupancyGrid(data, 0.05)
    assert _key(detect_frontiers(editable, 20)) == first
    data[10:50, 40:60] = 0  # the map grows: its frontiers move
    moved = _key(detect_frontiers(editable, 20))
    assert len(searched) == 4 and moved != first
    assert moved == _key(detect_frontiers(OccupancyGrid(data.copy(), 0.05), 20))
