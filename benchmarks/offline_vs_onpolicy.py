"""Offline regret on a decision set beside the paired on-policy difference of whole episodes.

    python benchmarks/offline_vs_onpolicy.py [--set SET] [--paired DIR] [--out FILE]

Scores ``nearest`` and ``gain`` on the decision set (the standard set by default; ``random`` is
its expected regret, ``rollout`` 0 by construction), then, for every world the set and the paired
bench (``benchmarks/results/onpolicy`` by default, written by ``bench --paired-to nearest``) both
cover, prints per selector: the mean offline regret per scored decision, the mean over the set's
episodes of the summed regret, the difference of the summed regret to ``nearest``'s, and the
on-policy paired difference to ``nearest`` in distance to 99 % (and 95 %) with its interval.
Writes the same as Markdown to ``--out`` (``benchmarks/results/offline_vs_onpolicy.md``).
"""

from __future__ import annotations

import argparse
import csv
import json
import subprocess
import sys
import tempfile
from collections import defaultdict
from pathlib import Path

import numpy as np

from vlmexplore import __version__
from vlmexplore.decisions.fmt import builtin_set, read_set
from vlmexplore.decisions.score import Contender, score_set
from vlmexplore.worlds.label import world_label

HERE = Path(__file__).resolve().parent
SELECTORS = ("nearest", "gain", "random", "rollout")


def _commit() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                              cwd=HERE, check=False).stdout.strip() or "unknown"
    except OSError:
        return "unknown"


def _shown(path: Path) -> str:
    """A path as the repository names it (never this machine's own folders)."""
    try:
        return path.resolve().relative_to(HERE.parent).as_posix()
    except ValueError:
        return path.name


def offline(set_path: Path) -> dict[str, dict[str, dict[str, float]]]:
    """world label -> selector -> {per_decision, per_episode, decisions, episodes}."""
    ds = read_set(set_path)
    world_of = {e.name: world_label(e.world) for e in ds.episodes_by_name.values()}
    with tempfile.TemporaryDirectory() as tmp:
        score_set(set_path, [Contender("nearest", "nearest"), Contender("gain", "gain")], Path(tmp), progress=False)
        rows = {c: [json.loads(x) for x in (Path(tmp) / c / "scores.jsonl").read_text().splitlines()]
                for c in ("nearest", "gain")}
    per: dict[str, dict[str, dict[str, list[float]]]] = defaultdict(lambda: defaultdict(lambda: defaultdict(list)))
    for sel, rs in (("nearest", rows["nearest"]), ("gain", rows["gain"])):
        for r in rs:
            if not r["excluded"]:
                per[world_of[r["episode"]]][sel][r["episode"]].append(float(r["regret_m"]))
    for r in rows["nearest"]:
        if not r["excluded"]:
            per[world_of[r["episode"]]]["random"][r["episode"]].append(float(r["random_regret_m"]))
            per[world_of[r["episode"]]]["rollout"][r["episode"]].append(0.0)
    out: dict[str, dict[str, dict[str, float]]] = {}
    for world, sels in per.items():
        out[world] = {}
        for sel, eps in sels.items():
            values = [v for vs in eps.values() for v in vs]
            out[world][sel] = {"per_decision": float(np.mean(values)), "per_episode": float(np.mean([sum(v) for v in eps.values()])),
                               "decisions": len(values), "episodes": len(eps)}
    return out


def onpolicy(paired_dir: Path) -> dict[tuple[str, str, str], dict[str, str]]:
    """(world, method, level) -> the row of ``paired.csv``."""
    with (paired_dir / "paired.csv").open(newline="") as fh:
        return {(r["scope"], r["method"], r["level"]): r for r in csv.DictReader(fh)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--set", default=str(builtin_set()))
    ap.add_argument("--paired", default=str(HERE / "results" / "onpolicy"))
    ap.add_argument("--out", default=str(HERE / "results" / "offline_vs_onpolicy.md"))
    args = ap.parse_args()
    off = offline(Path(args.set))
    on = onpolicy(Path(args.paired))
    worlds = sorted(w for w in off if any(k[0] == w for k in on))
    lines = [
        "# Offline regret beside whole episodes",
        "",
        f"- command: `python benchmarks/offline_vs_onpolicy.py --set {Path(args.set).name} --paired {Path(args.paired).name}`",
        f"- vlmexplore {__version__}, commit {_commit()}, Python {sys.version.split()[0]}",
        f"- offline: the decision set `{Path(args.set).name}` (scored decisions only); `random` is the expected "
        "regret over the candidates shown, `rollout` 0 by construction",
        f"- on-policy: `{_shown(Path(args.paired))}/paired.csv` (paired to `nearest`, per world; see its paired.md)",
        "",
        "| world | selector | offline: decisions (episodes) | mean regret per decision (m) | summed per episode (m) "
        "| summed, minus nearest's (m) | on-policy to 99 %: minus nearest (m) [95 % CI] | to 95 % (m) |",
        "|---|---|---:|---:|---:|---:|---:|---:|",
    ]
    for w in worlds:
        base = off[w]["nearest"]["per_episode"]
        for sel in SELECTORS:
            o = off[w].get(sel)
            if o is None:
                continue
            r99, r95 = on.get((w, sel, "99")), on.get((w, sel, "95"))
            if sel == "nearest":
                p99 = p95 = "0 (the base)"
            else:
                p99 = (f"{float(r99['diff_mean_m']):+.2f} [{float(r99['diff_low_m']):+.2f}, {float(r99['diff_high_m']):+.2f}]"
                       if r99 else "not run")
                p95 = f"{float(r95['diff_mean_m']):+.2f}" if r95 else "not run"
            lines.append(f"| {w} | {sel} | {o['decisions']} ({o['episodes']}) | {o['per_decision']:.2f} | "
                         f"{o['per_episode']:.2f} | {o['per_episode'] - base:+.2f} | {p99} | {p95} |")
    text = "\n".join(lines) + "\n"
    print(text)
    Path(args.out).write_text(text, encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
