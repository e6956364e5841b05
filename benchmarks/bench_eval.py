"""Speed of the evaluation code: revisit counts, episode metrics, report. Prints medians.

    python benchmarks/bench_eval.py [--episodes DIR]

Without --episodes it times synthetic paths only; with a folder of episode folders (a bench
--out) it also times load + metrics per episode and a full report (without GIFs, and one GIF).
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from vlmexplore.eval.metrics import episode_metrics, find_episodes, load_episode
from vlmexplore.eval.revisit import revisit_counts


def median_time(fn, repeat: int = 5) -> float:  # type: ignore[no-untyped-def]
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def random_walk(length_m: float, rng: np.random.Generator) -> np.ndarray:
    """A corridor-like path that goes back and forth (many revisits), 2 cm per row."""
    n = int(length_m / 0.02)
    pts = np.zeros((n, 2))
    heading = 0.0
    for i in range(1, n):
        if rng.random() < 0.002:
            heading += np.pi  # turn back along the corridor
        heading += rng.normal(0, 0.01)
        pts[i] = pts[i - 1] + 0.02 * np.array([np.cos(heading), np.sin(heading)])
    return pts


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--episodes", type=Path, default=None)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    print("revisit_counts (median of 5)")
    for length in (50, 500, 2000):
        path = random_walk(length, rng)
        t = median_time(lambda p=path: revisit_counts(p))
        print(f"  {length:5d} m path ({len(path)} rows): {1000 * t:8.1f} ms")
    if args.episodes:
        folders = find_episodes(args.episodes)
        per = [median_time(lambda f=f: episode_metrics(load_episode(f)), 3) for f in folders[:30]]
        print(f"load + metrics per episode ({len(per)} episodes): median {1000 * statistics.median(per):.1f} ms")
        from vlmexplore.eval.animate import animate_episode
        from vlmexplore.eval.report import build_report

        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            build_report(args.episodes, Path(tmp), animate=False)
            print(f"report over {len(folders)} episodes, no GIFs: {time.perf_counter() - t0:.1f} s")
            ep = load_episode(folders[0])
            t = median_time(lambda: animate_episode(ep, Path(tmp) / "a.gif"), 3)
            print(f"one GIF ({folders[0].name}): {t:.2f} s")


if __name__ == "__main__":
    main()
