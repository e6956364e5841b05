"""What the ``rollout`` reference costs per decision, and what it buys over its base.

For each world: runs ``nearest`` and ``rollout`` (same seed, ``default`` preset) and prints the
rollout's decisions, forks per decision, simulated metres per decision driven by its forks, wall
seconds per decision, the whole episode's wall time for both, and the distance to 95 % and 99 %
coverage of both.

    python benchmarks/bench_rollout.py --worlds office,apartment,aws_small_house [--horizon 0] [--seed 0]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
from pathlib import Path

import numpy as np


def run(world: str, selector: str, seed: int, overrides: list[str], out: Path) -> tuple[dict, Path]:
    from vlmexplore.runner.episode import EpisodeSpec, run_episode

    folder = out / f"{world.replace(':', '_').replace('/', '_')}-{selector}"
    return run_episode(EpisodeSpec(world=world, selector=selector, seed=seed, overrides=overrides), folder), folder


def main() -> int:
    from vlmexplore.eval.metrics import distance_to_coverage

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worlds", default="office,apartment,aws_small_house")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--horizon", type=float, default=0.0, help="rollout.horizon_m (0 = no cap)")
    a = ap.parse_args()
    print(f"{'world':18s} {'dec':>4s} {'forks/d':>7s} {'fork m/d':>8s} {'wall s/d':>8s} {'near s':>7s} {'roll s':>7s} "
          f"{'d95 near':>8s} {'d95 roll':>8s} {'d99 near':>8s} {'d99 roll':>8s}")
    per_dec = []
    with tempfile.TemporaryDirectory() as tmp:
        for w in [x for x in a.worlds.split(",") if x]:
            rn, fn = run(w, "nearest", a.seed, [], Path(tmp))
            rr, fr = run(w, "rollout", a.seed, [f"rollout.horizon_m={a.horizon}"], Path(tmp))
            lines = [json.loads(x) for x in (fr / "decisions.jsonl").read_text().splitlines()]
            roll = [d["rollout"] for d in lines if "rollout" in d]
            n = max(1, len(roll))
            forks = sum(len(r["cost_m"]) for r in roll) / n
            fork_m = sum(sum(r["distance_m"]) for r in roll) / n
            wall = sum(r["wall_s"] for r in roll) / n
            per_dec.append(wall)
            cn = np.loadtxt(fn / "coverage.csv", delimiter=",", skiprows=1)
            cr = np.loadtxt(fr / "coverage.csv", delimiter=",", skiprows=1)
            print(f"{w:18s} {len(roll):4d} {forks:7.1f} {fork_m:8.1f} {wall:8.2f} {rn['wall_time_s']:7.1f} "
                  f"{rr['wall_time_s']:7.1f} {distance_to_coverage(cn, 0.95):8.1f} {distance_to_coverage(cr, 0.95):8.1f} "
                  f"{distance_to_coverage(cn, 0.99):8.1f} {distance_to_coverage(cr, 0.99):8.1f}")
    if per_dec:
        print(f"median wall seconds per rollout decision: {statistics.median(per_dec):.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
