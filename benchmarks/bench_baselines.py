"""explore_lite and nbv on a fixed set of 40 generated buildings: do the baselines hold up?

    python benchmarks/bench_baselines.py [--methods explore_lite,nbv] [--jobs 2] [--only N] [--fresh N:SEED]
                                         [--set KEY=VALUE ...] [--out runs/bench_baselines]

The 40 buildings mix the three generator styles (apartment, office, large) and sides of 10-35 m;
each has its own episode seed (the start pose). The first eleven are the worlds on which the
baselines used to stop early; the other 29 are drawn once from a fixed seed, so the list never
changes between runs. Each episode runs through ``vlmexplore.runner.episode.run_episode`` (the
code of ``vlmexplore explore``) with the ``default`` preset. Printed per method: the median final
coverage, how many episodes end below 95 %, and the terminations; then the episodes below 95 %.
``--fresh N:SEED`` runs N fresh buildings (``benchmarks/fresh.py``) instead, which no rule was
tuned on; the table counts the episodes with a bump (the robot touching the true building).
Writes ``table.csv`` in the output folder.
"""

from __future__ import annotations

import argparse
import collections
import csv
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from fresh import parse_fresh

# (world, episode seed): the baselines' earlier failures first
KNOWN = [
    ("generated:apartment:2003:32x27", 1),
    ("generated:apartment:2008:27x22", 6),
    ("generated:office:2009:30x34", 0),
    ("generated:large:2011:27x30", 2),
    ("generated:large:2016:24x27", 0),
    ("generated:large:2025:12x30", 2),
    ("generated:apartment:2026:20x26", 3),
    ("generated:large:2029:25x25", 6),
    ("generated:apartment:2032:28x31", 2),
    ("generated:large:2002:10x26", 0),
    ("generated:large:2004:10x35", 2),
]


def worlds(n: int = 40) -> list[tuple[str, int]]:
    """The fixed list: KNOWN, then buildings drawn from seed 2040 (never re-drawn)."""
    out = list(KNOWN)
    used = {int(w.split(":")[2]) for w, _ in KNOWN}
    rng = np.random.default_rng(2040)
    styles = ("apartment", "office", "large")
    seed = 2000
    while len(out) < n:
        if seed not in used:
            style = styles[len(out) % 3]
            w, h = (int(v) for v in rng.integers(10, 36, size=2))
            out.append((f"generated:{style}:{seed}:{w}x{h}", int(rng.integers(0, 8))))
        seed += 1
    return out


def run_one(args: tuple[str, int, str, str, list[str]]) -> dict[str, Any]:
    world, seed, method, out_root, overrides = args
    from vlmexplore.runner.episode import EpisodeSpec, run_episode

    label = world.replace("generated:", "").replace(":", "_")
    out = Path(out_root) / method / f"{label}_s{seed}"
    t0 = time.perf_counter()
    res = run_episode(EpisodeSpec(world=world, method=method, seed=seed, overrides=list(overrides)), out)
    return {
        "world": world, "seed": seed, "method": method, "coverage": float(res["coverage"]),
        "distance_m": float(res["distance_m"]), "termination": res["termination"],
        "decisions": res.get("decisions", ""), "wall_s": time.perf_counter() - t0, "folder": str(out),
        "bumps": int(res.get("collisions") or 0),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--methods", default="explore_lite,nbv")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--only", type=int, default=40, help="run the first N worlds of the list")
    ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--out", default="runs/bench_baselines")
    ap.add_argument("--fresh", default="", metavar="N:SEED",
                    help="N fresh generated buildings drawn from SEED (benchmarks/fresh.py), episode seed 0, "
                         "instead of the fixed 40")
    a = ap.parse_args(argv)
    methods = [m for m in a.methods.split(",") if m]
    chosen = [(w, 0) for w in parse_fresh("fresh:" + a.fresh)] if a.fresh else worlds()[: a.only]
    tasks = [(w, s, m, a.out, a.overrides) for m in methods for w, s in chosen]
    t0 = time.perf_counter()
    rows: list[dict[str, Any]] = []
    with ProcessPoolExecutor(max_workers=max(1, a.jobs)) as pool:
        for row in pool.map(run_one, tasks):
            rows.append(row)
            print(f"{row['method']:13s} {row['world']:34s} s{row['seed']} {100 * row['coverage']:5.1f}% "
                  f"{row['distance_m']:6.1f} m {row['termination']:13s} {row['wall_s']:5.1f} s "
                  f"{row['bumps']:4d} bumps", flush=True)
    wall = time.perf_counter() - t0
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    with (out / "table.csv").open("w", newline="") as fh:
        wr = csv.DictWriter(fh, fieldnames=list(rows[0]))
        wr.writeheader()
        wr.writerows(rows)
    print(f"\n{len(rows)} episodes in {wall / 60:.1f} min ({a.jobs} workers)\n")
    print("| method | median coverage | below 95 % | min coverage | terminations | episodes with a bump |")
    print("|---|---|---|---|---|---|")
    for m in methods:
        mine = [r for r in rows if r["method"] == m]
        cov = [r["coverage"] for r in mine]
        term = collections.Counter(r["termination"] for r in mine)
        terms = ", ".join(f"{k} {v}" for k, v in sorted(term.items()))
        print(f"| {m} | {100 * statistics.median(cov):.1f} % | {sum(c < 0.95 for c in cov)}/{len(cov)} "
              f"| {100 * min(cov):.1f} % | {terms} | {sum(r['bumps'] > 0 for r in mine)}/{len(mine)} |")
    low = [r for r in rows if r["coverage"] < 0.95]
    if low:
        print("\nbelow 95 %:")
        for r in low:
            print(f"  {r['method']:13s} --world {r['world']} --seed {r['seed']}: {100 * r['coverage']:.1f} % "
                  f"after {r['distance_m']:.1f} m ({r['termination']})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
