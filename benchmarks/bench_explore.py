"""Exploration quality and speed of the paper's loop (`nearest`) on real maps.

Runs every map under --worlds-dir (default: $VLMEXPLORE_WORLDS_DIR; without either, the
catalogue's bundled real maps, the ``real`` world set) whose free area fits in 30 x 30 m, with the `default` and the `paper` presets, and
prints: world, preset, coverage, distance, termination, decisions, sim time, wall time and the
real-time factor (sim_time_s / wall_time_s), then medians.

    python benchmarks/bench_explore.py [--worlds-dir DIR] [--presets default,paper] [--workers 2] [--out bench_out/explore]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np


def candidate_worlds(worlds_dir: str | None, limit_m: float = 30.0) -> list[str]:
    from vlmexplore.worlds.catalogue import WORLD_SETS, load_world
    from vlmexplore.worlds.world import FREE

    paths: list[str] = []
    if worlds_dir:
        paths = sorted(str(p) for p in Path(worlds_dir).rglob("*") if p.suffix in (".yaml", ".json"))
    else:
        paths = list(WORLD_SETS["real"])
    out = []
    for p in paths:
        try:
            w = load_world(p)
        except Exception as exc:  # report and skip maps that do not load
            print(f"skip {p}: {exc}", file=sys.stderr)
            continue
        rows, cols = np.nonzero(w.cells == FREE)
        ext_x = (cols.max() - cols.min() + 1) * w.resolution
        ext_y = (rows.max() - rows.min() + 1) * w.resolution
        if ext_x <= limit_m and ext_y <= limit_m:
            out.append(p)
    return out


def one(args: tuple[str, str, int, str]) -> dict:
    from vlmexplore.runner.episode import EpisodeSpec, run_episode

    world, preset, seed, out = args
    name = Path(world).stem if "/" in world else world
    folder = Path(out) / f"{Path(world).parent.name}_{name}__{preset}__s{seed}"
    try:
        r = run_episode(EpisodeSpec(world=world, preset=preset, seed=seed), folder)
    except Exception as exc:
        return {"world": world, "preset": preset, "error": str(exc)}
    r["world_label"] = f"{Path(world).parent.name}/{name}" if "/" in world else world
    return r


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--worlds-dir", default=os.environ.get("VLMEXPLORE_WORLDS_DIR") or None)
    ap.add_argument("--presets", default="default,paper")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--out", default=None)
    a = ap.parse_args()
    out = a.out or tempfile.mkdtemp(prefix="bench_explore_")
    worlds = candidate_worlds(a.worlds_dir)
    jobs = [(w, p, a.seed, out) for w in worlds for p in a.presets.split(",")]
    with ProcessPoolExecutor(max_workers=a.workers) as ex:
        results = list(ex.map(one, jobs))
    hdr = f"{'world':34s} {'preset':8s} {'cov':>6s} {'dist m':>8s} {'termination':12s} {'dec':>4s} {'sim s':>7s} {'wall s':>7s} {'RTF':>6s} {'cpuRTF':>6s}"
    print(hdr)
    print("-" * len(hdr))
    for r in results:
        if "error" in r and "coverage" not in r:
            print(f"{r['world']:34s} {r['preset']:8s} ERROR {r['error']}")
            continue
        print(f"{r['world_label'][:34]:34s} {r['preset']:8s} {r['coverage']:6.3f} {r['distance_m']:8.1f} "
              f"{r['termination']:12s} {r['decisions']:4d} {r['sim_time_s']:7.0f} {r['wall_time_s']:7.2f} "
              f"{r['realtime_factor']:6.0f} {r['sim_time_s'] / max(r['cpu_time_s'], 1e-9):6.0f}")
    print()
    for preset in a.presets.split(","):
        rs = [r for r in results if r.get("preset") == preset and "coverage" in r]
        if not rs:
            continue
        print(f"{preset}: median coverage {statistics.median(r['coverage'] for r in rs):.3f}, "
              f"median distance {statistics.median(r['distance_m'] for r in rs):.1f} m, "
              f"median RTF {statistics.median(r['realtime_factor'] for r in rs):.0f}x "
              f"(per CPU second {statistics.median(r['sim_time_s'] / r['cpu_time_s'] for r in rs):.0f}x), "
              f"min coverage {min(r['coverage'] for r in rs):.3f}, "
              f"terminations {sorted({r['termination'] for r in rs})}")
    print(f"episodes in {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
