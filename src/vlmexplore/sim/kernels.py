"""Compiled loops of the sensing step (see ``util/jit.py``): the depth scan, the mapper update and
the coverage update, each the exact equal of the NumPy code in ``raycast``, ``depth``, ``mapper``
and ``coverage`` that runs without numba.

Those walk precomputed integer cell walks (``sim/raycast.py``) until the first blocked cell. In
NumPy that is a handful of array operations per call on arrays of a few hundred rows; most of the
time goes into the calls themselves and into testing cells past the first blocked one. The loops
below stop at the first blocked cell and touch each cell once, with the same integers and the same
float32 / float64 operations in the same order.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from vlmexplore.util.jit import kernel


@kernel
def first_blocked(blocked: Any, flat_off: Any, dirs: Any, base: int, start: int) -> Any:
    """Index along walk ``flat_off[dirs[i]]`` of its first blocked cell at or after ``start``; -1: none."""
    n = dirs.shape[0]
    length = flat_off.shape[1]
    first = np.full(n, -1, dtype=np.int64)
    for i in range(n):
        row = dirs[i]
        for j in range(start, length):
            if blocked[flat_off[row, j] + base]:
                first[i] = j
                break
    return first


@kernel
def face_distance(blocked: Any, hp: int, wp: int, pad: int, px: float, py: float, ca: Any, sa: Any,
                  hr: Any, hc: Any, side: Any, neg_x: Any, neg_y: Any, t_fallback: Any) -> Any:
    """``raycast.face_distance`` one beam at a time (same operations, same order)."""
    n = ca.shape[0]
    out = np.empty(n, dtype=np.float64)
    eps = 1e-3
    for i in range(n):
        if side[i] == 0:
            t = ((hc[i] + (1 if neg_x[i] else 0)) - px) / ca[i] if ca[i] != 0.0 else np.inf
        else:
            t = ((hr[i] + (1 if neg_y[i] else 0)) - py) / sa[i] if sa[i] != 0.0 else np.inf
        ok = np.isfinite(t) and t >= 0 and t < 1e6
        if not ok:
            t = t_fallback[i]
        if ok:
            for k in range(2):
                tt = t + eps if k == 0 else max(t - eps, 0.0)
                c = min(max(int(np.floor(px + tt * ca[i])) + pad, 0), wp - 1)
                r = min(max(int(np.floor(py + tt * sa[i])) + pad, 0), hp - 1)
                b = blocked[r * wp + c]
                if (k == 0 and not b) or (k == 1 and b):
                    ok = False
                    break
        out[i] = max(t if ok else t_fallback[i], 0.0)
    return out


@kernel
def scan_cells(flat_off: Any, dirs: Any, end: Any, base: int, map_ret: Any) -> Any:
    """The scan's crossed cells (entries before ``end`` of every walk) and its hit cells."""
    n = dirs.shape[0]
    total = 0
    n_hit = 0
    for i in range(n):
        total += end[i]
        if map_ret[i]:
            n_hit += 1
    miss = np.empty(total, dtype=np.int32)
    hits = np.empty(n_hit, dtype=np.int32)
    k = 0
    h = 0
    for i in range(n):
        row = dirs[i]
        for j in range(end[i]):
            miss[k] = flat_off[row, j] + base
            k += 1
        if map_ret[i]:
            hits[h] = flat_off[row, end[i]] + base
            h += 1
    return miss, hits


@kernel
def map_update(lo: Any, flat_map: Any, mark: Any, inside: Any, miss: Any, hits: Any, d_miss: Any,
               d_hit: Any, lo_min: Any, lo_max: Any, occ_thr: Any, free_thr: Any) -> bool:
    """One scan into the log-odds: each cell once, a hit over a miss; True when the map changed."""
    changed = False
    for i in range(hits.shape[0]):
        if inside[hits[i]]:
            mark[hits[i]] = 2
    for phase in range(2):
        cells = miss if phase == 0 else hits
        delta = d_miss if phase == 0 else d_hit
        want = 0 if phase == 0 else 2
        for i in range(cells.shape[0]):
            c = cells[i]
            if mark[c] != want:
                continue
            mark[c] = want + 1
            v = min(max(lo[c] + delta, lo_min), lo_max)
            lo[c] = v
            cls = np.int8(-1)
            if v > occ_thr:
                cls = np.int8(100)
            if v < free_thr:
                cls = np.int8(0)
            if flat_map[c] != cls:
                flat_map[c] = cls
                changed = True
    for i in range(miss.shape[0]):
        mark[miss[i]] = 0
    for i in range(hits.shape[0]):
        mark[hits[i]] = 0
    return changed


@kernel
def reveal(blocked: Any, flat_off: Any, rows: Any, base: int, start: int, inner: Any, skip: int,
           revealed: Any, nav: Any) -> int:
    """Reveal every walk's cells up to and including its first blocked one (tested from
    ``start``); the number of navigable cells revealed for the first time. ``inner`` holds the
    distinct cells of every walk's first ``skip`` entries (all open): those are revealed once
    and the walks are read from entry ``skip``."""
    count = 0
    for i in range(inner.shape[0]):
        c = inner[i] + base
        if not revealed[c]:
            revealed[c] = True
            if nav[c]:
                count += 1
    length = flat_off.shape[1]
    for i in range(rows.shape[0]):
        row = rows[i]
        for j in range(skip, length):
            c = flat_off[row, j] + base
            if not revealed[c]:
                revealed[c] = True
                if nav[c]:
                    count += 1
            if j >= start and blocked[c]:
                break
    return count


def _warm_entries() -> tuple[Any, ...]:
    t_enter = np.zeros((1, 1), np.float32)
    t_enter.setflags(write=False)  # as the ray table's
    return t_enter, np.zeros(1, np.int64), np.zeros(1, np.int64), np.ones(1, np.float32), 1, np.ones(1, np.int64)


@kernel(warm=_warm_entries)
def entries_within(t_enter: Any, dirs: Any, beams: Any, reach: Any, k: int, cap: Any) -> Any:
    """For each beam ``beams[i]``: how many of its walk's first ``k`` entries are entered
    nearer than ``reach[i]`` (entry distances grow along a walk), at most ``cap[beams[i]]``."""
    out = np.empty(beams.shape[0], dtype=np.int64)
    for i in range(beams.shape[0]):
        row = dirs[beams[i]]
        n = 0
        lim = reach[i]
        for j in range(k):
            if t_enter[row, j] < lim:
                n += 1
        out[i] = min(n, cap[beams[i]])
    return out
