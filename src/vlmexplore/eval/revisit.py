"""The paper's path-revisit histogram (Section IV, Figures 8 and 10).

The paper: resample the 2D trajectory every 10 cm; for each point, look for *earlier* points
within 5 cm, "excluding the immediate preceding points of the current path segment"; the point's
revisit count is one plus the largest count among those neighbours, or zero when there are none.

How "the immediate preceding points of the current path segment" is read here
--------------------------------------------------------------------------------
Walk back along the resampled path from point ``i``: ``i-1, i-2, ...``. The points just before
``i`` are the maximal contiguous run of those that all stay inside a neighbourhood of radius
``exclude_radius_m`` (default 1.5 x the spacing, 15 cm) around point ``i``; the run ends at the
first earlier point outside it. Those points are the path that *leads into* point ``i`` without
ever having left its neighbourhood, so they are the current segment, not a revisit. A neighbour
within 5 cm only counts when the path left the 15 cm neighbourhood and then came back.

Consequences, each tested:

- a straight line, or any path that never returns: all zeros;
- an out-and-back: the return counts 1 (the one or two points at the apex of the U-turn, whose
  only neighbours are the points leading into it, count 0);
- a loop driven twice: the second lap counts 1, a third lap 2;
- turning in place or inching along (pose noise of a few millimetres) adds no revisits: the
  path never leaves the neighbourhood, so every near point is "just before".

The 10 cm gap between the exclusion neighbourhood (15 cm) and the search radius (5 cm) is a
hysteresis: jitter cannot leave and re-enter it. Resampling is by arc length, so speed and the
logging rate do not matter; rows where the robot turned in place add no arc length.

Note the paper's numbers themselves: with points every 10 cm, a re-traversal of the same line is
found within 5 cm only if its resampled points fall within 5 cm of the earlier ones; a parallel
pass 4 cm to the side and 3 cm along the path is missed. The defaults are the paper's; both are
parameters.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

SPACING_M = 0.10  # the paper's resampling step
RADIUS_M = 0.05  # the paper's search radius


def resample_path(xy: np.ndarray, spacing_m: float = SPACING_M) -> np.ndarray:
    """Points every ``spacing_m`` of arc length along a polyline (N, 2), first point included.

    Consecutive duplicate points (turning in place) are dropped; a path shorter than the
    spacing gives its first point only; an empty path gives an empty (0, 2) array.
    """
    if spacing_m <= 0:
        raise ValueError("spacing_m must be positive")
    pts = np.asarray(xy, dtype=float).reshape(-1, 2)
    if len(pts) == 0:
        return np.zeros((0, 2))
    step = np.hypot(*np.diff(pts, axis=0).T)
    keep = np.concatenate([[True], step > 1e-12])
    pts = pts[keep]
    if len(pts) == 1:
        return pts.copy()
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
    n = int(np.floor(s[-1] / spacing_m + 1e-9)) + 1
    targets = np.arange(n) * spacing_m
    return np.column_stack([np.interp(targets, s, pts[:, 0]), np.interp(targets, s, pts[:, 1])])


def revisit_counts(
    xy: np.ndarray,
    spacing_m: float = SPACING_M,
    radius_m: float = RADIUS_M,
    exclude_radius_m: float | None = None,
    resample: bool = True,
) -> np.ndarray:
    """Revisit count of every resampled path point (int array, one per point).

    ``xy`` is the raw trajectory (N, 2); with ``resample=False`` it is taken as already
    resampled. ``exclude_radius_m`` (default ``1.5 * spacing_m``) is the neighbourhood that
    defines the points "just before" each point (see the module docstring).
    """
    pts = resample_path(xy, spacing_m) if resample else np.asarray(xy, dtype=float).reshape(-1, 2)
    n = len(pts)
    counts = np.zeros(n, dtype=np.int64)
    if n < 2:
        return counts
    excl = 1.5 * spacing_m if exclude_radius_m is None else float(exclude_radius_m)
    if excl < radius_m:
        raise ValueError("exclude_radius_m must be at least radius_m")
    tree = cKDTree(pts)
    near = tree.query_ball_point(pts, r=radius_m)
    # Distance of each point to its predecessor chain: computed lazily while walking back.
    for i in range(1, n):
        cand = [j for j in near[i] if j < i]
        if not cand:
            continue
        # Start of the run of points just before i (all within ``excl`` of point i).
        k = i - 1
        p = pts[i]
        while k >= 0 and (pts[k, 0] - p[0]) ** 2 + (pts[k, 1] - p[1]) ** 2 <= excl * excl:
            k -= 1
        # Points 0..k are "earlier"; k+1..i-1 are just before i.
        prior = [j for j in cand if j <= k]
        if prior:
            counts[i] = 1 + int(counts[prior].max())
    return counts


def revisit_histogram(counts: np.ndarray) -> np.ndarray:
    """Number of points with revisit count 0, 1, 2, ... (index = count)."""
    c = np.asarray(counts, dtype=np.int64)
    if c.size == 0:
        return np.zeros(1, dtype=np.int64)
    return np.bincount(c)
