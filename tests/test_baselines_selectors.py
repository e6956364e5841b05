"""The gain and random selectors for the paper's loop."""

from __future__ import annotations

import numpy as np

from fakes.worlds import frontier
from vlmexplore.core.config import make_config
from vlmexplore.core.grid import OccupancyGrid
from vlmexplore.core.ports import DecisionContext, Pose
from vlmexplore.runner.registry import selector_factory

RES = 0.05


def ctx(dists: list[float], goals: list[tuple[float, float]], data: np.ndarray, seed: int = 0) -> DecisionContext:
    frontiers = [frontier(i, g, size=30) for i, g in enumerate(goals)]
    return DecisionContext(
        step=0, pose=Pose(2.5, 2.5, 0.0), grid=OccupancyGrid(data, RES), frontiers=frontiers,
        trajectory=np.zeros((0, 2)), scan_points=[], decision_points=[], blacklist=[], history=[],
        rng=np.random.default_rng(seed), robot_radius_m=0.18, capture=lambda i: np.zeros((1, 1, 3), np.uint8),
        path_distances=lambda: list(dists),
    )


def test_gain_prefers_more_unknown_per_metre() -> None:
    d = np.zeros((100, 100), np.int8)
    d[:, 80:] = -1  # a big unknown region on the right
    d[0:10, 0:10] = -1  # a small unknown pocket bottom-left
    sel = selector_factory("gain")(make_config(), np.random.default_rng(0), None)
    goals = [(0.6, 0.6), (3.9, 2.5)]  # pocket corner, big region edge
    # equal path lengths: the big region wins
    assert sel.choose(ctx([2.0, 2.0], goals, d)).index == 1
    # the big region 20x farther: the pocket wins (gain per metre)
    assert sel.choose(ctx([1.0, 20.0], goals, d)).index == 0
    # unreachable frontiers are never chosen while another is reachable
    assert sel.choose(ctx([float("inf"), 50.0], goals, d)).index == 1


def test_gain_radius_parameter() -> None:
    cfg = make_config("default", overrides=["gain={radius_m: 0.5}"])
    sel = selector_factory("gain")(cfg, np.random.default_rng(0), None)
    assert sel.radius_m == 0.5


def test_random_is_seeded_and_covers_all() -> None:
    d = np.zeros((20, 20), np.int8)
    sel = selector_factory("random")(make_config(), np.random.default_rng(0), None)
    goals = [(0.1 * i, 0.1) for i in range(4)]
    a = [sel.choose(ctx([1.0] * 4, goals, d, seed=7)).index for _ in range(1)]
    b = [sel.choose(ctx([1.0] * 4, goals, d, seed=7)).index for _ in range(1)]
    assert a == b
    c = ctx([1.0] * 4, goals, d, seed=1)
    picks = {sel.choose(c).index for _ in range(200)}
    assert picks == {0, 1, 2, 3}
