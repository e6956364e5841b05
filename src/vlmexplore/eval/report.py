"""Reports over any set of episode folders: results.csv, table.md, figures, GIFs, report.html.

``build_report(root)`` finds every folder under ``root`` with a ``result.json`` (temp folders of
a bench, whose names start with '.', are skipped) and writes into ``root`` (or ``out``):

- ``results.csv``: one row per episode (the columns of :func:`metrics.episode_metrics`);
- ``table.md``: the paper's Table I (mean ± std over seeds of distance and exploration %, per
  world and method), then a table of the other metrics;
- ``figures/``: ``fig5_scatter.png``, ``fig6_coverage.png``, ``paths_<world>.png``,
  ``revisits_<world>.png``, ``anim_<world>__<method>__seed<N>.gif``, and ``strips/``: the frontier
  image strips (``decision_NNNN_strip.jpg``) of the episodes shown, copied from their ``vlm/images/``;
- ``report.html``: all of it on one page that opens from disk (relative links, or every image
  inlined as base64 with ``embed=True``).
"""

from __future__ import annotations

import base64
import csv
import html
import io
import logging
import math
import re
import shutil
import statistics
import time
import zipfile
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from vlmexplore import __version__
from vlmexplore.eval.animate import animate_episode
from vlmexplore.eval.groups import group_label, is_replay, variant
from vlmexplore.eval.metrics import Episode, EpisodeError, episode_metrics, find_episodes, load_episode
from vlmexplore.eval.paired import check_baseline, episode_context, write_paired
from vlmexplore.eval.plots import (
    coverage_curves_figure,
    group_of,
    method_order,
    paths_figure,
    pick_episode,
    revisits_figure,
    scatter_figure,
)
from vlmexplore.util.atomic import atomic_write

log = logging.getLogger(__name__)

COLUMNS = [
    "world", "method", "selector", "preset", "variant", "replay", "group", "seed", "status", "termination", "coverage", "distance_m",
    "d90_m", "d95_m", "d99_m", "t90_s", "t95_s", "t99_s", "decisions", "sim_time_s", "wall_time_s",
    "realtime_factor", "vlm_calls", "vlm_wait_s", "vlm_tokens_in", "vlm_tokens_out", "vlm_fallbacks",
    "revisit_points", "revisited_frac", "revisit_max", "trajectory_distance_m", "error", "folder",
]


def slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "-", text).strip("-") or "x"


def collect(root: Path) -> list[Episode]:
    episodes = []
    for folder in find_episodes(root):
        try:
            episodes.append(load_episode(folder))
        except EpisodeError as exc:
            log.warning("skipping %s", exc)
    return episodes


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return "" if not math.isfinite(value) else f"{value:.6g}"
    return str(value)


def write_results_csv(rows: list[dict[str, Any]], path: Path) -> Path:
    buf = io.StringIO(newline="")
    wr = csv.writer(buf)
    wr.writerow(COLUMNS)
    for r in rows:
        wr.writerow([_fmt(r.get(c, "")) for c in COLUMNS])
    atomic_write(path, buf.getvalue())
    return path


def _mean_std(values: list[float], scale: float = 1.0) -> str:
    v = [x * scale for x in values if isinstance(x, (int, float)) and math.isfinite(x)]
    if not v:
        return "–"
    if len(v) == 1:
        return f"{v[0]:.2f}"
    return f"{statistics.mean(v):.2f} ± {statistics.stdev(v):.2f}"


def _mean(values: list[float], scale: float = 1.0, digits: int = 1) -> str:
    v = [x * scale for x in values if isinstance(x, (int, float)) and math.isfinite(x)]
    if not v:
        return "–"
    return f"{statistics.mean(v):.{digits}f}"


def table_rows(rows: list[dict[str, Any]]) -> tuple[list[str], list[str]]:
    """The worlds, and the groups (method, preset, config differences, replay) in the paper's order."""
    worlds = sorted({str(r["world"]) for r in rows})
    methods = method_order([group_of(r) for r in rows])
    return worlds, methods


def table_markdown(rows: list[dict[str, Any]], per_table: int = 3) -> str:
    """Table I: rows are groups (a method with its preset, its config differences from the preset
    and whether it is a replay; see :mod:`.groups`), column pairs are worlds (Dist. m, Expl. %),
    mean ± std over the seeds that finished (failed episodes are counted apart). Best exploration
    per world in bold where two or more groups have one."""
    worlds, methods = table_rows(rows)
    presets = sorted({str(r.get("preset") or "") for r in rows} - {""})
    out = ["# Total distance traveled vs. final exploration percentage", ""]
    out.append("Mean ± sample standard deviation over seeds; failed episodes are left out and counted "
               "under the table. A row per method and preset (in brackets, with any config value that "
               "differs from the preset's, and 'replay' for VLM answers replayed from a recorded run: a "
               "replay is not another seed). Best mean exploration per world in bold. "
               f"Presets: {', '.join(presets) if presets else 'not recorded'}.")
    out.append("")
    for i in range(0, len(worlds), per_table):
        chunk = worlds[i : i + per_table]
        head = "| Method (preset) | " + " | ".join(f"{w} Dist. (m) | {w} Expl. (%)" for w in chunk) + " |"
        sep = "|---|" + "|".join(["---:", "---:"] * len(chunk)) + "|"
        out += [head, sep]
        best: dict[str, float] = {}
        for w in chunk:
            means = []
            for m in methods:
                v = [r["coverage"] for r in rows if r["world"] == w and group_of(r) == m and r["status"] == "ok"]
                v = [x for x in v if isinstance(x, float) and math.isfinite(x)]
                if v:
                    means.append(statistics.mean(v))
            best[w] = max(means) if len(means) > 1 else math.nan  # nothing to compare with one
        for m in methods:
            cells = []
            for w in chunk:
                sel = [r for r in rows if r["world"] == w and group_of(r) == m and r["status"] == "ok"]
                d = _mean_std([r["distance_m"] for r in sel])
                cov = [r["coverage"] for r in sel if isinstance(r["coverage"], float) and math.isfinite(r["coverage"])]
                c = _mean_std(cov, 100.0)
                if cov and math.isclose(statistics.mean(cov), best[w]):
                    c = f"**{c}**"
                cells += [d, c]
            out.append(f"| {m} | " + " | ".join(cells) + " |")
        out.append("")
    failed = [r for r in rows if r["status"] != "ok"]
    n_seeds = {(r["world"], group_of(r)): 0 for r in rows}
    for r in rows:
        if r["status"] == "ok":
            n_seeds[(r["world"], group_of(r))] += 1
    counts = sorted(set(n_seeds.values()))
    out.append(f"Seeds per cell: {', '.join(map(str, counts)) if counts else '0'}. "
               f"Episodes: {len(rows)}, failed: {len(failed)}.")
    out.append("")
    out += ["## Other metrics (means over finished seeds)", ""]
    out.append("| World | Method (preset) | ok/all | d90 (m) | d95 (m) | d99 (m) | t90 (s) | t99 (s) | decisions | "
               "revisited (%) | VLM calls | wall (s) | real-time x | terminations |")
    out.append("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|")
    for w in worlds:
        for m in methods:
            sel_all = [r for r in rows if r["world"] == w and group_of(r) == m]
            if not sel_all:
                continue
            sel = [r for r in sel_all if r["status"] == "ok"]
            terms: dict[str, int] = {}
            for r in sel_all:
                key = str(r["termination"] or r["status"])
                terms[key] = terms.get(key, 0) + 1

            def reach(col: str, sel: list[dict[str, Any]] = sel) -> str:
                vals = [r[col] for r in sel]
                hit = [v for v in vals if isinstance(v, float) and math.isfinite(v)]
                text = _mean(hit)
                return text if len(hit) == len(vals) else f"{text} ({len(hit)}/{len(vals)})"

            out.append(
                f"| {w} | {m} | {len(sel)}/{len(sel_all)} | {reach('d90_m')} | {reach('d95_m')} | {reach('d99_m')} | "
                f"{reach('t90_s')} | {reach('t99_s')} | {_mean([r['decisions'] for r in sel])} | "
                f"{_mean([r['revisited_frac'] for r in sel], 100.0)} | {_mean([r['vlm_calls'] for r in sel])} | "
                f"{_mean([r['wall_time_s'] for r in sel], digits=2)} | {_mean([r['realtime_factor'] for r in sel], digits=0)} | "
                f"{', '.join(f'{k} {v}' for k, v in sorted(terms.items()))} |"
            )
    out.append("")
    out.append("dNN: distance driven when coverage first reached NN% (interpolated in coverage.csv); "
               "tNN: sim time at that distance (trajectory.csv). (k/n): reached in k of n runs.")
    if failed:
        out += ["", "## Failed episodes", ""]
        for r in failed:
            err = str(r.get("error") or "").replace("|", "/").splitlines()
            out.append(f"- {r['world']} / {group_of(r)} / seed {r['seed']}: {err[0] if err else 'no error text'}")
    return "\n".join(out) + "\n"


def _md_table_to_html(md: str) -> str:
    """The tables and paragraphs of table.md as HTML (a small subset of Markdown)."""
    parts: list[str] = []
    lines = md.splitlines()
    i = 0

    def inline(text: str) -> str:
        text = html.escape(text)
        return re.sub(r"\*\*(.+?)\*\*", r"<b>\1</b>", text)

    while i < len(lines):
        line = lines[i]
        if line.startswith("|"):
            rows = []
            while i < len(lines) and lines[i].startswith("|"):
                rows.append([c.strip() for c in lines[i].strip().strip("|").split("|")])
                i += 1
            body = rows[2:] if len(rows) > 1 else []
            parts.append("<table><thead><tr>" + "".join(f"<th>{inline(c)}</th>" for c in rows[0]) + "</tr></thead><tbody>"
                         + "".join("<tr>" + "".join(f"<td>{inline(c)}</td>" for c in r) + "</tr>" for r in body)
                         + "</tbody></table>")
            continue
        if line.startswith("## "):
            parts.append(f"<h3>{inline(line[3:])}</h3>")
        elif line.startswith("# "):
            parts.append(f"<h2>{inline(line[2:])}</h2>")
        elif line.startswith("- "):
            items = []
            while i < len(lines) and lines[i].startswith("- "):
                items.append(f"<li>{inline(lines[i][2:])}</li>")
                i += 1
            parts.append("<ul>" + "".join(items) + "</ul>")
            continue
        elif line.strip():
            parts.append(f"<p>{inline(line)}</p>")
        i += 1
    return "\n".join(parts)


def _img(path: Path, base: Path, embed: bool, alt: str) -> str:
    if embed:
        mime = {".gif": "image/gif", ".jpg": "image/jpeg", ".jpeg": "image/jpeg"}.get(path.suffix, "image/png")
        data = base64.b64encode(path.read_bytes()).decode("ascii")
        src = f"data:{mime};base64,{data}"
    else:
        src = path.relative_to(base).as_posix()
    return f'<figure><img src="{html.escape(src)}" alt="{html.escape(alt)}"><figcaption>{html.escape(alt)}</figcaption></figure>'


MAX_STRIPS = 6  # frontier strips shown per episode


def copy_strips(world: str, episodes: list[Episode], figs: Path, limit: int = MAX_STRIPS) -> list[tuple[Path, str]]:
    """The paper's Figure 4(e) for ``world``: the frontier image strips of each method's shown
    episode (its first ``limit`` decisions with images), copied under ``figs/strips/``, with captions."""
    out: list[tuple[Path, str]] = []
    for m in method_order([e.method for e in episodes if e.world == world]):
        ep = pick_episode([e for e in episodes if e.world == world and e.method == m])
        if ep is None:
            continue
        found = sorted((ep.path / "vlm" / "images").glob("decision_*_strip.jpg"))
        if not found:
            continue
        by_number = {d.get("decision"): d for d in ep.decisions}
        folder = figs / "strips" / f"{slug(world)}__{slug(ep.method)}__seed{ep.seed}"
        for src in found[:limit]:
            try:
                n = int(src.name.split("_")[1])
                folder.mkdir(parents=True, exist_ok=True)
                dst = folder / src.name
                shutil.copyfile(src, dst)
            except (ValueError, OSError) as exc:
                log.warning("skipping frontier strip %s: %s", src, exc)
                continue
            d = by_number.get(n, {})
            choice, reason = d.get("choice"), str(d.get("reason") or "")
            what = f"frontier {choice} chosen" if isinstance(choice, int) and choice >= 0 else "no frontier chosen"
            out.append((dst, f"{world}, {ep.method} seed {ep.seed}, decision {n}: {what}"
                        + (f" ({reason})" if reason else "")))
        if len(found) > limit and out:
            last, caption = out[-1]
            out[-1] = (last, f"{caption} (the first {limit} of {len(found)}; all are in the episode's vlm/images/)")
    return out


DRAW_ERRORS = (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile)  # damaged files of an episode


def drawing_problem(ep: Episode) -> str:
    """Why the episode's files cannot be drawn ('' when they can): a damaged or empty
    episode.npz (a disk that filled up, a run killed while writing)."""
    path = ep.path / "episode.npz"
    if not path.exists():
        return ""
    try:
        with path.open("rb") as fh, np.load(fh, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except (*DRAW_ERRORS, AttributeError, TypeError) as exc:  # the last two: not an .npz archive at all
        return f"episode.npz unreadable: {type(exc).__name__}"
    cells = arrays.get("world_cells")
    if cells is not None and (cells.ndim != 2 or cells.size == 0):
        return f"episode.npz: world_cells of shape {cells.shape}"
    for key in ("navigable", "revealed"):
        if cells is not None and key in arrays and arrays[key].shape != cells.shape:
            return f"episode.npz: {key} of shape {arrays[key].shape}, the world {cells.shape}"
    return ""


def _add_group(row: dict[str, Any], ep: Episode, notes: list[str], undrawable: set[Path]) -> None:
    """The row's group columns (:mod:`.groups`); an episode whose files cannot be drawn is noted."""
    row.update(group=group_label(ep.method, ep.result), variant=variant(ep.result), replay=is_replay(ep.result))
    why = drawing_problem(ep)
    if why:
        undrawable.add(ep.path)
        notes.append(f"{row['folder']}: left out of the figures ({why})")
        log.warning("%s", notes[-1])


def _shown_as_groups(episodes: list[Episode], undrawable: set[Path]) -> list[Episode]:
    """The episodes the figures draw, each labelled with its group, so that every figure, legend
    and caption shows the method with its preset (and config differences, replay)."""
    out = []
    for ep in episodes:
        if ep.path not in undrawable:
            ep.labels = {**ep.labels, "method": group_label(ep.method, ep.result)}
            out.append(ep)
    return out


T = TypeVar("T")


def _guarded(notes: list[str], what: str, make: Callable[[], T | None]) -> T | None:
    """``make()``, or None with a note when an episode's files turn out damaged on the way."""
    try:
        return make()
    except DRAW_ERRORS as exc:
        notes.append(f"{what}: not drawn ({type(exc).__name__}: {exc})")
        log.warning("%s", notes[-1])
        return None


CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;margin:24px auto;max-width:1200px;color:#222}
table{border-collapse:collapse;margin:8px 0 16px;font-size:13px}th,td{border:1px solid #ccc;padding:3px 7px}
th{background:#f3f3f3}td{text-align:right}td:first-child,td:nth-child(2){text-align:left}
figure{margin:12px 0}img{max-width:100%;border:1px solid #eee}figcaption{font-size:12px;color:#555}
.small{font-size:12px;color:#666}
"""


def build_report(root: str | Path, out: str | Path | None = None, animate: bool = True, embed: bool = False,
                 max_animations: int | None = None, max_strips: int = MAX_STRIPS,
                 progress: Callable[[str], None] | None = None, paired_to: str | None = None,
                 command: str | None = None) -> dict[str, Any]:
    """Write results.csv, table.md, figures and report.html for every episode under ``root``;
    ``progress(text)`` is told each step as it begins. ``paired_to``: also paired.csv, pairs.csv
    and paired.md, every method against that one (:mod:`vlmexplore.eval.paired`; ``command`` is
    the command line written at their top)."""
    step = progress or (lambda text: None)
    t0 = time.perf_counter()
    base = Path(root)
    dest = Path(out) if out is not None else base
    dest.mkdir(parents=True, exist_ok=True)
    step("reading episodes")
    episodes = collect(base)
    if not episodes:
        raise EpisodeError(f"no episode folders (with result.json) under {base}")
    notes: list[str] = []  # what could not be drawn, and why
    undrawable: set[Path] = set()
    rows = []
    context: dict[str, dict[str, Any]] = {}
    for ep in episodes:
        row = episode_metrics(ep)
        try:
            row["folder"] = ep.path.resolve().relative_to(base.resolve()).as_posix()
        except ValueError:
            row["folder"] = str(ep.path)
        _add_group(row, ep, notes, undrawable)
        rows.append(row)
    if paired_to is not None:
        check_baseline(rows, paired_to)  # before anything is written
        context = {r["folder"]: episode_context(ep.result, ep.labels) for r, ep in zip(rows, episodes, strict=True)}
    order = method_order([str(x["method"]) for x in rows])
    rows.sort(key=lambda r: (str(r["world"]), order.index(str(r["method"])), r["seed"]))
    write_results_csv(rows, dest / "results.csv")
    md = table_markdown(rows)
    (dest / "table.md").write_text(md, encoding="utf-8")
    paired_md = ""
    if paired_to is not None:
        step(f"paired differences to {paired_to}")
        paired_files = write_paired(dest, rows, context, paired_to, command=command)
        paired_md = paired_files["paired_md"].read_text(encoding="utf-8")
    figs = dest / "figures"
    figs.mkdir(exist_ok=True)
    made: dict[str, Any] = {"results": dest / "results.csv", "table": dest / "table.md", "world_figures": {}}
    if paired_to is not None:
        made.update(paired_files)
    ok_rows = [r for r in rows if r["status"] == "ok"]
    episodes = _shown_as_groups(episodes, undrawable)
    presets = ", ".join(sorted({str(r.get("preset") or "") for r in rows} - {""})) or "not recorded"
    if ok_rows:
        step(f"Figures 5 and 6 of {len(episodes)} episodes")
        made["scatter"] = scatter_figure(rows, figs / "fig5_scatter.png")
        coverage = _guarded(notes, "Figure 6", partial(coverage_curves_figure, episodes, figs / "fig6_coverage.png"))
        if coverage is not None:
            made["coverage"] = coverage
    worlds = sorted({e.world for e in episodes})
    anims: list[Path] = []
    for k, w in enumerate(worlds, 1):
        step(f"{w} ({k}/{len(worlds)} worlds): paths, revisits, frontier strips")
        entry: dict[str, Path | None] = {
            "paths": _guarded(notes, f"{w}: paths", partial(paths_figure, w, episodes, figs / f"paths_{slug(w)}.png")),
            "revisits": _guarded(notes, f"{w}: revisits",
                                 partial(revisits_figure, w, episodes, figs / f"revisits_{slug(w)}.png")),
        }
        made["world_figures"][w] = entry
        made.setdefault("strips", {})[w] = copy_strips(w, episodes, figs, max_strips)
        if animate and (max_animations is None or len(anims) < max_animations):
            methods = method_order([e.method for e in episodes if e.world == w and e.ok])
            if methods:
                shown = pick_episode([e for e in episodes if e.world == w and e.method == methods[0]])
                if shown is not None:
                    step(f"{w} ({k}/{len(worlds)} worlds): animation")
                    name = f"anim_{slug(w)}__{slug(shown.method)}__seed{shown.seed}.gif"
                    gif = _guarded(notes, f"{w}: animation", partial(animate_episode, shown, figs / name))
                    if gif is not None:
                        anims.append(gif)
    made["animations"] = anims
    if notes:
        md += "\n## Episodes not drawn\n\n" + "\n".join(f"- {n}" for n in notes) + "\n"
        (dest / "table.md").write_text(md, encoding="utf-8")
    made["notes"] = notes
    step("report.html")
    html_path = dest / "report.html"
    body = [f"<h1>vlmexplore benchmark report</h1><p class='small'>{len(rows)} episodes under "
            f"<code>{html.escape(str(base.resolve()))}</code>; {len(ok_rows)} ok, {len(rows) - len(ok_rows)} failed. "
            f"vlmexplore {__version__}, {time.strftime('%Y-%m-%d %H:%M')}. "
            f"<a href='{'results.csv' if dest == base else html.escape((dest / 'results.csv').as_posix())}'>results.csv</a> · "
            f"<a href='table.md'>table.md</a></p>"]
    body.append(_md_table_to_html(md))
    if paired_md:
        body.append(_md_table_to_html(paired_md))
    if "scatter" in made:
        body.append("<h2>Final exploration vs. distance (Figure 5)</h2>")
        body.append(_img(made["scatter"], dest, embed, "Final exploration % vs. total distance; marker per method and "
                         f"preset, colour per world (presets: {presets})"))
    if "coverage" in made:
        body.append("<h2>Exploration vs. distance over the run (Figure 6)</h2>")
        body.append(_img(made["coverage"], dest, embed, "Exploration % vs. distance traveled, mean over seeds per method "
                         f"and preset (presets: {presets})"))
    for w in worlds:
        entry = made["world_figures"][w]
        if entry["paths"] is None and entry["revisits"] is None:
            continue
        body.append(f"<h2>{html.escape(w)}</h2>")
        if entry["paths"] is not None:
            body.append(_img(entry["paths"], dest, embed,
                             f"{w}: final paths per method and preset (Figures 7 and 9; presets: {presets})"))
        if entry["revisits"] is not None:
            body.append(_img(entry["revisits"], dest, embed,
                             f"{w}: path revisit histograms per method and preset (Figures 8 and 10; presets: {presets})"))
        for gif in anims:
            if gif.name.startswith(f"anim_{slug(w)}__"):
                body.append(_img(gif, dest, embed, f"{w}: animation of {gif.stem[5:]}"))
        if made["strips"].get(w):
            body.append("<h3>Frontier images at each decision, the chosen one bordered in red (Figure 4(e))</h3>")
            for strip, caption in made["strips"][w]:
                body.append(_img(strip, dest, embed, caption))
    doc = ("<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>vlmexplore report</title>"
           f"<style>{CSS}</style></head><body>\n" + "\n".join(body) + "\n</body></html>\n")
    atomic_write(html_path, doc)
    made["html"] = html_path
    made["episodes"] = len(rows)
    made["seconds"] = time.perf_counter() - t0
    return made
