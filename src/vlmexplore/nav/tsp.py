"""Open travelling-salesman tours: the order in which to visit points from a fixed start.

``solve_open_tour(cost)`` takes a square matrix of costs between nodes (node 0 is the start) and
returns the visiting order of an open path from node 0 (no return). It uses FUEL's depot trick,
every edge back to the start costs 0, so that the closed-tour solver LKH (through ``elkai``)
solves the open problem; a nearest-neighbour tour improved by 2-opt is the fallback, and up to 8
nodes are solved exactly. Used by the ``tour`` baseline and by the oracle.
"""

from __future__ import annotations

import itertools
import math

import numpy as np


def tour_cost(order: list[int], cost: np.ndarray) -> float:
    """Cost of visiting the nodes in ``order`` (an open path: no return to the first)."""
    return float(sum(cost[a, b] for a, b in zip(order[:-1], order[1:], strict=False)))


def solve_open_tour(cost: np.ndarray, solver: str = "elkai", runs: int = 5) -> list[int]:
    """Order of nodes 1..n-1 visited from node 0 (an open path): the ATSP with zero cost back to 0.

    ``cost[i, j]`` is the cost of going from i to j. Returns [0, ...] without the return to 0.
    """
    n = len(cost)
    if n <= 1:
        return [0]
    if n == 2:
        return [0, 1]
    big = float(np.nanmax(np.where(np.isfinite(cost), cost, np.nan))) if np.isfinite(cost).any() else 1.0
    c = np.where(np.isfinite(cost), cost, 1e3 * (big + 1.0))
    c = c.copy()
    c[:, 0] = 0.0  # the depot trick
    np.fill_diagonal(c, 0.0)
    if n <= 8:
        return _brute_force(c)
    order: list[int] | None = None
    if solver == "elkai":
        try:
            import elkai

            scale = 1000.0 / max(1e-9, float(c.max())) if c.max() > 0 else 1.0
            mat = np.rint(c * scale * 1000.0).astype(np.int64).tolist()
            tour = elkai.DistanceMatrix(mat).solve_tsp(runs=runs)
            if tour and tour[-1] == tour[0]:
                tour = tour[:-1]
            k = tour.index(0)
            order = tour[k:] + tour[:k]
        except Exception:  # noqa: BLE001 - any solver failure falls back to the heuristic
            order = None
    if order is None or sorted(order) != list(range(n)):
        return _two_opt(_nearest_neighbour(c), c)
    return order


def _brute_force(c: np.ndarray) -> list[int]:
    n = len(c)
    best, best_cost = None, math.inf
    for perm in itertools.permutations(range(1, n)):
        order = [0, *perm]
        v = tour_cost(order, c)
        if v < best_cost - 1e-12:
            best, best_cost = order, v
    assert best is not None
    return best


def _nearest_neighbour(c: np.ndarray) -> list[int]:
    n = len(c)
    order = [0]
    left = set(range(1, n))
    while left:
        last = order[-1]
        nxt = min(left, key=lambda j: (c[last, j], j))
        order.append(nxt)
        left.remove(nxt)
    return order


def _two_opt(order: list[int], c: np.ndarray, max_rounds: int = 50) -> list[int]:
    """2-opt on an open path with fixed start (segment reversal; costs may be asymmetric)."""
    best = list(order)
    best_cost = tour_cost(best, c)
    for _ in range(max_rounds):
        improved = False
        for i in range(1, len(best) - 1):
            for j in range(i + 1, len(best)):
                cand = best[:i] + best[i : j + 1][::-1] + best[j + 1 :]
                v = tour_cost(cand, c)
                if v < best_cost - 1e-12:
                    best, best_cost, improved = cand, v, True
        if not improved:
            break
    return best
