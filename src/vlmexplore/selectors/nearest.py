"""The ``nearest`` selector: the frontier with the shortest path on the current map."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from vlmexplore.core.config import Config
from vlmexplore.core.ports import Choice, DecisionContext, DecisionRecord


class NearestSelector:
    name = "nearest"

    def choose(self, ctx: DecisionContext) -> Choice:
        dists = ctx.path_distances()
        finite = [(d, i) for i, d in enumerate(dists) if math.isfinite(d)]
        if finite:
            d, i = min(finite)
            return Choice(index=i, reason="nearest_path", reasoning=f"path {d:.2f} m")
        # No frontier reachable on the current map: the Euclidean nearest (index 0) and let
        # navigation fail and blacklist it.
        return Choice(index=0, reason="nearest_euclidean", reasoning="no path on the current map")

    def outcome(self, record: DecisionRecord) -> None:
        pass

    def close(self) -> None:
        pass


def make_selector(cfg: Config, rng: np.random.Generator, out_dir: Path | None = None) -> NearestSelector:
    return NearestSelector()
