"""The windowed helpers of methods/common.py agree with brute force."""

import numpy as np

from vlmexplore.methods.common import distance_field, nearest_true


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


def test_distance_field_window_is_exact_inside_it():
    ok = np.ones((120, 160), bool)
    ok[:, 80] = False
    ok[100:, 80] = True  # a gap low down
    full = distance_field(ok, (10, 10), 0.05)
    win = distance_field(ok, (10, 10), 0.05, window=(0, 120, 0, 160))
    assert np.array_equal(np.isfinite(full), np.isfinite(win)) and np.allclose(full[np.isfinite(full)], win[np.isfinite(win)])
    part = distance_field(ok, (10, 10), 0.05, window=(0, 60, 0, 60))
    assert np.isinf(part[:, 60:]).all() and np.allclose(part[:60, :60], full[:60, :60])
