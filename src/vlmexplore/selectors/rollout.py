"""The ``rollout`` selector: a privileged reference that knows the outcome of each choice.

Simulation only, like the oracle: it needs a robot that can be copied (``ports.Forkable``). At a
decision point it forks the whole episode (robot, map, coverage, clock, loop memory, random state)
once per candidate, drives each copy to its candidate, and continues it with a base selector
(``rollout.base``, ``nearest`` by default) until coverage reaches ``rollout.target_coverage``
(0.99), the copy has driven ``rollout.horizon_m`` (0 = no cap), or the copy's episode ends. It
chooses the candidate whose continuation needs the least distance. This is the classic rollout of
a base policy (Bertsekas): on average it does no worse than its base.

The cost of candidate i is the distance its copy drove until coverage first reached the level L:
the target, or the best final coverage any copy reached when that is lower (minus 0.2 %). A copy
that never reaches L is counted by the project's one failure rule
(:data:`vlmexplore.util.stats.FAILURE_RULE`: 1.5 times the largest distance any copy of the
decision drove towards L), the same rule the episode tables apply. Every candidate's cost, distance,
time, final coverage and termination go into the decision's line of ``decisions.jsonl``
(``rollout``), with ``regret_m`` (cost minus the best). Forks write nothing and draw from copies
of the random generators, so the episode is the same with or without the look-ahead's cost.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from vlmexplore.core.config import Config
from vlmexplore.core.errors import UserError
from vlmexplore.core.ports import Choice, Continuation, DecisionContext, DecisionRecord, Selector
from vlmexplore.selectors.gain import make_selector as make_gain
from vlmexplore.selectors.nearest import NearestSelector
from vlmexplore.selectors.random_choice import RandomSelector
from vlmexplore.util.stats import penalize_failures

BASES = ("nearest", "random", "gain")
LEVEL_SLACK = 0.002  # a copy counts as reaching the best final coverage within 0.2 %


def rollout_costs(conts: list[Continuation], target: float) -> tuple[float, list[float]]:
    """The level L and each continuation's cost in metres (see the module docstring)."""
    top = max(c.final_coverage for c in conts)
    level = target if top >= target else top - LEVEL_SLACK
    reach = [c.distance_to(level) for c in conts]
    reached = [math.isfinite(d) for d in reach]
    values = [d if ok else c.distance_m for d, ok, c in zip(reach, reached, conts, strict=True)]
    return level, [float(x) for x in penalize_failures(values, reached)]


def make_base(name: str, cfg: Config, rng: np.random.Generator) -> Selector:
    if name == "nearest":
        return NearestSelector()
    if name == "random":
        return RandomSelector()
    if name == "gain":
        sel: Selector = make_gain(cfg, rng, None)
        return sel
    raise UserError(f"rollout.base must be one of {', '.join(BASES)}, got {name!r}")


class RolloutSelector:
    name = "rollout"
    privileged = True  # knows the ground truth: a reference, not a method for a real robot

    def __init__(self, cfg: Config, rng: np.random.Generator, base: str = "nearest", target: float = 0.99,
                 horizon_m: float = 0.0) -> None:
        make_base(base, cfg, rng)  # fail early on a bad name
        if not 0.0 < target <= 1.0:
            raise UserError(f"rollout.target_coverage must be in (0, 1], got {target}")
        if not (horizon_m >= 0.0 and math.isfinite(horizon_m)):
            raise UserError(f"rollout.horizon_m must be >= 0 (0 = no cap), got {horizon_m}")
        self.cfg = cfg
        self.rng = rng
        self.base = base
        self.target = float(target)
        self.horizon_m = float(horizon_m)
        self.decisions = 0
        self.forks = 0
        self.fork_m = 0.0
        self.wall_s = 0.0

    def choose(self, ctx: DecisionContext) -> Choice:
        n = len(ctx.frontiers)
        if ctx.simulate is None:
            raise UserError("the rollout selector is a privileged reference for the simulator only: "
                            "it needs a robot whose episode can be forked")
        t0 = time.perf_counter()
        conts = [ctx.simulate(i, make_base(self.base, self.cfg, ctx.rng), self.target, self.horizon_m)
                 for i in range(n)]
        level, costs = rollout_costs(conts, self.target)
        best = min(range(n), key=lambda i: (round(costs[i], 6), conts[i].time_s, i))
        wall = time.perf_counter() - t0
        self.decisions += 1
        self.forks += n
        self.fork_m += sum(c.distance_m for c in conts)
        self.wall_s += wall
        record: dict[str, Any] = {
            "privileged": True,
            "rollout": {
                "base": self.base, "target": self.target, "horizon_m": self.horizon_m, "level": round(level, 6),
                "cost_m": [round(c, 4) for c in costs],
                "regret_m": [round(c - costs[best], 4) for c in costs],
                "distance_m": [round(c.distance_m, 4) for c in conts],
                "time_s": [round(c.time_s, 3) for c in conts],
                "final_coverage": [round(c.final_coverage, 6) for c in conts],
                "termination": [c.termination for c in conts],
                "wall_s": round(wall, 3),
            },
        }
        choice = Choice(index=best, reason="rollout",
                        reasoning=f"continuation to {100 * level:.1f}% coverage: {costs[best]:.1f} m "
                                  f"(others {', '.join(f'{c:.1f}' for i, c in enumerate(costs) if i != best)})",
                        record=record)
        return choice

    def outcome(self, record: DecisionRecord) -> None:
        pass

    def close(self) -> None:
        pass

    def summary(self) -> dict[str, Any]:
        return {"decisions": self.decisions, "forks": self.forks, "fork_distance_m": round(self.fork_m, 1),
                "wall_s": round(self.wall_s, 3)}


def make_selector(cfg: Config, rng: np.random.Generator, out_dir: Path | None = None) -> RolloutSelector:
    rc = cfg.rollout
    return RolloutSelector(cfg, rng, base=rc.base, target=rc.target_coverage, horizon_m=rc.horizon_m)
