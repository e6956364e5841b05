"""The paper's figures from episode folders (matplotlib, Agg backend, PNG files).

Figure numbers are the paper's (its Figure 4 is the blacklisting example; the frontier strips of
its Figure 4(e) are drawn by :mod:`vlmexplore.draw.strip`).

- :func:`scatter_figure`: exploration % against distance (Figure 5), a marker per group (method
  and preset, see :mod:`.groups`) and a colour per world; the mean over seeds with its standard
  deviation as error bars, the seeds faint; the exploration axis spans at least ``MIN_SPAN_PCT``.
- :func:`coverage_curves_figure`: exploration % against distance (Figure 6), a panel per world,
  a line per method (mean over seeds on a common distance grid; a finished run holds its final
  coverage), the single runs faint.
- :func:`paths_figure`: the final path of each method on one world (Figures 7 and 9): explored
  light grey, unexplored navigable dark grey, walls / out of bounds / untraversable white, path
  blue, 360° scan points green, the robot's last position red, a red scale bar in metres, +y up,
  and a legend. The colours are those of ``map.png`` (:mod:`vlmexplore.draw.colours`).
- :func:`revisits_figure`: the revisit histogram of each method on one world (Figures 8 and 10).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.legend import Legend  # noqa: E402

from vlmexplore.draw import colours as C  # noqa: E402
from vlmexplore.draw.legend import mpl_handles  # noqa: E402
from vlmexplore.eval.groups import base_method  # noqa: E402
from vlmexplore.eval.metrics import Episode, coverage_curve, episode_revisits  # noqa: E402

MARKERS = ["o", "s", "^", "D", "v", "P", "X", "*", "<", ">", "h", "p"]
EXPLORED = C.mpl(C.EXPLORED)
UNEXPLORED = C.mpl(C.UNEXPLORED)
BLANK = C.mpl(C.BLANK)
PATH_COLOUR = C.mpl(C.TRAJECTORY)
SCAN_COLOUR = C.mpl(C.SCAN_POINT)
END_COLOUR = C.mpl(C.ROBOT)
SCALE_COLOUR = C.mpl(C.SCALE_BAR)
PATH_LEGEND = ("trajectory", "scan_points", "end", "explored", "unexplored", "blank")
DPI = 110


def method_order(methods: Sequence[str]) -> list[str]:
    """The paper's order: ours (vlm) first, then the other selectors, then the baselines; group
    labels (``nearest (paper)``, see :mod:`.groups`) by their method, then by the label."""
    pref = ["vlm", "nearest", "gain", "random", "explore_lite", "nbv", "tour"]

    def rank(m: str) -> tuple[int, str]:
        base = base_method(m)
        return (pref.index(base) if base in pref else len(pref), m)

    return sorted(set(methods), key=rank)


def _colours(n: int) -> list[Any]:
    cmap = plt.get_cmap("tab10" if n <= 10 else "tab20")
    return [cmap(i % cmap.N) for i in range(n)]


def _save(fig: Figure, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
    legends = [c for ax in fig.axes for c in ax.get_children() if isinstance(c, Legend)] + list(fig.legends)
    fig.savefig(tmp, dpi=DPI, bbox_inches="tight", bbox_extra_artists=legends)  # every legend inside
    plt.close(fig)
    tmp.replace(path)
    return path


def _finite(values: Sequence[float]) -> np.ndarray:
    arr = np.asarray(values, dtype=float)
    return arr[np.isfinite(arr)]


def scatter_figure(rows: list[dict[str, Any]], path: Path) -> Path:
    """Figure 5 from results rows (ok episodes only)."""
    ok = [r for r in rows if r.get("status") == "ok"]
    worlds = sorted({str(r["world"]) for r in ok})
    methods = method_order([group_of(r) for r in ok])
    colours = dict(zip(worlds, _colours(len(worlds)), strict=True))
    markers = {m: MARKERS[i % len(MARKERS)] for i, m in enumerate(methods)}
    fig, ax = plt.subplots(figsize=(7.5, 5.0))
    for w in worlds:
        for m in methods:
            sel = [r for r in ok if r["world"] == w and group_of(r) == m]
            d = _finite([r["distance_m"] for r in sel])
            c = _finite([100.0 * r["coverage"] for r in sel])
            if d.size == 0 or c.size == 0:
                continue
            ax.scatter(d, c, color=colours[w], marker=markers[m], alpha=0.25, s=18, linewidths=0)
            ax.errorbar(
                d.mean(), c.mean(), xerr=d.std(ddof=1) if d.size > 1 else None,
                yerr=c.std(ddof=1) if c.size > 1 else None, color=colours[w], marker=markers[m],
                markersize=8, markeredgecolor="black", markeredgewidth=0.6, elinewidth=0.8, capsize=2,
                linestyle="none",
            )
    lo, hi = _span([100.0 * r["coverage"] for r in ok], MIN_SPAN_PCT)
    ax.set_ylim(lo, hi)
    ax.set_xlabel("Total distance traveled (m)")
    ax.set_ylabel("Final exploration (%)")
    ax.set_title("Final exploration vs. total distance (mean ± std over seeds)")
    ax.grid(True, alpha=0.3)
    from matplotlib.lines import Line2D

    h_m = [Line2D([], [], color="black", marker=markers[m], linestyle="none", label=m) for m in methods]
    h_w = [Line2D([], [], color=colours[w], marker="o", linestyle="none", label=w) for w in worlds]
    leg1 = ax.legend(handles=h_m, title="method (preset)", loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    ax.add_artist(leg1)
    ax.legend(handles=h_w, title="world", loc="lower left", bbox_to_anchor=(1.01, 0.0), fontsize=8)
    return _save(fig, path)


def group_of(row: dict[str, Any]) -> str:
    """The group a results row is shown under (its ``group``, else its method)."""
    return str(row.get("group") or row["method"])


MIN_SPAN_PCT = 10.0  # Figure 5's exploration axis spans at least this much, so 0.1 % does not look large


def _span(values: Sequence[float], min_span: float, lo_limit: float = 0.0, hi_limit: float = 102.0) -> tuple[float, float]:
    """Axis limits around ``values`` with a margin, at least ``min_span`` wide, within the limits."""
    v = _finite(values)
    if v.size == 0:
        return lo_limit, hi_limit
    lo, hi = float(v.min()), float(v.max())
    pad = max(0.05 * (hi - lo), 0.5)
    lo, hi = lo - pad, hi + pad
    if hi - lo < min_span:
        mid = (lo + hi) / 2
        lo, hi = mid - min_span / 2, mid + min_span / 2
    if hi > hi_limit:
        lo, hi = lo - (hi - hi_limit), hi_limit
    if lo < lo_limit:
        lo, hi = lo_limit, min(hi_limit, hi + (lo_limit - lo))
    return lo, hi


def mean_curve(curves: list[tuple[np.ndarray, np.ndarray]], step_m: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """Mean coverage over runs on a common distance grid; each run holds its last value."""
    curves = [(d, c) for d, c in curves if len(d)]
    if not curves:
        return np.zeros(0), np.zeros(0)
    end = max(float(d[-1]) for d, _ in curves)
    grid = np.arange(0.0, end + step_m, step_m)
    stack = [np.interp(grid, d, c, left=c[0], right=c[-1]) for d, c in curves]
    return grid, np.mean(stack, axis=0)


def coverage_curves_figure(episodes: list[Episode], path: Path) -> Path:
    """Figure 6: a panel per world, a line per method (mean over seeds)."""
    ok = [e for e in episodes if e.ok]
    worlds = sorted({e.world for e in ok})
    methods = method_order([e.method for e in ok])
    colours = dict(zip(methods, _colours(len(methods)), strict=True))
    n = max(1, len(worlds))
    ncols = min(3, n)
    nrows = int(math.ceil(n / ncols))
    fig, axes = plt.subplots(nrows, ncols, figsize=(4.6 * ncols, 3.4 * nrows), squeeze=False)
    for k, w in enumerate(worlds):
        ax = axes[k // ncols][k % ncols]
        for m in methods:
            runs = [coverage_curve(e) for e in ok if e.world == w and e.method == m]
            runs = [r for r in runs if len(r[0])]
            if not runs:
                continue
            for d, c in runs:
                ax.plot(d, 100 * c, color=colours[m], alpha=0.2, linewidth=0.8)
            g, mc = mean_curve(runs)
            ax.plot(g, 100 * mc, color=colours[m], linewidth=1.8, label=f"{m}, n={len(runs)}")
        ax.set_title(f"({chr(ord('a') + k) if k < 26 else k}) {w}", fontsize=10)
        ax.set_xlabel("Distance traveled (m)")
        ax.set_ylabel("Exploration (%)")
        ax.set_ylim(0, 102)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="lower right")
    for k in range(len(worlds), nrows * ncols):
        axes[k // ncols][k % ncols].axis("off")
    fig.suptitle("Exploration vs. distance traveled (mean over seeds; faint: single runs)")
    fig.tight_layout()
    return _save(fig, path)


def nice_length(span_m: float) -> float:
    """A round scale-bar length about a fifth of ``span_m``."""
    target = max(span_m / 5.0, 1e-3)
    base = 10 ** math.floor(math.log10(target))
    for mult in (1, 2, 5, 10):
        if base * mult >= target * 0.7:
            return float(base * mult)
    return float(base * 10)


def map_image(ep: Episode) -> tuple[np.ndarray, tuple[float, float, float, float]] | None:
    """RGB image (rows flipped for ``origin='lower'`` use) and its extent, cropped to the building."""
    arr = ep.arrays()
    if "world_cells" not in arr:
        return None
    cells = np.asarray(arr["world_cells"])
    nav = np.asarray(arr["navigable"], dtype=bool) if "navigable" in arr else cells == 0
    rev = np.asarray(arr["revealed"], dtype=bool) if "revealed" in arr else np.zeros_like(nav)
    res = float(np.asarray(arr.get("resolution", 0.05)))
    origin = np.asarray(arr.get("origin", np.zeros(3)), dtype=float).ravel()
    img = np.empty(cells.shape + (3,), dtype=float)
    img[:] = BLANK
    img[nav & rev] = EXPLORED
    img[nav & ~rev] = UNEXPLORED
    inside = np.argwhere(cells != 2)
    if len(inside) == 0:
        inside = np.argwhere(np.ones_like(nav))
    pad = max(2, int(round(0.5 / res)))
    r0, c0 = np.maximum(inside.min(axis=0) - pad, 0)
    r1, c1 = np.minimum(inside.max(axis=0) + pad + 1, cells.shape)
    crop = img[r0:r1, c0:c1]
    x0 = origin[0] + c0 * res
    y0 = origin[1] + r0 * res
    return crop, (x0, x0 + crop.shape[1] * res, y0, y0 + crop.shape[0] * res)


def draw_episode(ax: Axes, ep: Episode, title: str = "", scans: bool = True, scale_bar: bool = True) -> None:
    """The final map, the path (blue), the scan points (green), the last position (red) and a scale bar."""
    im = map_image(ep)
    if im is not None:
        img, extent = im
        ax.imshow(img, origin="lower", extent=extent, interpolation="nearest")
    else:
        xy = ep.xy
        if len(xy):
            lo, hi = xy.min(axis=0) - 1.0, xy.max(axis=0) + 1.0
            extent = (float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1]))
        else:
            extent = (0.0, 1.0, 0.0, 1.0)
    xy = ep.xy
    if len(xy):
        ax.plot(xy[:, 0], xy[:, 1], color=PATH_COLOUR, linewidth=1.0)
    pts = np.asarray(ep.result.get("scan_points") or [], dtype=float).reshape(-1, 2)
    if scans and len(pts):
        ax.scatter(pts[:, 0], pts[:, 1], s=12, color=SCAN_COLOUR, zorder=3, edgecolors="none")
    if len(xy):
        ax.scatter(xy[-1:, 0], xy[-1:, 1], s=28, color=END_COLOUR, zorder=4, edgecolors="none")
    height = extent[3] - extent[2]
    ax.set_xlim(extent[0], extent[1])
    ax.set_ylim(extent[2] - (0.09 * height if scale_bar else 0.0), extent[3])  # room for the bar below
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    for side in ax.spines.values():
        side.set_visible(False)
    if scale_bar:
        span = extent[1] - extent[0]
        length = nice_length(span)
        bx = extent[0] + 0.02 * span
        by = extent[2] - 0.07 * height
        ax.plot([bx, bx + length], [by, by], color=SCALE_COLOUR, linewidth=2.5, solid_capstyle="butt")
        ax.text(bx + length + 0.02 * span, by, f"{length:g} m", color=SCALE_COLOUR, ha="left", va="center",
                fontsize=8, fontweight="bold")
    if title:
        ax.set_title(title, fontsize=9)


def pick_episode(episodes: list[Episode]) -> Episode | None:
    """The episode shown for a method on a world: the lowest seed among the ok ones."""
    ok = sorted((e for e in episodes if e.ok), key=lambda e: e.seed)
    return ok[0] if ok else None


def _grid(n: int, per_row: int = 3, w: float = 4.2, h: float = 3.8) -> tuple[Figure, list[Axes]]:
    ncols = min(per_row, max(1, n))
    nrows = int(math.ceil(max(1, n) / ncols))
    fig, axes = plt.subplots(nrows, ncols, figsize=(w * ncols, h * nrows), squeeze=False)
    flat = [a for row in axes for a in row]
    for a in flat[n:]:
        a.axis("off")
    return fig, flat


def _caption(ep: Episode) -> str:
    cov = ep.result.get("coverage")
    dist = ep.result.get("distance_m")
    parts = [ep.method, f"seed {ep.seed}"]
    if isinstance(cov, (int, float)):
        parts.append(f"{100 * cov:.1f}%")
    if isinstance(dist, (int, float)):
        parts.append(f"{dist:.1f} m")
    return ", ".join(parts)


def paths_figure(world: str, episodes: list[Episode], path: Path) -> Path | None:
    """Figures 7 / 9: one panel per method on ``world``, with a legend."""
    methods = method_order([e.method for e in episodes if e.world == world])
    shown = [(m, pick_episode([e for e in episodes if e.world == world and e.method == m])) for m in methods]
    shown_eps = [(m, e) for m, e in shown if e is not None]
    if not shown_eps:
        return None
    fig, axes = _grid(len(shown_eps))
    for k, (_m, e) in enumerate(shown_eps):
        draw_episode(axes[k], e, f"({chr(ord('a') + k)}) {_caption(e)}")
    fig.suptitle(f"{world}: final paths", fontsize=10)
    fig.tight_layout()
    fig.legend(handles=mpl_handles(PATH_LEGEND), loc="upper center", bbox_to_anchor=(0.5, 0.0),
               ncol=len(PATH_LEGEND), fontsize=8, frameon=False)
    return _save(fig, path)


def revisits_figure(world: str, episodes: list[Episode], path: Path) -> Path | None:
    """Figures 8 / 10: one revisit histogram per method on ``world`` (the episode of paths_figure)."""
    methods = method_order([e.method for e in episodes if e.world == world])
    shown = [(m, pick_episode([e for e in episodes if e.world == world and e.method == m])) for m in methods]
    shown_eps = [(m, e) for m, e in shown if e is not None]
    if not shown_eps:
        return None
    hists = [episode_revisits(e) for _m, e in shown_eps]
    top = max(len(h) for h in hists)
    ymax = max(int(h.max()) for h in hists) if hists else 1
    fig, axes = _grid(len(shown_eps), w=3.8, h=2.9)
    for k, ((_m, e), h) in enumerate(zip(shown_eps, hists, strict=True)):
        ax = axes[k]
        x = np.arange(len(h))
        ax.bar(x, h, color=PATH_COLOUR, width=0.8)
        ax.set_xlim(-0.6, max(top, 2) - 0.4)
        ax.set_ylim(0, ymax * 1.08 + 1)
        ax.set_xticks(np.arange(max(top, 2)))
        ax.set_xlabel("Revisit count")
        ax.set_ylabel("Points (10 cm apart)")
        revisited = 100.0 * (1 - h[0] / h.sum()) if h.sum() else 0.0
        ax.set_title(f"({chr(ord('a') + k)}) {_caption(e)}\n{revisited:.1f}% of points revisited", fontsize=8)
        ax.grid(True, axis="y", alpha=0.3)
    fig.suptitle(f"{world}: path revisit counts", fontsize=10)
    fig.tight_layout()
    return _save(fig, path)
