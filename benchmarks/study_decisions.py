"""How often the selector decides, and whether its choice matters, under frontier-filter options.

For each option set (a list of ``--set`` overrides on the ``default`` preset), runs the paper's
loop with the given selectors on the given worlds and seeds and prints, per option set and
selector: the median ``selector_share`` (goals chosen by the selector at a decision point, over
all goals driven to), the median distance to 95 % and 99 % coverage, the median final coverage,
and the median distance ratio against the first option set's ``nearest`` on the same episode.

    python benchmarks/study_decisions.py --worlds office,apartment,tb3_sandbox,aws_small_house \
        --selectors nearest,random --seeds 2 --workers 2 --out study_out
    python benchmarks/study_decisions.py --worlds-dir PATH/TO/MAPS ...   # every *.yaml / *.json below it

Option sets are named in OPTIONS below; pick some with ``--options base,sweep5``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

OPTIONS: dict[str, list[str]] = {
    "base": ["loop.sweep_candidates=1", "frontier.min_new_area_m2=0"],
    "sweep5": ["loop.sweep_candidates=5", "frontier.min_new_area_m2=0"],
    "r5": ["loop.sweep_candidates=1", "frontier.max_distance_m=5.0"],
    "r5_sweep5": ["loop.sweep_candidates=5", "frontier.max_distance_m=5.0"],
    "np": ["loop.sweep_candidates=1", "frontier.distance_to=nearest_point"],
    "np_sweep5": ["loop.sweep_candidates=5", "frontier.distance_to=nearest_point"],
    "r5_np_sweep5": ["loop.sweep_candidates=5", "frontier.max_distance_m=5.0", "frontier.distance_to=nearest_point"],
    "path_bt": ["loop.sweep_candidates=5", "loop.backtrack_order=path"],
    # the wasted tail: frontiers whose goal can reveal less than this much unknown area are skipped
    "area0": ["loop.sweep_candidates=5", "frontier.min_new_area_m2=0", "loop.sweep_min_area_per_m=0"],
    "area0.5": ["loop.sweep_candidates=5", "frontier.min_new_area_m2=0.5"],
    "area1": ["loop.sweep_candidates=5", "frontier.min_new_area_m2=1.0"],
    "area2": ["loop.sweep_candidates=5", "frontier.min_new_area_m2=2.0"],
    "area1_apm0": ["loop.sweep_candidates=5", "frontier.min_new_area_m2=1.0", "loop.sweep_min_area_per_m=0"],
    "area1_apm0.25": ["loop.sweep_candidates=5", "frontier.min_new_area_m2=1.0", "loop.sweep_min_area_per_m=0.25"],
    "area1_apm0.5": ["loop.sweep_candidates=5", "frontier.min_new_area_m2=1.0", "loop.sweep_min_area_per_m=0.5"],
    "area1_path_bt": ["loop.sweep_candidates=5", "frontier.min_new_area_m2=1.0", "loop.backtrack_order=path"],
    # distance to 99 %: the four rules of the default preset (docs/decisions.md), all off, and each one off
    "metres_off": ["frontier.max_path_m=0", "loop.backtrack_to=decision_point", "loop.stop_when_worthless=false",
                   "loop.sweep_worth_share=0"],
    "metres_on": [],
    "no_max_path": ["frontier.max_path_m=0"],
    "backtrack_dp": ["loop.backtrack_to=decision_point"],
    "no_stop_seen": ["loop.stop_when_worthless=false"],
    "no_worth_share": ["loop.sweep_worth_share=0"],
}


def one(job: tuple[str, str, str, int, str]) -> dict[str, Any]:
    from vlmexplore.eval.metrics import distance_to_coverage
    from vlmexplore.runner.episode import EpisodeSpec, run_episode

    opt, world, selector, seed, out = job
    label = world.replace("/", "_").replace(":", "_")
    folder = Path(out) / f"{opt}__{label}__{selector}__s{seed}"
    row: dict[str, Any] = {"opt": opt, "world": world, "selector": selector, "seed": seed}
    try:
        r = run_episode(EpisodeSpec(world=world, selector=selector, seed=seed, overrides=OPTIONS[opt]), folder)
    except Exception as exc:  # report, keep going
        row["error"] = f"{type(exc).__name__}: {exc}"
        return row
    import numpy as np

    cov = np.loadtxt(folder / "coverage.csv", delimiter=",", skiprows=1).reshape(-1, 2)
    row.update(coverage=r["coverage"], distance=r["distance_m"], termination=r["termination"],
               share=r.get("selector_share"), goals=r.get("goals"), wall=r["wall_time_s"],
               d95=distance_to_coverage(cov, 0.95), d99=distance_to_coverage(cov, 0.99))
    return row


def med(xs: list[float]) -> float:
    xs = [x for x in xs if x is not None and x == x and x != float("inf")]
    return statistics.median(xs) if xs else float("nan")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worlds", default="office,apartment,tb3_sandbox,aws_small_house,depot")
    ap.add_argument("--worlds-dir", default=None, help="also every *.yaml / *.json map below this folder")
    ap.add_argument("--selectors", default="nearest,random")
    ap.add_argument("--options", default=",".join(OPTIONS))
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default="bench_out/study_decisions")
    a = ap.parse_args()
    worlds = [w for w in a.worlds.split(",") if w]
    if a.worlds_dir:
        root = Path(a.worlds_dir)
        if not root.is_dir():
            print(f"--worlds-dir {root}: not a folder", file=sys.stderr)
            return 2
        worlds += sorted(str(p) for p in root.rglob("*") if p.suffix in (".yaml", ".json"))
    jobs = [(o, w, s, seed, a.out) for o in a.options.split(",") for w in worlds
            for s in a.selectors.split(",") for seed in range(a.seeds)]
    with ProcessPoolExecutor(a.workers) as ex:
        rows = list(ex.map(one, jobs))
    Path(a.out).mkdir(parents=True, exist_ok=True)
    (Path(a.out) / "rows.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    for r in rows:
        if "error" in r:
            print("error", r["opt"], r["world"], r["selector"], r["seed"], r["error"], file=sys.stderr)
    ref = {(r["world"], r["seed"]): r for r in rows if r["opt"] == a.options.split(",")[0]
           and r["selector"] == "nearest" and "error" not in r}
    print(f"{'options':14s} {'selector':9s} {'n':>3s} {'share':>6s} {'d95':>7s} {'d99':>7s} {'total':>7s} "
          f"{'cov':>6s} {'d99/ref':>7s} {'wall':>6s}")
    for o in a.options.split(","):
        for s in a.selectors.split(","):
            g = [r for r in rows if r["opt"] == o and r["selector"] == s and "error" not in r]
            if not g:
                continue
            ratio = [r["d99"] / ref[(r["world"], r["seed"])]["d99"] for r in g
                     if (r["world"], r["seed"]) in ref and ref[(r["world"], r["seed"])]["d99"] not in (0, None)]
            print(f"{o:14s} {s:9s} {len(g):3d} {med([r['share'] for r in g]):6.2f} {med([r['d95'] for r in g]):7.1f} "
                  f"{med([r['d99'] for r in g]):7.1f} {med([r['distance'] for r in g]):7.1f} "
                  f"{med([r['coverage'] for r in g]):6.3f} {med(ratio):7.3f} {med([r['wall'] for r in g]):6.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
