"""The ``random`` selector: a uniformly random frontier, from the episode's seeded generator.

The floor for any selector: what the paper's loop does with no judgement at all. It draws from
``ctx.rng`` (the episode's seeded ``numpy.random.Generator``), so a run is reproducible with
``--seed``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vlmexplore.core.config import Config
from vlmexplore.core.ports import Choice, DecisionContext, DecisionRecord


class RandomSelector:
    name = "random"

    def choose(self, ctx: DecisionContext) -> Choice:
        n = len(ctx.frontiers)
        if n == 0:
            return Choice(index=0, reason="random_empty")
        i = int(ctx.rng.integers(n))
        return Choice(index=i, reason="random", reasoning=f"uniform over {n}")

    def outcome(self, record: DecisionRecord) -> None:
        pass

    def close(self) -> None:
        pass


def make_selector(cfg: Config, rng: np.random.Generator, out_dir: Path | None = None) -> RandomSelector:
    return RandomSelector()
