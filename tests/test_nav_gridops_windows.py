"""Searches on a window of the grid (nav/gridops.py) give the same answers as on the whole grid."""

import numpy as np

from vlmexplore.core.grid import FREE, OCCUPIED, UNKNOWN, OccupancyGrid
from vlmexplore.nav.gridops import distance_field, known_window, nearest_true

RES = 0.05


def test_nearest_true_matches_brute_force():
    rng = np.random.default_rng(5)
    for density in (0.0005, 0.01, 0.3):
        mask = rng.random((300, 500)) < density
        for _ in range(30):
            rc = (float(rng.uniform(0, 300)), float(rng.uniform(0, 500)))
            got = nearest_true(mask, rc)
            idx = np.argwhere(mask)
            d2 = (idx[:, 0] - rc[0]) ** 2 + (idx[:, 1] - rc[1]) ** 2
            assert got is not None
            assert (got[0] - rc[0]) ** 2 + (got[1] - rc[1]) ** 2 == d2.min()
    assert nearest_true(np.zeros((50, 50), bool), (10.0, 10.0)) is None


def _known_room() -> OccupancyGrid:
    """A 300 x 400 grid, unknown but for a free room (rows 80-199, cols 100-259) that a wall at
    column 180 splits, with a gap in rows 185-194."""
    data = np.full((300, 400), UNKNOWN, dtype=np.int8)
    data[80:200, 100:260] = FREE
    data[80:185, 180] = OCCUPIED
    data[195:200, 180] = OCCUPIED
    return OccupancyGrid(data, RES, (0.0, 0.0, 0.0))


def test_distance_field_on_the_known_window_equals_the_whole_grid_search():
    grid = _known_room()
    ok = grid.data == FREE  # every traversable cell lies in the known part
    window = known_window(grid, margin_m=0.5)
    assert window is not None
    r0, r1, c0, c1 = window
    assert (r1 - r0) * (c1 - c0) < grid.height * grid.width / 4  # far smaller than the grid
    for start in ((100, 120), (190, 250), (81, 179)):
        full = distance_field(ok, start, RES)
        win = distance_field(ok, start, RES, window=window)
        np.testing.assert_array_equal(np.isfinite(win), np.isfinite(full))
        np.testing.assert_allclose(win[np.isfinite(win)], full[np.isfinite(full)])
    # not a trivial field: the far side of the wall is reached through the gap, the long way round
    full = distance_field(ok, (100, 120), RES)
    assert np.isfinite(full[100, 200]) and full[100, 200] > 2 * (200 - 120) * RES


def test_distance_field_outside_a_smaller_window_is_unreached():
    ok = np.ones((120, 160), bool)
    ok[:, 80] = False
    ok[100:, 80] = True  # a gap low down
    full = distance_field(ok, (10, 10), RES)
    part = distance_field(ok, (10, 10), RES, window=(0, 60, 0, 60))
    assert np.isinf(part[:, 60:]).all() and np.isinf(part[60:, :]).all()
    np.testing.assert_allclose(part[:60, :60], full[:60, :60])
