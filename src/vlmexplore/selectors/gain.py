"""The ``gain`` selector: information gain per metre of path.

For each candidate frontier, the unknown area (m^2) within ``radius_m`` of its goal point on the
current map, divided by the path length to it (``ctx.path_distances()``, floored at
``min_distance_m`` so that a frontier under the robot does not divide by zero). The classic
utility of Gonzalez-Banos & Latombe / Burgard et al. without the exponential; with it the VLM's
choice can be compared against a selector that also looks beyond proximity.

Parameters, the config's ``gain`` section (``--set gain.radius_m=...``): ``radius_m`` (default 2.0: what a 360-degree scan
at the goal would see of the unknown close behind the frontier), ``min_distance_m`` (0.5).
Unreachable frontiers (infinite path) score -inf; when none is reachable it falls back to the
Euclidean nearest (index 0), like ``nearest``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from vlmexplore.core.config import Config, ConfigError
from vlmexplore.core.ports import Choice, DecisionContext, DecisionRecord
from vlmexplore.nav.gridops import unknown_area_at


def gain_scores(ctx: DecisionContext, radius_m: float, min_distance_m: float) -> list[float]:
    """Unknown area per path metre for each frontier in ``ctx`` (-inf when unreachable)."""
    goals = np.asarray([f.goal for f in ctx.frontiers], dtype=float).reshape(-1, 2)
    areas = unknown_area_at(ctx.grid, goals, radius_m)
    dists = ctx.path_distances()
    out = []
    for a, d in zip(areas, dists, strict=True):
        out.append(float(a) / max(float(d), min_distance_m) if math.isfinite(d) else -math.inf)
    return out


class GainSelector:
    name = "gain"

    def __init__(self, radius_m: float = 2.0, min_distance_m: float = 0.5) -> None:
        if radius_m <= 0 or min_distance_m <= 0:
            raise ConfigError("gain.radius_m and gain.min_distance_m must be > 0")
        self.radius_m = radius_m
        self.min_distance_m = min_distance_m

    def choose(self, ctx: DecisionContext) -> Choice:
        if not ctx.frontiers:
            return Choice(index=0, reason="gain_empty")
        scores = gain_scores(ctx, self.radius_m, self.min_distance_m)
        best = max(range(len(scores)), key=lambda i: (scores[i], -i))
        if not math.isfinite(scores[best]):
            return Choice(index=0, reason="gain_unreachable", reasoning="no path on the current map")
        return Choice(index=best, reason="gain_per_metre", reasoning=f"{scores[best]:.3f} m^2 per m")

    def outcome(self, record: DecisionRecord) -> None:
        pass

    def close(self) -> None:
        pass


def make_selector(cfg: Config, rng: np.random.Generator, out_dir: Path | None = None) -> GainSelector:
    return GainSelector(cfg.gain.radius_m, cfg.gain.min_distance_m)
