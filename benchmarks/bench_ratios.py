"""Distance against the oracle and speed, per world and method; optionally two code trees side by side.

    python benchmarks/bench_ratios.py [--worlds-dir DIR] [--generated set5|set20|fresh:N:SEED|SPEC,...] [--methods nearest,tour]
                                      [--seeds 0] [--workers 2] [--out DIR] [--baseline-src OTHER/src]
                                      [--set KEY=VALUE ...]

For every world (every map under --worlds-dir, default $VLMEXPLORE_WORLDS_DIR, else the bundled
real maps, plus a fixed set of generated buildings: ``set5`` by default, ``set20`` for 20 of three
styles) and every method it runs one episode per seed
(``vlmexplore explore`` in a fresh process, the ``default`` preset) and prints:

- ``d95/or``, ``d99/or``: the distance driven until coverage first reached 95 % / 99 %, divided by
  the oracle's distance to the same coverage (``vlmexplore oracle``, from the same start);
- ``tot/d99``: the whole episode's distance divided by its distance to 99 % (1.00 = no tail);
- ``share``: result.json's ``selector_share`` (goals the selector chose / all goals);
- ``s/m``: wall seconds per metre driven; ``RTF``: simulated seconds per wall second;
  ``cpuRTF``: simulated seconds per CPU second of the episode process (less sensitive to a busy
  machine than the wall-clock figure);

then medians per method (and code tree; for the maps, the generated buildings and all, when both
are run), the lowest final coverage, the episodes below 99.5 %, the largest ``d99/or`` and the
episodes with a bump (``bumps``: result.json's ``collisions``, the robot's body touching the true
building). ``--generated fresh:N:SEED`` draws N furnished buildings of the three styles that no
rule was tuned on. With ``--baseline-src`` each episode also runs with the
package found in that folder (for example ``git worktree add ../old COMMIT`` and ``--baseline-src
../old/src``), interleaved with the current code so both see the same machine load, and the
table shows the two rows next to each other (``base`` and ``new``). ``--baseline-env KEY=VALUE``
sets environment variables for the baseline's episodes; without ``--baseline-src`` the baseline
is the current code, so ``--baseline-env VLMEXPLORE_JIT=0`` compares the NumPy code with the
compiled kernels on the same trajectories. ``--set KEY=VALUE`` overrides the config of the
current code's episodes only, so a run with a baseline compares the defaults (``base``) with the
override (``new``), e.g. ``--baseline-env X=1 --set tour.path_cell_m=0.15``.

A method is a selector of the paper's loop (nearest, gain, random) or a whole method
(explore_lite, nbv, tour). Oracle distances are cached in ``OUT/oracle.json``; finished episodes
are reused when the same --out is given again (``--fresh`` runs them anew).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from fresh import parse_fresh

SELECTORS = ("nearest", "gain", "random")
GENERATED = (
    "generated:office:3101:20x16",
    "generated:office:3102:31x34",
    "generated:apartment:3103:14x12",
    "generated:apartment:3104:24x20",
    "generated:large:3105:30x30",
)
# A fixed set of 20 furnished generated buildings, three styles, 12 to 35 m a side: ``--generated set20``.
SET20 = (
    "generated:apartment:4101:12x10",
    "generated:apartment:4102:14x12",
    "generated:apartment:4103:16x13",
    "generated:apartment:4104:18x15",
    "generated:apartment:4105:21x16",
    "generated:apartment:4106:24x20",
    "generated:apartment:4107:28x22",
    "generated:office:4201:15x12",
    "generated:office:4202:18x14",
    "generated:office:4203:20x16",
    "generated:office:4204:24x18",
    "generated:office:4205:26x22",
    "generated:office:4206:30x24",
    "generated:office:4207:34x28",
    "generated:large:4301:20x18",
    "generated:large:4302:24x22",
    "generated:large:4303:27x25",
    "generated:large:4304:30x28",
    "generated:large:4305:32x30",
    "generated:large:4306:35x32",
)
GENERATED_SETS = {"set5": GENERATED, "set20": SET20}


def generated_worlds(spec: str) -> list[str]:
    """``--generated``: a comma list of generated specs (``office:3101:20x16`` or
    ``generated:office:3101:20x16``), set names (``set5``, ``set20``) and fresh draws
    (``fresh:N:SEED``, see ``benchmarks/fresh.py``)."""
    out: list[str] = []
    for item in (s.strip() for s in spec.split(",")):
        if not item:
            continue
        if item.startswith("fresh:"):
            out += parse_fresh(item)
        elif item in GENERATED_SETS:
            out += GENERATED_SETS[item]
        else:
            out.append(item if item.startswith("generated:") else f"generated:{item}")
    return out


def world_paths(worlds_dir: str | None) -> list[str]:
    if worlds_dir:
        root = Path(worlds_dir)
        return sorted(str(p) for p in root.rglob("*") if p.suffix in (".yaml", ".json") and p.is_file())
    from vlmexplore.worlds.catalogue import WORLD_SETS

    return list(WORLD_SETS["real"])


def label_of(world: str) -> str:
    if world.startswith("generated:"):
        return world.removeprefix("generated:")
    p = Path(world)
    if not p.suffix:
        return world  # a catalogue name
    return p.parent.name if p.stem == "map" else f"{p.parent.name}/{p.stem}"


def run_episode_process(job: tuple[str, str, int, str, str, float, float, tuple[str, ...], tuple[str, ...]]
                        ) -> dict[str, Any]:
    """One episode in a fresh interpreter (``src`` first on PYTHONPATH, or the installed package;
    ``extra_env`` KEY=VALUE pairs set for it)."""
    world, method, seed, src, out, max_distance, timeout_s, overrides, extra_env = job
    folder = Path(out)
    res_file = folder / "result.json"
    if res_file.exists():
        return summarise(folder)
    env = dict(os.environ)
    env.update(kv.split("=", 1) for kv in extra_env)  # type: ignore[misc]
    if src:
        env["PYTHONPATH"] = src + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    cmd = [sys.executable, "-m", "vlmexplore.commands.main", "explore", "--world", world, "--seed", str(seed),
           "--out", str(folder), "--force", "--quiet", "--max-distance", str(max_distance)]
    cmd += ["--selector", method] if method in SELECTORS else ["--method", method]
    for o in overrides:
        cmd += ["--set", o]
    try:
        proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=timeout_s, check=False)
    except subprocess.TimeoutExpired:
        return {"error": f"over {timeout_s:.0f} s"}
    if not res_file.exists():
        tail = (proc.stderr or proc.stdout).strip().splitlines()
        return {"error": tail[-1][:200] if tail else f"exit {proc.returncode}"}
    return summarise(folder)


def summarise(folder: Path) -> dict[str, Any]:
    from vlmexplore.eval.metrics import distance_to_coverage, load_episode

    ep = load_episode(folder)
    r = ep.result
    return {
        "coverage": float(r["coverage"]), "distance_m": float(r["distance_m"]), "termination": r["termination"],
        "sim_s": float(r["sim_time_s"]), "wall_s": float(r["wall_time_s"]), "cpu_s": float(r.get("cpu_time_s") or math.nan),
        "d95": distance_to_coverage(ep.coverage, 0.95), "d99": distance_to_coverage(ep.coverage, 0.99),
        "share": float(r["selector_share"]) if r.get("selector_share") is not None else math.nan,
        "bumps": int(r.get("collisions") or 0),
    }


def oracle_distances(job: tuple[str, int]) -> dict[str, float]:
    from vlmexplore.core.config import SimConfig
    from vlmexplore.eval.oracle import plan_oracle
    from vlmexplore.worlds.catalogue import load_world
    from vlmexplore.worlds.resample import resample
    from vlmexplore.worlds.start import resolve_start

    world, seed = job
    sim = SimConfig()
    w = resample(load_world(world, seed=seed), sim.grid_cell_m)
    start = resolve_start(w, None, sim.robot_radius_m)
    return {f"or{int(t * 100)}": plan_oracle(w, start, robot_radius_m=sim.robot_radius_m, target=t).distance_m
            for t in (0.95, 0.99)}


def ratio(a: float, b: float) -> float:
    return a / b if math.isfinite(a) and math.isfinite(b) and b > 0 else math.nan


def fmt(v: float, spec: str) -> str:
    return format(v, spec) if isinstance(v, (int, float)) and math.isfinite(v) else "-"


def median(vals: list[float]) -> float:
    vals = [v for v in vals if math.isfinite(v)]
    return statistics.median(vals) if vals else math.nan


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--worlds-dir", default=os.environ.get("VLMEXPLORE_WORLDS_DIR") or None)
    ap.add_argument("--worlds", default="", help="comma-separated substrings: keep only the worlds whose name holds one")
    ap.add_argument("--generated", default="set5",
                    help="generated buildings to add: specs (office:3101:20x16) and sets (set5, set20), "
                         "comma-separated ('' for none)")
    ap.add_argument("--methods", default="nearest")
    ap.add_argument("--seeds", default="0", help="comma-separated seeds")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default=None)
    ap.add_argument("--baseline-src", default="", help="a src/ folder of another checkout to run side by side")
    ap.add_argument("--baseline-env", action="append", default=[], metavar="KEY=VALUE",
                    help="an environment variable for the baseline's episodes (repeatable); without "
                         "--baseline-src the baseline is the current code, e.g. VLMEXPLORE_JIT=0")
    ap.add_argument("--max-distance", type=float, default=2000.0)
    ap.add_argument("--timeout", type=float, default=900.0, help="seconds before an episode is given up")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="a config override for every episode of the current code (repeatable)")
    ap.add_argument("--fresh", action="store_true", help="run episodes again even when their folder is complete")
    a = ap.parse_args(argv)

    worlds = world_paths(a.worlds_dir) + generated_worlds(a.generated)
    if a.worlds:
        keys = a.worlds.split(",")
        worlds = [w for w in worlds if any(k in w for k in keys)]
    methods = [m for m in a.methods.split(",") if m]
    seeds = [int(s) for s in a.seeds.split(",") if s]
    out = Path(a.out or tempfile.mkdtemp(prefix="bench_ratios_"))
    out.mkdir(parents=True, exist_ok=True)
    if any("=" not in kv for kv in a.baseline_env):
        ap.error("--baseline-env takes KEY=VALUE")
    if a.baseline_src and not (Path(a.baseline_src) / "vlmexplore" / "__init__.py").is_file():
        ap.error(f"--baseline-src {a.baseline_src}: no vlmexplore package there (give the src/ folder of a checkout)")
    base_env = tuple(a.baseline_env)
    trees: list[tuple[str, str, tuple[str, ...]]] = [("new", "", ())]
    if a.baseline_src or base_env:
        trees.insert(0, ("base", str(Path(a.baseline_src).resolve()) if a.baseline_src else "", base_env))

    overrides = tuple(a.set)
    jobs: list[tuple[tuple[str, str, int, str],
                     tuple[str, str, int, str, str, float, float, tuple[str, ...], tuple[str, ...]]]] = []
    for w in worlds:
        for m in methods:
            for s in seeds:
                for tag, src, extra_env in trees:
                    folder = out / tag / label_of(w).replace("/", "_").replace(":", "_") / f"{m}_s{s}"
                    if a.fresh and (folder / "result.json").exists():
                        (folder / "result.json").unlink()
                    jobs.append(((w, m, s, tag), (w, m, s, src, str(folder), a.max_distance, a.timeout,
                                                          overrides if tag == "new" else (), extra_env)))

    cache_file = out / "oracle.json"
    oracles: dict[str, dict[str, float]] = json.loads(cache_file.read_text()) if cache_file.exists() else {}
    need = sorted({(w, s) for w in worlds for s in seeds if f"{w}|{s}" not in oracles})
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=max(1, a.workers)) as ex:
        ofut = {key: ex.submit(oracle_distances, key) for key in need}
        results = dict(zip([k for k, _ in jobs], ex.map(run_episode_process, [j for _, j in jobs]), strict=True))
        for (w, s), f in ofut.items():
            try:
                oracles[f"{w}|{s}"] = f.result()
            except Exception as exc:  # noqa: BLE001 - a world the oracle refuses is reported, not fatal
                print(f"oracle {w} seed {s}: {exc}", file=sys.stderr)
    cache_file.write_text(json.dumps(oracles, indent=1))

    hdr = (f"{'world':30s} {'method':12s} {'code':4s} {'cov':>6s} {'dist m':>7s} {'d95/or':>6s} {'d99/or':>6s} "
           f"{'tot/d99':>7s} {'share':>5s} {'s/m':>6s} {'RTF':>6s} {'cpuRTF':>6s} {'wall s':>7s} {'bumps':>5s} termination")
    print(hdr)
    print("-" * len(hdr))
    rows: list[dict[str, Any]] = []
    for (w, m, s, tag), r in results.items():
        o = oracles.get(f"{w}|{s}", {})
        name = label_of(w) + (f" s{s}" if len(seeds) > 1 else "")
        if "error" in r:
            print(f"{name[:30]:30s} {m:12s} {tag:4s} ERROR {r['error']}")
            continue
        row = {"world": w, "method": m, "tag": tag, **r,
               "r95": ratio(r["d95"], o.get("or95", math.nan)), "r99": ratio(r["d99"], o.get("or99", math.nan)),
               "tail": ratio(r["distance_m"], r["d99"]), "spm": ratio(r["wall_s"], r["distance_m"]),
               "rtf": ratio(r["sim_s"], r["wall_s"]), "cpurtf": ratio(r["sim_s"], r["cpu_s"])}
        rows.append(row)
        print(f"{name[:30]:30s} {m:12s} {tag:4s} {100 * r['coverage']:6.2f} {r['distance_m']:7.1f} {fmt(row['r95'], '6.2f')} "
              f"{fmt(row['r99'], '6.2f')} {fmt(row['tail'], '7.2f')} {fmt(r['share'], '5.2f')} {fmt(row['spm'], '6.3f')} {fmt(row['rtf'], '6.0f')} "
              f"{fmt(row['cpurtf'], '6.0f')} {r['wall_s']:7.1f} {r.get('bumps', 0):5d} {r['termination']}")
    print()
    print(f"medians {'':23s} {'code':4s} {'cov':>6s} {'dist m':>7s} {'d95/or':>6s} {'d99/or':>6s} {'tot/d99':>7s} "
          f"{'share':>5s} {'s/m':>6s} {'RTF':>6s} {'cpuRTF':>6s} {'min RTF':>7s} {'sum wall s':>10s} {'min cov':>7s} "
          f"{'<99.5%':>6s} {'max d99/or':>10s} {'bumped':>6s} {'eps':>4s}")
    groups = [("", lambda w: True)]
    if any(w.startswith("generated:") for w in worlds) and not all(w.startswith("generated:") for w in worlds):
        groups = [(" maps", lambda w: not w.startswith("generated:")), (" gen", lambda w: w.startswith("generated:")),
                  (" all", lambda w: True)]
    for m in methods:
        for tag, _, _ in trees:
            for gname, keep in groups:
                rs = [r for r in rows if r["method"] == m and r["tag"] == tag and keep(r["world"])]
                if not rs:
                    continue
                med = {k: median([r[k] for r in rs]) for k in ("coverage", "distance_m", "r95", "r99", "tail", "share", "spm", "rtf", "cpurtf")}
                print(f"{(m + gname):30s} {tag:4s} {100 * med['coverage']:6.2f} {med['distance_m']:7.1f} {fmt(med['r95'], '6.2f')} "
                      f"{fmt(med['r99'], '6.2f')} {fmt(med['tail'], '7.2f')} {fmt(med['share'], '5.2f')} {fmt(med['spm'], '6.3f')} {fmt(med['rtf'], '6.0f')} "
                      f"{fmt(med['cpurtf'], '6.0f')} {fmt(min(r['rtf'] for r in rs), '7.0f')} {sum(r['wall_s'] for r in rs):10.1f} "
                      f"{100 * min(r['coverage'] for r in rs):7.2f} {sum(r['coverage'] < 0.995 for r in rs):6d} "
                      f"{fmt(max((r['r99'] for r in rs if math.isfinite(r['r99'])), default=math.nan), '10.2f')} "
                      f"{sum(r.get('bumps', 0) > 0 for r in rs):6d} {len(rs):4d}")
    print(f"\n{len(jobs)} episodes in {time.perf_counter() - t0:.0f} s with {a.workers} workers; folders under {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
