"""The coverage tracker's shortcut (the open part of every walk taken from a precomputed set) and
the depth scan read only as far as the mapper needs give what the plain walks give."""

from __future__ import annotations

import math

import numpy as np

from vlmexplore.sim.coverage import CoverageTracker
from vlmexplore.sim.raycast import PaddedGrid, first_blocked, ragged_prefix


def _world(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    blocked = np.zeros((160, 200), bool)
    blocked[[0, -1], :] = True
    blocked[:, [0, -1]] = True
    for _ in range(40):
        r, c = int(rng.integers(1, 150)), int(rng.integers(1, 190))
        blocked[r : r + int(rng.integers(1, 4)), c : c + int(rng.integers(1, 30))] = True
    return blocked


def test_coverage_tracker_matches_the_plain_walks() -> None:
    blocked = _world(5)
    nav = ~blocked
    res, radius = 0.05, 3.0
    pad = int(math.ceil(radius / res)) + 4
    padded = PaddedGrid(blocked, pad)
    tracker = CoverageTracker(padded, res, (0.0, 0.0, 0.0), nav, radius, 360.0)
    ref = np.zeros(padded.hp * padded.wp, bool)
    rng = np.random.default_rng(1)
    free = np.argwhere(nav)
    for r, c in free[rng.integers(0, len(free), 40)]:
        tracker.update((c + 0.5) * res, (r + 0.5) * res, 0.0)
        base = padded.flat(int(r), int(c))
        first = first_blocked(padded.blocked, tracker.flat_off, None, base)
        first = np.where(first < 0, tracker.flat_off.shape[1] - 1, first)
        ref[ragged_prefix(tracker.flat_off, first + 1) + np.int32(base)] = True
        mask = ref.reshape(padded.hp, padded.wp)[pad : pad + blocked.shape[0], pad : pad + blocked.shape[1]]
        assert np.array_equal(tracker.revealed_mask(), mask)
        assert tracker.nav_revealed == int((mask & nav).sum())


def test_ragged_prefix_skips_the_first_entries() -> None:
    off = np.arange(30, dtype=np.int32).reshape(3, 10)
    got = ragged_prefix(off, np.array([4, 10, 2]), skip=2)
    assert got.tolist() == [2, 3, 12, 13, 14, 15, 16, 17, 18, 19]
