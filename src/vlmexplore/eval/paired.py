"""Paired comparisons of whole episodes: each method against a baseline on the same world, start
and seed, in distance to 95 % and 99 % coverage (``paired.csv``, ``pairs.csv``, ``paired.md``).

Episodes pair when they share world, preset, seed and start pose (``result.json``'s ``start``,
to the millimetre): with ``--random-start`` a seed chooses one start for every method, so each
pair differs only in the method. A group is every episode of one (world, preset, seed, start);
a method's value there is its distance to the coverage level, and an episode that never reached
the level (or ended in an error) is counted by :func:`~vlmexplore.util.stats.penalize_failures`
over its group (the rule in :data:`~vlmexplore.util.stats.FAILURE_RULE`), never dropped.

For each method, level and scope (all pairs, then each world), with every number from
:mod:`vlmexplore.util.stats` on a generator seeded afresh with ``seed`` (so a row does not depend on
what else is in the table): the mean difference method - baseline with its bootstrap interval
(``scipy.stats.bootstrap``, BCa), the two-sided sign-flip p (``scipy.stats.permutation_test``),
how many pairs each side won, the ratio of mean distances with its paired bootstrap interval, and
how many pairs a paired test would need to detect a difference of the observed size.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from vlmexplore import __version__
from vlmexplore.core.config import loop_config_hash
from vlmexplore.core.errors import UserError
from vlmexplore.eval.plots import method_order
from vlmexplore.util.atomic import atomic_write
from vlmexplore.util.stats import (
    FAILURE_RULE,
    N_RESAMPLES,
    decisions_needed,
    paired_difference,
    penalize_failures,
    ratio_ci,
)

LEVELS = (0.95, 0.99)
SUMMARY_COLUMNS = [
    "scope", "method", "baseline", "level", "pairs", "method_failed", "baseline_failed",
    "method_mean_m", "baseline_mean_m", "diff_mean_m", "diff_low_m", "diff_high_m", "diff_ci",
    "p_value", "p_exact", "differing", "method_lower", "baseline_lower", "ratio", "ratio_low",
    "ratio_high", "pairs_needed",
]
PAIR_COLUMNS = [
    "world", "preset", "seed", "start", "level", "method", "baseline", "method_reached",
    "baseline_reached", "method_to_level_m", "baseline_to_level_m", "method_total_m", "baseline_total_m", "method_m",
    "baseline_m", "diff_m",
    "method_folder", "baseline_folder",
]


@dataclass
class PairedTable:
    baseline: str
    levels: tuple[float, ...]
    seed: int
    n_resamples: int
    summary: list[dict[str, Any]] = field(default_factory=list)
    pairs: list[dict[str, Any]] = field(default_factory=list)
    unpaired: list[str] = field(default_factory=list)  # folders with no baseline episode to pair with
    groups: int = 0


def episode_context(result: dict[str, Any], labels: dict[str, Any]) -> dict[str, Any]:
    """What pairing and the header need from an episode beyond its results.csv row."""
    return {
        "start": result.get("start"),
        "overrides": labels.get("overrides") or [],
        "random_start": labels.get("random_start"),
        "loop_config_hash": loop_config_hash(result["config"]) if isinstance(result.get("config"), dict) else "",
    }


def _start_key(start: Any) -> str:
    if isinstance(start, (list, tuple)) and len(start) >= 2:
        try:
            return " ".join(f"{float(v):.3f}" for v in start[:3])
        except (TypeError, ValueError):
            pass
    return "?"


def _num(value: Any) -> float:
    """A results.csv number: a float of episode_metrics or the text of the file; NaN when blank."""
    if value is None or value == "" or isinstance(value, bool):
        return math.nan
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan


def _value(row: dict[str, Any], level: float) -> tuple[float, bool, float]:
    """(distance towards the level, reached, the distance to the level or NaN) of one episode: the
    distance to the level when reached, else its whole distance driven (0 when unknown)."""
    d = _num(row.get(f"d{round(level * 100):d}_m"))
    reached = row.get("status") == "ok" and math.isfinite(d)
    if reached:
        return d, True, d
    driven = _num(row.get("distance_m"))
    return (driven if math.isfinite(driven) and driven >= 0 else 0.0), False, math.nan


def _summary(scope: str, method: str, table: PairedTable, level: float,
             pairs: list[dict[str, Any]]) -> dict[str, Any]:
    a = np.array([p["method_m"] for p in pairs], dtype=float)
    b = np.array([p["baseline_m"] for p in pairs], dtype=float)
    res = paired_difference(a, b, np.random.default_rng(table.seed), n_resamples=table.n_resamples)
    ratio = ratio_ci(a, b, np.random.default_rng(table.seed), n_resamples=table.n_resamples)
    return {
        "scope": scope, "method": method, "baseline": table.baseline, "level": round(level * 100),
        "pairs": res.n,
        "method_failed": sum(not p["method_reached"] for p in pairs),
        "baseline_failed": sum(not p["baseline_reached"] for p in pairs),
        "method_mean_m": float(a.mean()) if a.size else math.nan,
        "baseline_mean_m": float(b.mean()) if b.size else math.nan,
        "diff_mean_m": res.diff.estimate, "diff_low_m": res.diff.low, "diff_high_m": res.diff.high,
        "diff_ci": res.diff.method, "p_value": res.p_value, "p_exact": res.exact,
        "differing": res.n_differing, "method_lower": res.a_lower, "baseline_lower": res.b_lower,
        "ratio": ratio.estimate, "ratio_low": ratio.low, "ratio_high": ratio.high,
        "pairs_needed": decisions_needed(a - b) if a.size else math.nan,
    }


def check_baseline(rows: Sequence[dict[str, Any]], baseline: str) -> list[str]:
    """The methods of ``rows`` in the report's order; UserError when ``baseline`` is not one."""
    methods = method_order(sorted({str(r["method"]) for r in rows}))
    if baseline not in methods:
        raise UserError(f"--paired-to {baseline}: no {baseline} episodes to pair with "
                        f"(methods: {', '.join(methods)})")
    return methods


def paired_comparison(rows: Sequence[dict[str, Any]], context: dict[str, dict[str, Any]], baseline: str,
                      levels: Sequence[float] = LEVELS, seed: int = 0,
                      n_resamples: int = N_RESAMPLES) -> PairedTable:
    """Pair every method's episodes with ``baseline``'s (results.csv rows; ``context`` maps a row's
    ``folder`` to :func:`episode_context`). Raises UserError when ``baseline`` ran no episode or
    one pairing key holds two episodes of a method."""
    methods = check_baseline(rows, baseline)
    table = PairedTable(baseline=baseline, levels=tuple(levels), seed=seed, n_resamples=n_resamples)
    groups: dict[tuple[str, str, int, str], dict[str, dict[str, Any]]] = {}
    for r in rows:
        start = _start_key(context.get(str(r.get("folder")), {}).get("start"))
        key = (str(r["world"]), str(r.get("preset") or ""), int(r["seed"]), start)
        group = groups.setdefault(key, {})
        if str(r["method"]) in group:
            raise UserError(f"two {r['method']} episodes of {key[0]} seed {key[2]} from the same start "
                            f"({group[str(r['method'])].get('folder')}, {r.get('folder')}): report them apart")
        group[str(r["method"])] = r
    table.groups = len(groups)
    others = [m for m in methods if m != baseline]
    for level in levels:
        by_method: dict[str, list[dict[str, Any]]] = {m: [] for m in others}
        for (world, preset, seed_, start), group in sorted(groups.items()):
            names = list(group)
            raw = [_value(group[m], level) for m in names]
            counted = dict(zip(names, penalize_failures([v for v, _, _ in raw], [ok for _, ok, _ in raw]),
                               strict=True))
            info = dict(zip(names, raw, strict=True))
            for m in others:
                if m not in group:
                    continue
                if baseline not in group:
                    if level == levels[0]:
                        table.unpaired.append(str(group[m].get("folder")))
                    continue
                pair = {
                    "world": world, "preset": preset, "seed": seed_, "start": start, "level": round(level * 100),
                    "method": m, "baseline": baseline,
                    "method_reached": info[m][1], "baseline_reached": info[baseline][1],
                    "method_to_level_m": info[m][2], "baseline_to_level_m": info[baseline][2],
                    "method_total_m": _num(group[m].get("distance_m")),
                    "baseline_total_m": _num(group[baseline].get("distance_m")),
                    "method_m": float(counted[m]), "baseline_m": float(counted[baseline]),
                    "diff_m": float(counted[m] - counted[baseline]),
                    "method_folder": group[m].get("folder"), "baseline_folder": group[baseline].get("folder"),
                }
                by_method[m].append(pair)
                table.pairs.append(pair)
        for m in others:
            if not by_method[m]:
                continue
            table.summary.append(_summary("all", m, table, level, by_method[m]))
        for world in sorted({p["world"] for ps in by_method.values() for p in ps}):
            for m in others:
                sel = [p for p in by_method[m] if p["world"] == world]
                if sel:
                    table.summary.append(_summary(world, m, table, level, sel))
    return table


def _cell(value: Any) -> str:
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        if math.isnan(value):
            return ""
        if math.isinf(value):
            return "inf"
        return f"{value:.6g}"
    return str(value)


def _csv(columns: list[str], rows: list[dict[str, Any]]) -> str:
    buf = io.StringIO(newline="")
    wr = csv.writer(buf)
    wr.writerow(columns)
    for r in rows:
        wr.writerow([_cell(r.get(c, "")) for c in columns])
    return buf.getvalue()


def _m(value: float, digits: int = 2) -> str:
    return "–" if not math.isfinite(value) else f"{value:.{digits}f}"


def _interval(est: float, low: float, high: float, digits: int = 2, signed: bool = False) -> str:
    sign = "+" if signed else ""
    if not math.isfinite(est):
        return "–"
    if not (math.isfinite(low) and math.isfinite(high)):
        return f"{est:{sign}.{digits}f}"
    return f"{est:{sign}.{digits}f} [{low:{sign}.{digits}f}, {high:{sign}.{digits}f}]"


def _diff(s: dict[str, Any]) -> str:
    return _interval(s["diff_mean_m"], s["diff_low_m"], s["diff_high_m"], signed=True)


def _p(s: dict[str, Any]) -> str:
    p = s["p_value"]
    if not math.isfinite(p):
        return "–"
    text = f"{p:.3f}" if p >= 0.001 else "< 0.001"
    return text + (" (exact)" if s["p_exact"] and s["differing"] else "")


def _needed(value: float) -> str:
    if math.isnan(value):
        return "–"
    return "never (mean 0)" if math.isinf(value) else f"{value:.0f}"


def paired_markdown(table: PairedTable, header: dict[str, Any]) -> str:
    """``paired.md``: where the numbers come from, then one table per level (all pairs) and one
    per level and world."""
    b = table.baseline
    out = [f"# Paired differences to `{b}` in distance to coverage", ""]
    out.append(f"- command: `{header.get('command') or 'build_report(..., paired_to=...)'}`")
    out.append(f"- vlmexplore {__version__}; presets: {', '.join(header.get('presets') or []) or '–'}; "
               f"overrides: {', '.join(header.get('overrides') or []) or 'none'}")
    out.append(f"- loop configuration (vlmexplore.core.config.loop_config_hash; every episode's full config is in "
               f"its result.json): {', '.join(header.get('loop_config_hashes') or []) or 'unknown'}")
    out.append(f"- worlds ({len(header.get('worlds') or [])}): {', '.join(header.get('worlds') or [])}")
    out.append(f"- seeds: {', '.join(map(str, header.get('seeds') or []))}; starts: {header.get('starts')}; "
               f"methods: {', '.join(header.get('methods') or [])}")
    out.append(f"- {table.groups} world/start/seed groups; {len(table.unpaired)} episodes without a `{b}` "
               "episode to pair with" + (f" ({', '.join(table.unpaired[:5])}{' ...' if len(table.unpaired) > 5 else ''})"
                                         if table.unpaired else ""))
    out.append(f"- failures: {FAILURE_RULE} (a group is one world/start/seed, all methods); an episode "
               "that ended in an error counts as not reached")
    out.append(f"- intervals: 95 % bootstrap (scipy.stats.bootstrap, BCa, percentile where BCa is undefined; "
               f"{table.n_resamples} resamples, seed {table.seed}) over pairs; p: two-sided paired sign-flip "
               "test (scipy.stats.permutation_test, permutation_type='samples'; exact where every flip is "
               "enumerated); pairs needed: to detect the observed mean difference with a paired test at "
               "alpha 0.05 and power 0.8 (normal approximation)")
    out.append("")
    cols = ("| method | pairs | not reached (method / base) | mean (m) | base mean (m) | "
            "difference (m) [95 % CI] | p | lower: method / base | ratio [95 % CI] | pairs needed |")
    for level in table.levels:
        lv = round(level * 100)
        rows = [s for s in table.summary if s["level"] == lv and s["scope"] == "all"]
        out += [f"## Distance to {lv} %, all pairs", "", cols, "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
        for s in rows:
            out.append(f"| {s['method']} | {s['pairs']} | {s['method_failed']} / {s['baseline_failed']} | "
                       f"{_m(s['method_mean_m'])} | {_m(s['baseline_mean_m'])} | {_diff(s)} | "
                       f"{_p(s)} | {s['method_lower']} / {s['baseline_lower']} | {_interval(s['ratio'], s['ratio_low'], s['ratio_high'], 3)} | "
                       f"{_needed(s['pairs_needed'])} |")
        out.append("")
    for level in table.levels:
        lv = round(level * 100)
        rows = [s for s in table.summary if s["level"] == lv and s["scope"] != "all"]
        if not rows:
            continue
        out += [f"## Distance to {lv} %, per world", "",
                "| world | method | pairs | not reached (method / base) | mean (m) | base mean (m) | "
                "difference (m) [95 % CI] | p |", "|---|---|---:|---:|---:|---:|---:|---:|"]
        for s in rows:
            out.append(f"| {s['scope']} | {s['method']} | {s['pairs']} | {s['method_failed']} / {s['baseline_failed']} | "
                       f"{_m(s['method_mean_m'])} | {_m(s['baseline_mean_m'])} | {_diff(s)} | "
                       f"{_p(s)} |")
        out.append("")
    if any(s["pairs"] < 10 for s in table.summary):
        out.append("Fewer than 10 pairs: a bootstrap interval cannot reach beyond the differences observed and "
                   "covers less than it says; the exact p is the fairer guide there.")
        out.append("")
    out.append("difference: method - base, negative when the method needs less distance; ratio: method's mean "
               "over base's mean. Every pair is listed in pairs.csv, every summary in paired.csv.")
    return "\n".join(out) + "\n"


def write_paired(dest: Path, rows: Sequence[dict[str, Any]], context: dict[str, dict[str, Any]], baseline: str,
                 command: str | None = None, seed: int = 0, n_resamples: int = N_RESAMPLES) -> dict[str, Path]:
    """paired.csv, pairs.csv and paired.md into ``dest``; returns their paths."""
    table = paired_comparison(rows, context, baseline, seed=seed, n_resamples=n_resamples)
    ctx = [context.get(str(r.get("folder")), {}) for r in rows]
    randoms = {c.get("random_start") for c in ctx}
    header = {
        "command": command,
        "worlds": sorted({str(r["world"]) for r in rows}),
        "seeds": sorted({int(r["seed"]) for r in rows}),
        "methods": method_order(sorted({str(r["method"]) for r in rows})),
        "presets": sorted({str(r.get("preset") or "") for r in rows}),
        "overrides": sorted({str(o) for c in ctx for o in c.get("overrides") or []}),
        "loop_config_hashes": sorted({str(c.get("loop_config_hash")) for c in ctx if c.get("loop_config_hash")}),
        "starts": "random, chosen by the seed" if randoms == {True} else
                  "the world's start" if randoms <= {False, None} else "mixed (random and the world's)",
    }
    out = {
        "paired": dest / "paired.csv",
        "pairs": dest / "pairs.csv",
        "paired_md": dest / "paired.md",
    }
    atomic_write(out["paired"], _csv(SUMMARY_COLUMNS, table.summary))
    atomic_write(out["pairs"], _csv(PAIR_COLUMNS, table.pairs))
    atomic_write(out["paired_md"], paired_markdown(table, header))
    return out
