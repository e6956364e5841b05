"""Whole-number 8-connected path lengths from one start, settled goal by goal (compiled).

The planner's uniform path lengths (every passable cell costs 1, a diagonal step sqrt(2), counted
in the whole-number weights of a convergent of sqrt(2): ``nav/planner.py``) are the exact
shortest sums of those weights, so any exact search gives the same integers. libtcod answers a
question with up to ten goals by A*, which rebuilds its frontier for every new goal; on a
large window (the warehouse: half a million passable cells, four to nine goals) that costs
0.05 to 0.13 s a question. :class:`UnitSearch` is one Dijkstra kept between goals (a binary heap
of packed ``distance * cells + index`` keys, with lazy deletion): each goal's search goes on
from where the last one stopped, and a goal it already settled costs nothing. Without numba
(``util/jit.py``) libtcod runs, with the same lengths.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from vlmexplore.util.jit import kernel

UNREACHED = np.iinfo(np.int32).max  # the length of a goal no path reaches (libtcod's own value)


@kernel
def octile(dr: int, dc: int, diag: int, card: int) -> int:
    """The length of a free 8-connected walk of ``dr`` rows and ``dc`` columns (no path is shorter)."""
    lo = min(dr, dc)
    return card * (max(dr, dc) - lo) + diag * lo


def _warm() -> tuple[Any, ...]:
    return (np.ones((3, 3), np.bool_), np.full(9, UNREACHED, np.int64), np.zeros(9, np.bool_),
            np.zeros(4, np.int64), 1, 8, 3, 2, True)


@kernel(warm=_warm)
def settle(passable: Any, dist: Any, closed: Any, heap: Any, size: int, goal: int, diag: int, card: int,
           retarget: bool) -> Any:
    """A* over the True cells of ``passable`` toward flat cell ``goal`` (octile heuristic in the
    same weights: consistent, so every closed cell holds its exact length), going on from the
    state ``dist``, ``closed`` and ``heap`` (``size`` packed ``f * cells + cell`` keys) that
    earlier goals left; ``retarget``: the heap's keys are first recomputed for this goal. Stops
    once the goal is closed or the heap is empty; returns the heap (grown when full) and its size."""
    h, w = passable.shape
    n = h * w
    flat = passable.ravel()
    gr = goal // w
    gc = goal - gr * w
    if retarget:
        m = 0
        for k in range(size):
            cell = heap[k] % n
            if closed[cell]:
                continue
            r = cell // w
            heap[m] = (dist[cell] + octile(abs(r - gr), abs(cell - r * w - gc), diag, card)) * n + cell
            m += 1
        size = m
        heap[:size].sort()  # a sorted array is a heap
    while size > 0 and not closed[goal]:
        top = heap[0]
        size -= 1
        last = heap[size]
        i = 0
        while True:
            child = 2 * i + 1
            if child >= size:
                break
            if child + 1 < size and heap[child + 1] < heap[child]:
                child += 1
            if heap[child] >= last:
                break
            heap[i] = heap[child]
            i = child
        if size > 0:
            heap[i] = last
        f = top // n
        cell = top - f * n
        if closed[cell]:
            continue
        r = cell // w
        c = cell - r * w
        d = dist[cell]
        if f > d + octile(abs(r - gr), abs(c - gc), diag, card):
            continue  # stale: the cell was reached more cheaply since
        closed[cell] = True
        for dr in range(-1, 2):
            rr = r + dr
            if rr < 0 or rr >= h:
                continue
            for dc in range(-1, 2):
                cc = c + dc
                if (dr == 0 and dc == 0) or cc < 0 or cc >= w:
                    continue
                nb = rr * w + cc
                if not flat[nb] or closed[nb]:
                    continue
                nd = d + (card if dr == 0 or dc == 0 else diag)
                if nd >= dist[nb]:
                    continue
                dist[nb] = nd
                if size == heap.shape[0]:
                    grown = np.empty(2 * heap.shape[0], np.int64)
                    grown[:size] = heap[:size]
                    heap = grown
                key = (nd + octile(abs(rr - gr), abs(cc - gc), diag, card)) * n + nb
                j = size
                size += 1
                while j > 0:
                    parent = (j - 1) // 2
                    if heap[parent] <= key:
                        break
                    heap[j] = heap[parent]
                    j = parent
                heap[j] = key
    return heap, size


class UnitSearch:
    """Exact whole-number lengths from ``start`` over ``passable`` (step weights ``card``,
    ``diag``), one goal at a time (:meth:`length`); None from :meth:`open` without numba."""

    def __init__(self, fn: Any, passable: np.ndarray, start: tuple[int, int], diag: int, card: int) -> None:
        self.fn = fn
        self.passable = np.ascontiguousarray(passable, dtype=np.bool_)
        h, w = passable.shape
        self.w = w
        self.diag, self.card = diag, card
        self.dist = np.full(h * w, UNREACHED, np.int64)
        self.closed = np.zeros(h * w, np.bool_)
        self.heap = np.empty(max(64, (h * w) // 16), np.int64)
        self.goal = -1
        s = start[0] * w + start[1]
        self.dist[s] = 0
        self.heap[0] = s  # distance 0: the key is the cell
        self.size = 1

    @classmethod
    def open(cls, passable: np.ndarray, start: tuple[int, int], diag: int, card: int) -> UnitSearch | None:
        fn = settle.compiled()
        return None if fn is None else cls(fn, passable, start, diag, card)

    def length(self, goal: tuple[int, int]) -> int:
        """The goal's length in whole-number units (``UNREACHED`` when no path reaches it)."""
        g = goal[0] * self.w + goal[1]
        if not self.closed[g]:
            self.heap, self.size = self.fn(self.passable, self.dist, self.closed, self.heap, self.size, g,
                                           self.diag, self.card, self.goal >= 0)
            self.goal = g
        return int(self.dist[g]) if self.closed[g] else int(UNREACHED)
