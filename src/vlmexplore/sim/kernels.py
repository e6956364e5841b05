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


@kernel
def cast_beams(blocked: Any, hp: int, wp: int, pad: int, flat_off: Any, t_enter: Any, side_of: Any, neg_x: Any,
               neg_y: Any, dirs: Any, base: int, start: int, px: float, py: float, ox: float, oy: float, ca: Any,
               sa: Any, x: float, y: float, res: float, reach_m: Any, range_min: float, map_lim: float,
               map_reach: Any, k: int) -> Any:
    """A noiseless depth scan from its beams' directions on: ``DepthScanner.cast`` after the
    angles (the same kernels and the same float operations, in one call). ``ox``, ``oy``: the
    sensor's offset from its cell's centre (cells); ``map_lim``: the mapper's range plus 1e-9.
    Returns the ranges (inf: no return), the end points, the hit and the crossed cells."""
    n = dirs.shape[0]
    length = flat_off.shape[1]
    first = first_blocked(blocked, flat_off, dirs, base, start)
    t_table = np.empty(n, dtype=np.float64)
    side = np.empty(n, dtype=np.int8)
    hr = np.empty(n, dtype=np.int64)
    hc = np.empty(n, dtype=np.int64)
    nx = np.empty(n, dtype=np.bool_)
    ny = np.empty(n, dtype=np.bool_)
    for i in range(n):
        if first[i] < 0:
            first[i] = length - 1  # cannot happen: the padding is blocked
        row = dirs[i]
        f = first[i]
        side[i] = side_of[row, f]
        hit = flat_off[row, f] + base
        hr[i] = hit // wp - pad
        hc[i] = hit % wp - pad
        nx[i] = neg_x[row]
        ny[i] = neg_y[row]
        t_table[i] = np.float64(t_enter[row, f]) - (ox * ca[i] + oy * sa[i])
    t_cells = face_distance(blocked, hp, wp, pad, px, py, ca, sa, hr, hc, side, nx, ny, t_table)
    ranges = np.empty(n, dtype=np.float64)
    map_ret = np.empty(n, dtype=np.bool_)
    end_xy = np.empty((n, 2), dtype=np.float64)
    n_open = 0
    for i in range(n):
        r = t_cells[i] * res
        ret = r <= reach_m[i] + 1e-9 and r >= range_min
        ranges[i] = r if ret else np.inf
        map_ret[i] = ret and r <= map_lim
        if not map_ret[i]:
            n_open += 1
        d = r if ret else reach_m[i]
        end_xy[i, 0] = x + d * ca[i]
        end_xy[i, 1] = y + d * sa[i]
    end = first.copy()
    if n_open:
        beams = np.empty(n_open, dtype=np.int64)
        reach = np.empty(n_open, dtype=map_reach.dtype)
        j = 0
        for i in range(n):
            if not map_ret[i]:
                beams[j] = i
                reach[j] = map_reach[i]
                j += 1
        got = entries_within(t_enter, dirs, beams, reach, k, first)
        for j in range(n_open):
            end[beams[j]] = got[j]
    miss, hits = scan_cells(flat_off, dirs, end, base, map_ret)
    return ranges, end_xy, hits, miss
