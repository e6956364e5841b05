"""Every method on every world under --worlds-dir up to 30 x 30 m: coverage, distance, distance to 90 / 95 %
coverage, and distance relative to the oracle. Prints one table (and writes it as CSV).

    python benchmarks/bench_methods.py --worlds-dir DIR [--methods a,b] [--jobs 2]
                                       [--seed 0] [--max-distance 1500] [--out runs/bench_methods]

Methods: frontier+nearest, frontier+gain, frontier+random (the paper's loop with a geometric
selector), explore_lite, nbv, tour. Each episode runs through ``vlmexplore.runner.episode.run_episode``
(the same code as ``vlmexplore explore``) with the ``default`` preset and the same start for every
method (the world's seeded start). The oracle runs with targets 0.90, 0.95 and 0.99 from that
start; ``d95/or`` is a method's distance to 95 % divided by the oracle's distance to 95 %.
DIR is a folder of map files (default: $VLMEXPLORE_WORLDS_DIR); without one the script says so
and exits 0.
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

METHODS = ["frontier+nearest", "frontier+gain", "frontier+random", "explore_lite", "nbv", "tour"]


def find_worlds(root: Path, max_side_m: float) -> list[tuple[str, Path]]:
    from vlmexplore.worlds.catalogue import load_world

    out = []
    for path in sorted(list(root.rglob("*.yaml")) + list(root.rglob("*.json"))):
        try:
            w = load_world(str(path))
        except Exception as exc:  # noqa: BLE001 - a file that is not a world is skipped, said aloud
            print(f"skip {path}: {exc}", file=sys.stderr)
            continue
        sx, sy = w.size_m
        if sx <= max_side_m + 1e-9 and sy <= max_side_m + 1e-9:
            out.append((w.name if w.name else path.stem, path))
        else:
            print(f"skip {path.relative_to(root)}: {sx:.1f} x {sy:.1f} m is over {max_side_m:g} m", file=sys.stderr)
    return out


def distance_to(rows: list[tuple[float, float]], level: float) -> float:
    for d, c in rows:
        if c >= level - 1e-9:
            return d
    return math.nan


def run_one(args: tuple[str, str, str, int, float]) -> dict[str, Any]:
    world_path, method, out_root, seed, max_distance = args
    from vlmexplore.runner.episode import EpisodeSpec, run_episode

    name, _, selector = method.partition("+")
    label = Path(world_path).parent.name + "_" + Path(world_path).stem
    out = Path(out_root) / label / method.replace("+", "_")
    spec = EpisodeSpec(world=world_path, method=name, selector=selector or "nearest", seed=seed,
                       max_distance=max_distance)
    t0 = time.perf_counter()
    res = run_episode(spec, out)
    with (out / "coverage.csv").open() as fh:
        rows = [(float(r["distance_m"]), float(r["coverage"])) for r in csv.DictReader(fh)]
    return {
        "world": label, "method": method, "coverage": res["coverage"], "distance_m": res["distance_m"],
        "d90": distance_to(rows, 0.90), "d95": distance_to(rows, 0.95), "termination": res["termination"],
        "wall_s": time.perf_counter() - t0, "start": res["start"],
    }


def run_oracle(args: tuple[str, int]) -> dict[str, Any]:
    world_path, seed = args
    from vlmexplore.eval.oracle import plan_oracle
    from vlmexplore.worlds.catalogue import load_world

    w = load_world(world_path, seed=seed)
    assert w.start is not None
    label = Path(world_path).parent.name + "_" + Path(world_path).stem
    out: dict[str, Any] = {"world": label}
    for t in (0.90, 0.95, 0.99):
        out[f"or{int(round(100 * t))}"] = plan_oracle(w, tuple(w.start), target=t).distance_m  # type: ignore[arg-type]
    return out


def fmt(v: float, digits: int = 1) -> str:
    return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{v:.{digits}f}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worlds-dir", default=os.environ.get("VLMEXPLORE_WORLDS_DIR") or None)
    ap.add_argument("--max-side", type=float, default=30.0)
    ap.add_argument("--methods", default=",".join(METHODS))
    ap.add_argument("--worlds", default="", help="comma-separated substrings of world paths to keep")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--max-distance", type=float, default=1500.0)
    ap.add_argument("--out", default="runs/bench_methods")
    a = ap.parse_args(argv)
    methods = [m for m in a.methods.split(",") if m]
    if not a.worlds_dir or not Path(a.worlds_dir).is_dir():
        print("bench_methods: skipped: give --worlds-dir DIR (or set VLMEXPLORE_WORLDS_DIR) to a folder of maps")
        return 0
    worlds = find_worlds(Path(a.worlds_dir), a.max_side)
    if a.worlds:
        keys = a.worlds.split(",")
        worlds = [w for w in worlds if any(k in str(w[1]) for k in keys)]
    jobs = [(str(p), m, a.out, a.seed, a.max_distance) for _, p in worlds for m in methods]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=max(1, a.jobs)) as ex:
        oracle_f = [ex.submit(run_oracle, (str(p), a.seed)) for _, p in worlds]
        results = list(ex.map(run_one, jobs))
        oracles = {o["world"]: o for o in (f.result() for f in oracle_f)}
    header = ["world", "method", "cov", "dist_m", "d90_m", "d95_m", "or95_m", "d95/or", "dist/or99", "term", "wall_s"]
    table = []
    for r in results:
        o = oracles.get(r["world"], {})
        rel95 = r["d95"] / o["or95"] if o.get("or95") and math.isfinite(r["d95"]) else math.nan
        rel99 = r["distance_m"] / o["or99"] if o.get("or99") else math.nan
        table.append([r["world"], r["method"], fmt(100 * r["coverage"]), fmt(r["distance_m"]), fmt(r["d90"]),
                      fmt(r["d95"]), fmt(o.get("or95", math.nan)), fmt(rel95, 2), fmt(rel99, 2), r["termination"],
                      fmt(r["wall_s"])])
    widths = [max(len(str(x)) for x in col) for col in zip(header, *table, strict=False)]
    print("  ".join(h.ljust(w) for h, w in zip(header, widths, strict=True)))
    for row in table:
        print("  ".join(str(x).ljust(w) for x, w in zip(row, widths, strict=True)))
    print("\noracle (m to 90 / 95 / 99 %): " + "; ".join(
        f"{k} {fmt(v['or90'])} / {fmt(v['or95'])} / {fmt(v['or99'])}" for k, v in oracles.items()))
    # medians per method of d95/or over worlds where the method reached 95 %
    print("\nper method: worlds reaching 95 %, median d95/or, median coverage")
    for m in methods:
        rows = [t for t in table if t[1] == m]
        rels = sorted(float(t[7]) for t in rows if t[7] != "-")
        covs = sorted(float(t[2]) for t in rows)
        med = rels[len(rels) // 2] if rels else math.nan
        print(f"  {m:18s} {len(rels)}/{len(rows)}  {fmt(med, 2)}  {fmt(covs[len(covs) // 2] if covs else math.nan)}")
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    with (out / "table.csv").open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        w.writerows(table)
    print(f"\n{len(results)} episodes in {time.perf_counter() - t0:.0f} s; table in {out / 'table.csv'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
