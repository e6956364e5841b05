"""``vlmexplore decisions score``: put every decision of a set to a contender, in metres of regret.

What a contender is shown, and what it is not:

- the decision's candidates that have a path on the robot's map, in a shuffled order (seeded by
  ``--shuffle-seed`` and the decision's id only: every contender sees the same numbering, and it
  says nothing of the costs or of the recorded choice);
- the annotated map drawn from the robot's map, path and contours with the contender's own drawing
  settings, and one image per candidate rendered by the simulator at the recorded pose (or read
  from the set when it stores images);
- by default each decision in a fresh chat. ``chat="episode"`` keeps one chat per episode, in
  order, and tells it nothing about what happened after each answer (the drawn path of the next
  decision still shows where the recorded robot went).

Decisions after the coverage target (every choice costs 0), decisions with fewer than two
reachable candidates and decisions whose candidates all cost within 0.5 m of each other are not
put to a contender; they are counted apart. A choice's regret is its cost minus the least cost of
the candidates shown. A reply that chooses nothing scores the worst regret and counts as invalid.

A contender's folder (``<out>/<label>/``) holds ``key.json`` (the set's content hash and every
setting that changes the answers), ``scores.jsonl`` (one row per decision, appended as it goes)
and a VLM's exchanges under ``x/``. A folder whose key differs is refused; a killed run resumes
from its rows (an unfinished decision, or in chat mode an unfinished episode, is asked again from
the start, its partial record removed first, so that the folder replays).
"""

from __future__ import annotations

import json
import logging
import math
import re
import shutil
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from vlmexplore.core.config import Config, loop_config_hash, make_config
from vlmexplore.core.errors import EpisodeStop, UserError
from vlmexplore.core.grid import OccupancyGrid
from vlmexplore.core.ports import Choice, DecisionContext, Frontier, Pose, Selector
from vlmexplore.decisions.fmt import (
    BEST_WITHIN_M,
    Decision,
    DecisionSet,
    expected_random,
    read_set,
    scored_candidates,
    shuffled,
)
from vlmexplore.util import stats
from vlmexplore.util.atomic import atomic_write
from vlmexplore.util.jsonsafe import jsonable
from vlmexplore.util.redact import env_secrets, redact, url_secrets
from vlmexplore.util.untrusted import UntrustedFolder

log = logging.getLogger(__name__)

CHATS = ("fresh", "episode")
KEY_FILE = "key.json"
SCORES = "scores.jsonl"
NOTE = ("off-policy: every decision comes from the recorded rollout episode; candidates are shuffled per decision "
        "and nothing of the costs or of the recorded choice is shown")


@dataclass
class Contender:
    """One row of the comparison: a selector and the config overrides that make it."""

    label: str
    selector: str
    overrides: list[str] = field(default_factory=list)
    replay_dir: str = ""  # a previous score output folder of a VLM contender: replay its exchanges

    @property
    def folder_name(self) -> str:
        return safe_label(self.label)


def safe_label(label: str) -> str:
    """A folder name any file system takes (letters, digits, ``. _ + -``)."""
    name = re.sub(r"[^A-Za-z0-9._+-]+", "-", label).strip("-.")
    return name[:100] or "contender"


def scoring_config(ds: DecisionSet, c: Contender) -> Config:
    """The contender's config: the set's preset by name (its drawing rules), then the user's
    overrides. Nothing of the set's own config is applied (a set is data, not configuration)."""
    cfg = make_config(ds.preset, None, list(c.overrides))
    cfg.vlm.replay_file = ""
    return cfg


def _frontiers(d: Decision, order: list[int], contours: np.ndarray) -> tuple[list[Frontier], list[Frontier]]:
    offsets = np.cumsum([0] + [int(c["points"]) for c in d.candidates] + [int(f["points"]) for f in d.raw.get("frontiers", [])])
    pose = d.pose

    def fr(i: int, src: dict[str, Any], k: int) -> Frontier:
        g = (float(src["goal"][0]), float(src["goal"][1]))
        return Frontier(index=i, goal=g, centroid=(float(src["centroid"][0]), float(src["centroid"][1])),
                        points=contours[offsets[k]:offsets[k + 1]], size=int(src["size"]),
                        distance_m=float(src.get("distance_m", math.hypot(g[0] - pose[0], g[1] - pose[1]))))

    shown = [fr(j, d.candidates[i], i) for j, i in enumerate(order)]
    others = [fr(-1, f, len(d.candidates) + k) for k, f in enumerate(d.raw.get("frontiers", []))]
    return shown, others


def make_context(ds: DecisionSet, d: Decision, order: list[int], rng: np.random.Generator, radius: float,
                 view: Callable[[float, float, float], np.ndarray] | None) -> DecisionContext:
    """What a selector is shown at decision ``d``, candidates numbered in ``order``."""
    a = ds.arrays(d)
    g = d.raw["grid"]
    ox, oy, oyaw = (float(v) for v in g["origin"])
    grid = OccupancyGrid(np.array(a["grid"]), float(g["resolution"]), (ox, oy, oyaw))
    shown, others = _frontiers(d, order, a["contours"])
    pd = [float(d.candidates[i]["path_m"]) for i in order]
    x, y, yaw = d.pose

    def capture(j: int) -> np.ndarray:
        if ds.images == "stored":
            return ds.stored_image(d, order[j])
        if view is None:
            raise UserError("this contender needs images but no world view was built")
        gx, gy = shown[j].goal
        return view(x, y, math.atan2(gy - y, gx - x))

    return DecisionContext(
        step=d.step, pose=Pose(x, y, yaw), grid=grid, frontiers=shown, trajectory=a["trajectory"],
        scan_points=[tuple(p) for p in d.raw.get("scan_points", [])],  # type: ignore[misc]
        decision_points=[tuple(p) for p in d.raw.get("decision_points", [])],  # type: ignore[misc]
        blacklist=[tuple(p) for p in d.raw.get("blacklist", [])], history=[], rng=rng,  # type: ignore[misc]
        robot_radius_m=radius, capture=capture, path_distances=lambda: list(pd),
        all_frontiers=shown + others, kind=d.kind,
    )


def nearest_pick(d: Decision, offered: list[int]) -> int:
    """The candidate with the shortest path (the ``nearest`` rule), as an index of ``d``."""
    return min(offered, key=lambda i: (float(d.candidates[i]["path_m"]), i))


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
    except Exception as exc:  # as in an episode: a selector error falls back to the first candidate shown
        log.warning("selector %s failed (%s); counted as a fallback to the first candidate shown",
                    getattr(sel, "name", "?"), exc)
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


def sampled(ds: DecisionSet, n: int, seed: int) -> list[Decision]:
    """The decisions a run puts to its contenders: all of them (``n`` = 0), or ``n`` of the scored
    ones drawn by ``seed``, in set order (a quick look at a model)."""
    if n <= 0:
        return list(ds.decisions)
    scored = [d for d in ds.decisions if not scored_candidates(d)[1]]
    if n >= len(scored):
        return scored
    pick = set(np.random.default_rng([seed, 7]).choice(len(scored), size=n, replace=False).tolist())
    return [d for i, d in enumerate(scored) if i in pick]


def contender_key(ds: DecisionSet, c: Contender, cfg: Config, chat: str, seed: int, shuffle_seed: int,
                  sample: int = 0) -> dict[str, Any]:
    """Every setting that changes a contender's answers (a score folder is keyed on it)."""
    v = cfg.vlm
    key: dict[str, Any] = {"set": ds.content_hash, "contender": c.label, "selector": c.selector, "chat": chat,
                           "seed": seed, "shuffle_seed": shuffle_seed, "sample": sample,
                           "overrides": sorted(c.overrides)}
    if c.selector == "vlm":
        key.update(provider=v.provider, model=v.model, base_url=v.base_url, prompt=v.prompt,
                   replay=c.replay_dir and str(Path(c.replay_dir).name))
    return key


def contender_keys(out: Path) -> list[tuple[Path, dict[str, Any]]]:
    """Every contender folder of a score output with its ``key.json`` (unreadable ones left out)."""
    found = []
    for key_file in sorted(out.glob(f"*/{KEY_FILE}")):
        try:
            key = json.loads(key_file.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
        if isinstance(key, dict):
            found.append((key_file.parent, key))
    return found


def _check_key(folder: Path, key: dict[str, Any]) -> None:
    path = folder / KEY_FILE
    if path.exists():
        try:
            old = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            old = None
        if old != key:
            diff = sorted(k for k in set(key) | set(old or {}) if (old or {}).get(k) != key.get(k)) if isinstance(old, dict) else ["key"]
            raise UserError(f"{folder} holds scores made with other settings ({', '.join(diff)}); "
                            "give another --out, or remove that folder to score again")
    else:
        folder.mkdir(parents=True, exist_ok=True)
        atomic_write(path, json.dumps(jsonable(key), indent=1))


def _read_rows(path: Path) -> dict[str, dict[str, Any]]:
    done: dict[str, dict[str, Any]] = {}
    if path.exists():
        for line in path.read_text(encoding="utf-8", errors="replace").splitlines():
            try:
                r = json.loads(line)
                done[str(r["id"])] = r
            except (ValueError, KeyError, TypeError):
                continue  # a line cut short by a kill
    return done


def _count(events: list[dict[str, Any]], name: str) -> int:
    return sum(1 for e in events if e.get("event") == name)


def score_contender(ds: DecisionSet, c: Contender, out: Path, chat: str = "fresh", seed: int = 0,
                    shuffle_seed: int = 0, progress: bool = True, sample: int = 0) -> list[dict[str, Any]]:
    """Score ``c`` on every decision of ``ds`` (resuming from ``out/<label>``); its rows in set order."""
    cfg = scoring_config(ds, c)
    folder = out / c.folder_name
    _check_key(folder, contender_key(ds, c, cfg, chat, seed, shuffle_seed, sample))
    rows_path = folder / SCORES
    done = _read_rows(rows_path)
    position = {d.id: i for i, d in enumerate(ds.decisions)}
    chosen = {d.id for d in sampled(ds, sample, seed)}
    groups = [[d for d in g if d.id in chosen] for g in ds.episodes()]
    groups = [g for g in groups if g]
    units: list[list[Decision]] = groups if chat == "episode" else [[d] for g in groups for d in g]
    kept = [done[d.id] for u in units if all(d.id in done for d in u) for d in u]
    todo = [u for u in units if not all(d.id in done for d in u)]
    atomic_write(rows_path, "".join(json.dumps(r) + "\n" for r in kept))
    secrets = env_secrets() + url_secrets(cfg.vlm.base_url)
    needs_images = c.selector == "vlm" and ds.images == "render"
    views: dict[str, Any] = {}
    bar = _Progress(sum(len(u) for u in todo), c.label, progress)
    rows = list(kept)
    try:
        with rows_path.open("a", encoding="utf-8") as fh:
            for unit in todo:
                unit_name = unit[0].episode if chat == "episode" else unit[0].id
                x_dir = folder / "x" / unit_name
                if x_dir.exists():
                    shutil.rmtree(x_dir)  # a partial record of a killed run: asked again from its start
                ep = ds.episodes_by_name[unit[0].episode]
                if needs_images and ep.name not in views:
                    from vlmexplore.runner.views import world_viewer

                    views.clear()
                    views[ep.name] = world_viewer(ep.world, ep.seed, ep.random_start, cfg)
                ucfg = cfg
                if c.replay_dir:
                    ucfg = make_config(ds.preset, None, list(c.overrides) + ["vlm.provider=replay"])
                    ucfg.vlm.replay_file = str(replay_path(Path(c.replay_dir), c.folder_name, unit_name))
                rng = np.random.default_rng([seed, position[unit[0].id]])
                _score_unit(ds, c, unit, ucfg, rng, x_dir, views.get(ep.name), secrets, chat, shuffle_seed, fh, rows, bar)
    finally:
        bar.close()
    return sorted(rows, key=lambda r: position.get(r["id"], 0))


def _score_unit(ds: DecisionSet, c: Contender, unit: list[Decision], ucfg: Config, rng: np.random.Generator,
                x_dir: Path, view: Any, secrets: list[str], chat: str, shuffle_seed: int, fh: Any,
                rows: list[dict[str, Any]], bar: _Progress) -> None:
    """Ask one chat's decisions (one in a fresh chat, an episode's in chat mode), appending their
    rows; the selector is closed however this ends (an interrupt included)."""
    sel: Selector | None = None
    try:
        for d in unit:
            offered, excluded = scored_candidates(d)
            row: dict[str, Any] = {"id": d.id, "episode": d.episode, "kind": d.kind, "contender": c.label,
                                   "excluded": excluded, "candidates": len(offered)}
            if not excluded:
                order = shuffled(d, offered, shuffle_seed)
                if sel is None:
                    sel = _make_selector(c, ucfg, rng, x_dir)
                ctx = make_context(ds, d, order, rng, ucfg.sim.robot_radius_m, view)
                choice = _choose(sel, ctx)
                provider = getattr(sel, "provider", None)
                row.update(_row(d, offered, order, choice, str(getattr(provider, "model", "") or "")))
            row = redact(jsonable(row), secrets)
            fh.write(json.dumps(row) + "\n")
            fh.flush()
            rows.append(row)
            bar.step()
            if chat == "fresh" and sel is not None:
                sel.close()
                sel = None
    finally:
        if sel is not None:
            sel.close()


def _row(d: Decision, offered: list[int], order: list[int], choice: Choice, model: str = "") -> dict[str, Any]:
    """What a contender's answer to ``d`` scores (its candidates shown in ``order``); a VLM's
    counts are its selector's own for this decision (``Choice.record["vlm_counts"]``)."""
    vc = choice.record.get("vlm_counts") or {}
    least = min(d.cost_m[i] for i in offered)
    worst = max(d.cost_m[i] for i in offered) - least
    valid = 0 <= choice.index < len(order)
    picked = order[choice.index] if valid else -1
    regret = d.cost_m[picked] - least if valid else worst
    near = nearest_pick(d, offered)
    return {
        "shown": order, "choice": choice.index, "picked": picked, "valid": valid,
        "regret_m": round(regret, 4), "best": valid and regret <= BEST_WITHIN_M,
        "nearest_regret_m": round(d.cost_m[near] - least, 4),
        "random_regret_m": round(expected_random(d, offered), 4),
        "random_best": round(sum(d.cost_m[i] - least <= BEST_WITHIN_M for i in offered) / len(offered), 4),
        "reason": choice.reason, "fallback": choice.fallback, "calls": int(vc.get("requests", choice.calls)),
        "invalid_replies": int(vc.get("invalid_replies", _count(choice.events, "invalid_reply"))),
        "corrections": int(vc.get("corrected", 0)), "retries": int(vc.get("retries", _count(choice.events, "retry"))),
        "context_resets": int(vc.get("context_resets", 0)),
        "tokens_in": choice.tokens_in, "tokens_out": choice.tokens_out,
        "wait_s": round(choice.latency_s, 3), "model": model,
        "reasoning": choice.reasoning[:500],
    }


def replay_root(replay_dir: Path) -> Path:
    """The contender folder a replay reads: ``replay_dir`` itself when it holds a ``key.json``,
    else its one VLM contender folder."""
    if (replay_dir / KEY_FILE).is_file():
        return replay_dir
    found = [folder for folder, key in contender_keys(replay_dir) if key.get("selector") == "vlm"]
    if len(found) != 1:
        what = "no VLM contender" if not found else f"{len(found)} VLM contenders ({', '.join(p.name for p in found)})"
        raise UserError(f"--vlm-replay {replay_dir}: holds {what}; give the contender's folder itself")
    return found[0]


def replay_path(replay_dir: Path, folder_name: str, unit: str) -> Path:
    """The record of one chat of an earlier score output (``<contender>/x/<unit>``), checked to lie
    inside it."""
    root = replay_root(replay_dir)
    return UntrustedFolder(root, f"replay folder {root}", UserError).path(f"x/{unit}", "record")


# ---- summaries ---------------------------------------------------------------------------------

def _interval(iv: stats.Interval) -> dict[str, Any]:
    return {"estimate": _round(iv.estimate), "low": _round(iv.low), "high": _round(iv.high)}


def _round(x: float | None, nd: int = 3) -> float | None:
    return None if x is None or not math.isfinite(x) else round(float(x), nd)


def summarise(label: str, rows: list[dict[str, Any]], seed: int = 0) -> dict[str, Any]:
    """A contender's statistics over its scored decisions (bootstrap intervals, the paired
    difference to ``nearest`` with a paired permutation test; :mod:`vlmexplore.util.stats`)."""
    scored = [r for r in rows if not r.get("excluded")]
    excluded: dict[str, int] = {}
    for r in rows:
        if r.get("excluded"):
            excluded[r["excluded"]] = excluded.get(r["excluded"], 0) + 1
    regrets = np.array([float(r["regret_m"]) for r in scored])
    near = np.array([float(r["nearest_regret_m"]) for r in scored])
    rng = np.random.default_rng(seed)
    out: dict[str, Any] = {"contender": label, "decisions": len(scored), "excluded": excluded}
    if len(scored):
        out["mean_regret_m"] = _interval(stats.mean_ci(regrets, rng))
        out["median_regret_m"] = _interval(stats.median_ci(regrets, rng))
        out["best_share"] = _interval(stats.share_ci(int(sum(bool(r["best"]) for r in scored)), len(scored)))
        diff = stats.paired_difference(regrets, near, rng)
        need = stats.decisions_needed(regrets - near)
        out["vs_nearest"] = {"mean_difference_m": _interval(diff.diff), "p_value": _round(diff.p_value, 4),
                             "differing": diff.n_differing,
                             "decisions_needed": int(need) if math.isfinite(need) else None}
    for k in ("calls", "invalid_replies", "corrections", "retries", "context_resets", "tokens_in", "tokens_out"):
        out[k] = int(sum(int(r.get(k) or 0) for r in scored))
    out["fallbacks"] = int(sum(bool(r.get("fallback")) for r in scored))
    out["invalid"] = int(sum(not r.get("valid", True) for r in scored))
    out["wait_s"] = round(sum(float(r.get("wait_s") or 0) for r in scored), 2)
    models = sorted({str(r.get("model")) for r in scored if r.get("model")})
    if models:
        out["models"] = models
    return out


def references(ds: DecisionSet, seed: int = 0, decisions: list[Decision] | None = None) -> list[dict[str, Any]]:
    """``nearest`` (the shortest path), ``random`` (its expected regret) and ``rollout`` (0 by
    construction) on the same scored decisions, with the same statistics."""
    rows_near: list[dict[str, Any]] = []
    rows_rand: list[dict[str, Any]] = []
    for d in ds.decisions if decisions is None else decisions:
        offered, excluded = scored_candidates(d)
        base: dict[str, Any] = {"id": d.id, "excluded": excluded}
        if excluded:
            rows_near.append(base)
            rows_rand.append(base)
            continue
        least = min(d.cost_m[i] for i in offered)
        nr = d.cost_m[nearest_pick(d, offered)] - least
        rr = expected_random(d, offered)
        rb = sum(d.cost_m[i] - least <= BEST_WITHIN_M for i in offered) / len(offered)
        rows_near.append({**base, "regret_m": nr, "nearest_regret_m": nr, "best": nr <= BEST_WITHIN_M})
        rows_rand.append({**base, "regret_m": rr, "nearest_regret_m": nr, "best": rb >= 0.5, "_best_share": rb})
    near = summarise("nearest", rows_near, seed)
    rand = summarise("random (expected)", rows_rand, seed)
    scored = [r for r in rows_rand if not r.get("excluded")]
    if scored:  # the expected share of best choices, not the share of decisions where half are best
        share = float(np.mean([r["_best_share"] for r in scored]))
        rand["best_share"] = {"estimate": round(share, 3), "low": None, "high": None}
    roll = summarise("rollout", [{**r, "regret_m": 0.0, "best": True} for r in rows_near], seed)
    return [near, rand, roll]


def _ci(v: dict[str, Any] | None, pct: bool = False) -> str:
    if not v:
        return ""
    f = (lambda x: f"{100 * x:.0f}%") if pct else (lambda x: f"{x:.2f}")
    est = "" if v.get("estimate") is None else f(v["estimate"])
    if v.get("low") is None or v.get("high") is None:
        return est
    return f"{est} [{f(v['low'])}, {f(v['high'])}]"


def table(rows: list[dict[str, Any]]) -> str:
    head = ("| contender | decisions | mean regret (m) [95% CI] | median regret (m) [95% CI] | best choices [95% CI] "
            "| vs nearest (m) [95% CI] | p | decisions needed | invalid replies | corrections | fallbacks | calls "
            "| tokens in/out | wait (s) |")
    lines = [head, "|" + "---|" * 14]
    for r in rows:
        vs = r.get("vs_nearest") or {}
        need = vs.get("decisions_needed")
        need_s = "" if r["contender"] == "nearest" else ("–" if need is None else f"{need}")
        lines.append(
            f"| {r['contender']} | {r['decisions']} | {_ci(r.get('mean_regret_m'))} | {_ci(r.get('median_regret_m'))} | "
            f"{_ci(r.get('best_share'), pct=True)} | {'' if r['contender'] == 'nearest' else _ci(vs.get('mean_difference_m'))} | "
            f"{'' if vs.get('p_value') is None or r['contender'] == 'nearest' else vs['p_value']} | {need_s} | "
            f"{r.get('invalid_replies', 0)} | {r.get('corrections', 0)} | {r.get('fallbacks', 0)} | {r.get('calls', 0)} | "
            f"{r.get('tokens_in', 0)}/{r.get('tokens_out', 0)} | {r.get('wait_s', 0)} |")
    return "\n".join(lines)


def excluded_line(ref: dict[str, Any], total: int) -> str:
    ex = ref.get("excluded") or {}
    parts = ", ".join(f"{n} {k.replace('_', ' ')}" for k, n in sorted(ex.items()))
    return f"{ref['decisions']} of {total} decisions scored" + (f"; kept out: {parts}" if parts else "")


def stale_note(ds: DecisionSet) -> str:
    """One line when the set was made under another loop configuration than today's preset, else ""."""
    now = loop_config_hash(make_config(ds.preset))
    made = str(ds.header.get("loop_config_hash"))
    if made == now:
        return ""
    return (f"note: this set was made under loop configuration {made}, not today's `{ds.preset}` preset ({now}); "
            "its costs describe that loop")


def score_set(set_path: str | Path | DecisionSet, contenders: list[Contender], out: str | Path, chat: str = "fresh",
              seed: int = 0, shuffle_seed: int = 0, progress: bool = True, sample: int = 0) -> dict[str, Any]:
    """Score every contender and write ``summary.json`` and ``table.md`` over every contender the
    folder holds for this set (earlier ones are kept)."""
    if chat not in CHATS:
        raise UserError(f"--chat must be one of {', '.join(CHATS)}, got {chat!r}")
    ds = set_path if isinstance(set_path, DecisionSet) else read_set(set_path)
    out = Path(out)
    names = [c.folder_name for c in contenders]
    if len(set(names)) != len(names):
        raise UserError(f"two contenders share a label: {', '.join(c.label for c in contenders)}")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"--out {out}: cannot create it ({exc.strerror})") from None
    if sample < 0:
        raise UserError(f"--sample must be 0 (every decision) or a positive number, got {sample}")
    for c in contenders:
        score_contender(ds, c, out, chat, seed, shuffle_seed, progress, sample)
    return write_summary(ds, out, chat, seed, shuffle_seed, sample)


def write_summary(ds: DecisionSet, out: Path, chat: str, seed: int, shuffle_seed: int, sample: int = 0) -> dict[str, Any]:
    """``summary.json`` and ``table.md`` of every finished contender in ``out`` scored on this set
    with the same sample; the references on the same decisions."""
    wanted = sampled(ds, sample, seed)
    wanted_ids = {d.id for d in wanted}
    summaries = []
    for folder, key in contender_keys(out):
        if key.get("set") != ds.content_hash or key.get("sample", 0) != sample:
            continue
        rows = [r for r in _read_rows(folder / SCORES).values() if r.get("id") in wanted_ids]
        if len(rows) < len(wanted):
            continue  # interrupted: resumes on the next run
        summaries.append(summarise(str(key.get("contender")), rows, seed))
    refs = references(ds, seed, wanted)
    if any(s["contender"] == "nearest" for s in summaries):
        refs = [r for r in refs if r["contender"] != "nearest"]
    scored_line = excluded_line(references(ds, seed)[0], len(ds.decisions))
    if sample:
        scored_line += f"; a sample of {len(wanted)} of them put to each contender (seed {seed})"
    summary: dict[str, Any] = {"set": str(ds.root), "set_hash": ds.content_hash, "set_version": ds.header.get("version"),
               "loop_config_hash": ds.header.get("loop_config_hash"), "stale": stale_note(ds),
               "decisions": len(ds.decisions), "episodes": len(ds.episodes()),
               "chat": chat, "shuffle_seed": shuffle_seed, "sample": sample, "bootstrap_seed": seed, "note": NOTE,
               "best_within_m": BEST_WITHIN_M, "scored": scored_line,
               "contenders": summaries, "references": refs}
    atomic_write(out / "summary.json", json.dumps(jsonable(summary), indent=1))
    atomic_write(out / "table.md", table(summaries + refs) + "\n\n" + scored_line + ".\n" + NOTE + ".\n"
                 + (summary["stale"] + ".\n" if summary["stale"] else ""))
    return summary
