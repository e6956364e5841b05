"""``vlmexplore decisions score``: put every decision of a set to a selector, in metres of regret.

Each contender (a selector, or a VLM with its provider and model) answers every decision with the
same rules as in an episode: one chat per episode, decisions in episode order, the same time
bounds, faults and fallbacks. After each decision the chat is told what the *recorded* robot did
(which may not be what the contender chose): the off-policy limit of any offline benchmark, stated
in the output. ``fresh_chat`` asks every decision in a new chat instead.

A choice's regret is the candidate's continuation cost minus the best one's (from the set). A
reply that chooses nothing (``blacklist_all``) scores the decision's worst regret and counts as
invalid. Per contender: ``scores.jsonl`` (one row per decision, appended as it goes, so an
interrupted run resumes: finished episodes are kept, a half-scored episode is scored again from
its first decision, so that its chat is whole) and ``exchanges`` of a VLM under ``episodes/``.
The summary compares every contender with ``nearest`` (shortest path) and ``random`` (the mean
regret over the candidates) on the same decisions.
"""

from __future__ import annotations

import json
import logging
import math
import statistics
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from vlmexplore.core.config import Config, config_from_dict, set_value
from vlmexplore.core.errors import EpisodeStop, UserError
from vlmexplore.core.grid import OccupancyGrid
from vlmexplore.core.ports import Choice, DecisionContext, DecisionRecord, Frontier, Pose, Selector
from vlmexplore.decisions.fmt import BEST_WITHIN_M, DecisionSet, read_set
from vlmexplore.util.atomic import atomic_write
from vlmexplore.util.jsonsafe import jsonable
from vlmexplore.util.redact import env_secrets, redact, url_secrets

log = logging.getLogger(__name__)

OFF_POLICY = ("off-policy: every decision comes from the recorded rollout episode; after each one the chat "
              "is told what the recorded robot did, which may differ from the contender's choice")


@dataclass
class Contender:
    """One row of the comparison: a selector name and the config overrides that make it."""

    label: str
    selector: str
    overrides: list[str] = field(default_factory=list)
    replay_dir: str = ""  # a previous score output of a VLM contender: replay its exchanges


def _context(ds: DecisionSet, d: dict[str, Any], rng: np.random.Generator, radius: float) -> DecisionContext:
    g = ds.grid(d)
    grid = OccupancyGrid(g["data"], float(g["resolution"]), tuple(float(v) for v in g["origin"]))  # type: ignore[arg-type]
    pts, off = g["points"], g["offsets"]
    frontiers = [Frontier(index=i, goal=(c["goal"][0], c["goal"][1]), centroid=tuple(c.get("centroid", c["goal"])),  # type: ignore[arg-type]
                          points=pts[off[i]:off[i + 1]].astype(float), size=int(c["size"]),
                          distance_m=float(c["distance_m"])) for i, c in enumerate(d["candidates"])]
    pd = [math.inf if x is None else float(x) for x in d.get("path_distances") or [math.inf] * len(frontiers)]
    map_img = ds.image(d, "map")
    x, y, yaw = d.get("pose", [0.0, 0.0, 0.0])
    return DecisionContext(
        step=int(d.get("step", d["order"] + 1)), pose=Pose(float(x), float(y), float(yaw)), grid=grid,
        frontiers=frontiers, trajectory=np.zeros((0, 2)), scan_points=[],
        decision_points=[tuple(p) for p in d.get("decision_points", [])],  # type: ignore[misc]
        blacklist=[tuple(p) for p in d.get("blacklist", [])], history=[], rng=rng,  # type: ignore[misc]
        robot_radius_m=radius, capture=lambda i: ds.image(d, f"f{i}"), path_distances=lambda: list(pd),
        map_image=map_img,
    )


def nearest_index(d: dict[str, Any]) -> int:
    pd = [math.inf if x is None else float(x) for x in d.get("path_distances") or []]
    finite = [(v, i) for i, v in enumerate(pd) if math.isfinite(v)]
    return min(finite)[1] if finite else 0


def regret_of(d: dict[str, Any], index: int) -> tuple[float, bool]:
    """(regret in metres, valid) of choosing ``index`` at decision ``d``."""
    r = [float(v) for v in d["regret_m"]]
    if 0 <= index < len(r):
        return r[index], True
    return max(r), False


def _config(ds: DecisionSet, c: Contender, episode: str) -> Config:
    cfg = config_from_dict(ds.header.get("config") or {})
    cfg.vlm.replay_file = ""
    for item in c.overrides:
        key, _, value = item.partition("=")
        set_value(cfg, key.strip(), value.strip())
    if c.replay_dir:
        set_value(cfg, "vlm.provider", "replay")
        set_value(cfg, "vlm.replay_file", str(Path(c.replay_dir) / "episodes" / episode))
    return cfg


def _make_selector(c: Contender, cfg: Config, rng: np.random.Generator, out_dir: Path | None) -> Selector:
    from vlmexplore.runner.registry import selector_factory

    if c.selector == "rollout":
        raise UserError("the rollout reference needs a live simulation; its regret on a set is 0 by construction")
    sel: Selector = selector_factory(c.selector)(cfg, rng, out_dir)
    return sel


def _choose(sel: Selector, ctx: DecisionContext) -> Choice:
    try:
        return sel.choose(ctx)
    except UserError:
        raise
    except EpisodeStop as exc:  # e.g. vlm.on_error=stop: this decision has no answer
        return Choice(index=-1, reason=exc.termination, fallback=True,
                      events=[{"event": exc.termination, "error": str(exc)[:300]}])
    except Exception as exc:  # as in an episode: a selector error falls back to the nearest frontier
        log.warning("selector %s failed (%s); using the nearest frontier", getattr(sel, "name", "?"), exc)
        return Choice(index=0, reason="fallback:selector_error", fallback=True)


class _Progress:
    def __init__(self, total: int, label: str, enabled: bool) -> None:
        self.total, self.label, self.done = total, label, 0
        self.bar = None
        self.last = time.monotonic()
        self.enabled = enabled
        if enabled and sys.stderr.isatty():
            from tqdm import tqdm

            self.bar = tqdm(total=total, desc=label, unit="decision", leave=False)

    def step(self) -> None:
        self.done += 1
        if self.bar is not None:
            self.bar.update(1)
        elif self.enabled and (time.monotonic() - self.last > 5.0 or self.done == self.total):
            self.last = time.monotonic()
            print(f"decisions score: {self.label}: {self.done}/{self.total}", file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _score_one(ds: DecisionSet, c: Contender, out: Path, fresh_chat: bool, seed: int, progress: bool) -> list[dict[str, Any]]:
    folder = out / c.label
    folder.mkdir(parents=True, exist_ok=True)
    rows_path = folder / "scores.jsonl"
    done: dict[str, dict[str, Any]] = {}
    if rows_path.exists():
        for line in rows_path.read_text(encoding="utf-8").splitlines():
            try:
                r = json.loads(line)
                done[r["id"]] = r
            except (json.JSONDecodeError, KeyError, TypeError):
                continue
    episodes = ds.episodes()
    kept: list[dict[str, Any]] = []
    todo: list[tuple[int, list[dict[str, Any]]]] = []
    for k, group in enumerate(episodes):
        if all(d["id"] in done for d in group):
            kept.extend(done[d["id"]] for d in group)
        else:
            todo.append((k, group))
    atomic_write(rows_path, "".join(json.dumps(r) + "\n" for r in kept))
    secrets = env_secrets()
    bar = _Progress(sum(len(g) for _, g in todo), c.label, progress)
    rows = list(kept)
    try:
        with rows_path.open("a", encoding="utf-8") as fh:
            for k, group in todo:
                episode = group[0]["episode"]
                cfg = _config(ds, c, episode)
                secrets_here = secrets + url_secrets(cfg.vlm.base_url)
                rng = np.random.default_rng([seed, k])
                ep_dir = folder / "episodes" / episode
                sel: Selector | None = None
                for j, d in enumerate(group):
                    if sel is None or fresh_chat:
                        if sel is not None:
                            sel.close()
                        sub = ep_dir / f"{j:04d}" if fresh_chat else ep_dir
                        sel = _make_selector(c, cfg, rng, sub)
                    ctx = _context(ds, d, rng, cfg.sim.robot_radius_m)
                    choice = _choose(sel, ctx)
                    regret, valid = regret_of(d, choice.index)
                    row = {
                        "id": d["id"], "episode": episode, "contender": c.label, "choice": choice.index,
                        "valid": valid, "regret_m": round(regret, 4), "best": valid and regret <= BEST_WITHIN_M,
                        "nearest": nearest_index(d), "rollout": d.get("best"), "candidates": len(d["candidates"]),
                        "reason": choice.reason, "fallback": choice.fallback, "calls": choice.calls,
                        "tokens_in": choice.tokens_in, "tokens_out": choice.tokens_out,
                        "wait_s": round(choice.latency_s, 3), "reasoning": choice.reasoning[:500],
                    }
                    row = redact(jsonable(row), secrets_here)
                    fh.write(json.dumps(row) + "\n")
                    fh.flush()
                    rows.append(row)
                    bar.step()
                    chosen = int(d.get("chosen", d.get("best", 0)))
                    goal = tuple(d["candidates"][chosen]["goal"])
                    try:
                        sel.outcome(DecisionRecord(step=ctx.step, pose=ctx.pose, n_candidates=len(d["candidates"]),
                                                   choice=chosen, goal=goal, outcome=str(d.get("outcome", ""))))  # type: ignore[arg-type]
                    except Exception as exc:
                        log.warning("selector outcome() failed: %s", exc)
                if sel is not None:
                    sel.close()
    finally:
        bar.close()
    order = {d["id"]: i for i, d in enumerate(ds.decisions)}
    return sorted(rows, key=lambda r: order.get(r["id"], 0))


def summarise(ds: DecisionSet, label: str, rows: list[dict[str, Any]]) -> dict[str, Any]:
    regrets = [float(r["regret_m"]) for r in rows]
    return {
        "contender": label, "decisions": len(rows),
        "mean_regret_m": round(statistics.fmean(regrets), 3) if regrets else None,
        "median_regret_m": round(statistics.median(regrets), 3) if regrets else None,
        "best_share": round(sum(bool(r["best"]) for r in rows) / len(rows), 4) if rows else None,
        "invalid": sum(not r["valid"] for r in rows),
        "fallbacks": sum(bool(r["fallback"]) for r in rows),
        "calls": sum(int(r["calls"]) for r in rows),
        "tokens_in": sum(int(r["tokens_in"]) for r in rows),
        "tokens_out": sum(int(r["tokens_out"]) for r in rows),
        "wait_s": round(sum(float(r["wait_s"]) for r in rows), 2),
    }


def references(ds: DecisionSet) -> list[dict[str, Any]]:
    """``nearest``, ``random`` (expected over candidates) and ``rollout`` on the same decisions."""
    near = [regret_of(d, nearest_index(d))[0] for d in ds.decisions]
    rand = [statistics.fmean(float(v) for v in d["regret_m"]) for d in ds.decisions]
    rand_best = [sum(float(v) <= BEST_WITHIN_M for v in d["regret_m"]) / len(d["regret_m"]) for d in ds.decisions]
    n = len(ds.decisions)

    def row(label: str, vals: list[float], best: float) -> dict[str, Any]:
        return {"contender": label, "decisions": n, "mean_regret_m": round(statistics.fmean(vals), 3) if vals else None,
                "median_regret_m": round(statistics.median(vals), 3) if vals else None, "best_share": round(best, 4),
                "invalid": 0, "fallbacks": 0, "calls": 0, "tokens_in": 0, "tokens_out": 0, "wait_s": 0.0}

    return [
        row("nearest (reference)", near, sum(v <= BEST_WITHIN_M for v in near) / n if n else 0.0),
        row("random (expected)", rand, statistics.fmean(rand_best) if rand_best else 0.0),
        row("rollout (reference)", [0.0] * n, 1.0 if n else 0.0),
    ]


def table(rows: list[dict[str, Any]]) -> str:
    head = "| contender | decisions | mean regret (m) | median regret (m) | best choices | invalid | fallbacks | calls | tokens in/out | wait (s) |"
    lines = [head, "|" + "---|" * 10]
    for r in rows:
        best = "" if r["best_share"] is None else f"{100 * r['best_share']:.0f}%"
        lines.append(f"| {r['contender']} | {r['decisions']} | {r['mean_regret_m']} | {r['median_regret_m']} | {best} | "
                     f"{r['invalid']} | {r['fallbacks']} | {r['calls']} | {r['tokens_in']}/{r['tokens_out']} | {r['wait_s']} |")
    return "\n".join(lines)


def score_set(set_path: str | Path, contenders: list[Contender], out: str | Path, fresh_chat: bool = False,
              seed: int = 0, progress: bool = True) -> dict[str, Any]:
    ds = read_set(set_path)
    out = Path(out)
    labels = [c.label for c in contenders]
    if len(set(labels)) != len(labels):
        raise UserError(f"two contenders share a label: {', '.join(labels)}")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"--out {out}: cannot create it ({exc.strerror})") from None
    summaries = []
    for c in contenders:
        rows = _score_one(ds, c, out, fresh_chat, seed, progress)
        summaries.append(summarise(ds, c.label, rows))
    refs = references(ds)
    summary = {"set": str(ds.root), "set_version": ds.header.get("version"), "decisions": len(ds.decisions),
               "episodes": len(ds.episodes()), "chat": "fresh chat per decision" if fresh_chat else "one chat per episode",
               "note": OFF_POLICY, "best_within_m": BEST_WITHIN_M, "contenders": summaries, "references": refs}
    atomic_write(out / "summary.json", json.dumps(jsonable(summary), indent=1))
    atomic_write(out / "table.md", table(summaries + refs) + "\n\n" + OFF_POLICY + "\n")
    return summary
