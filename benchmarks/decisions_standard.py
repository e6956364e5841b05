"""The standard decision set's size and spread, and the geometric references scored on it.

    python benchmarks/decisions_standard.py [--set SET] [--out FILE]

Prints (and writes to ``--out``, ``benchmarks/results/decisions_standard.md``): how many decisions
the set holds and how many are scored (the rest by the reason they are kept out), per world kind
and decision kind; the candidates per scored decision; the spread of the candidates' costs; how
often the first candidate *shown* is the nearest (shuffled numbering) against how often the
first candidate *recorded* is (the robot's own order, nearest first); then the table of
``vlmexplore decisions score --selector nearest,random,gain`` on it.
"""

from __future__ import annotations

import argparse
import platform
import subprocess
import sys
import tempfile
from collections import Counter
from pathlib import Path

import numpy as np

from vlmexplore import __version__
from vlmexplore.decisions.fmt import builtin_set, read_set, scored_candidates, shuffled
from vlmexplore.decisions.score import Contender, nearest_pick, score_set, table

HERE = Path(__file__).resolve().parent


def _commit() -> str:
    try:
        out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, cwd=HERE,
                             check=False)
        return out.stdout.strip() or "unknown"
    except OSError:
        return "unknown"


def _kind(world: str) -> str:
    return world.split(":")[1] if world.startswith("generated:") else "real map"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--set", default=str(builtin_set()))
    ap.add_argument("--out", default=str(HERE / "results" / "decisions_standard.md"))
    args = ap.parse_args()
    ds = read_set(args.set)
    worlds = {e.name: e.world for e in ds.episodes_by_name.values()}
    reasons: Counter[str] = Counter()
    by_world: Counter[str] = Counter()
    by_kind: Counter[str] = Counter()
    ks, spread, first_near, first_near_raw, inv_k = [], [], [], [], []
    for d in ds.decisions:
        offered, why = scored_candidates(d)
        reasons[why or "scored"] += 1
        if why:
            continue
        by_world[_kind(worlds[d.episode])] += 1
        by_kind[d.kind] += 1
        costs = [d.cost_m[i] for i in offered]
        ks.append(len(offered))
        spread.append(max(costs) - min(costs))
        near = nearest_pick(d, offered)
        first_near.append(shuffled(d, offered, 0)[0] == near)
        first_near_raw.append(offered[0] == near)
        inv_k.append(1 / len(offered))
    h = ds.header
    lines = [
        "# The standard decision set",
        "",
        "- command: `python benchmarks/decisions_standard.py`",
        f"- vlmexplore {__version__}, commit {_commit()}, Python {platform.python_version()}, "
        f"{platform.machine()} ({platform.system()})",
        f"- set: made by `{h.get('command')}`; loop configuration {h['loop_config_hash']}, preset {h['preset']}",
        f"- {len(ds.decisions)} decisions from {len(ds.episodes_by_name)} episodes on "
        f"{len(set(worlds.values()))} worlds; scored: {reasons['scored']}; kept out: "
        + ", ".join(f"{n} {k.replace('_', ' ')}" for k, n in sorted(reasons.items()) if k != "scored"),
        "- scored decisions per world kind: " + ", ".join(f"{k} {n}" for k, n in sorted(by_world.items())),
        "- scored decisions per decision kind: " + ", ".join(f"{k} {n}" for k, n in sorted(by_kind.items())),
        f"- candidates per scored decision: median {np.median(ks):.0f}, "
        + ", ".join(f"{k}: {n}" for k, n in sorted(Counter(ks).items())),
        f"- spread of the candidates' costs (largest minus least): median {np.median(spread):.1f} m, "
        f"quartiles {np.percentile(spread, 25):.1f} / {np.percentile(spread, 75):.1f} m, largest {max(spread):.1f} m",
        f"- the first candidate shown is the nearest in {100 * np.mean(first_near):.1f} % of scored decisions "
        f"(1/k: {100 * np.mean(inv_k):.1f} %); in the robot's own order it would be {100 * np.mean(first_near_raw):.1f} %",
        "",
    ]
    with tempfile.TemporaryDirectory() as tmp:
        summary = score_set(args.set, [Contender("nearest", "nearest"), Contender("random", "random"),
                                       Contender("gain", "gain")], Path(tmp), progress=False)
    lines += ["`vlmexplore decisions score --selector nearest,random,gain` (fresh chats, shuffle seed 0, "
              "bootstrap seed 0):", "", table(summary["contenders"] + summary["references"]), "",
              summary["scored"] + "."]
    text = "\n".join(lines) + "\n"
    print(text)
    Path(args.out).write_text(text, encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
