"""Metrics of one episode, computed from its folder only (never from a live run).

An episode folder holds ``result.json``, ``trajectory.csv`` (``t,x,y,yaw``), ``coverage.csv``
(``distance_m,coverage``), ``decisions.jsonl``, ``episode.npz`` and ``map.png`` (see
docs/evaluation.md). Any file but ``result.json`` may be missing (a failed episode); the
metrics that need it are then NaN.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from vlmexplore.core.errors import UserError
from vlmexplore.eval.revisit import RADIUS_M, SPACING_M, revisit_counts, revisit_histogram
from vlmexplore.worlds.label import world_label

COVERAGE_LEVELS = (0.90, 0.95, 0.99)
BENCH_FILE = "bench.json"  # written by ``vlmexplore bench`` next to result.json: its labels


class EpisodeError(UserError):
    """An episode folder that cannot be read."""


@dataclass
class Episode:
    """The contents of an episode folder."""

    path: Path
    result: dict[str, Any]
    trajectory: np.ndarray  # (N, 4) t, x, y, yaw
    coverage: np.ndarray  # (M, 2) distance_m, coverage
    decisions: list[dict[str, Any]] = field(default_factory=list)
    events: list[dict[str, Any]] = field(default_factory=list)
    labels: dict[str, Any] = field(default_factory=dict)  # bench.json, if any
    _arrays: dict[str, np.ndarray] | None = None

    @property
    def world(self) -> str:
        """The bench's label, else :func:`~vlmexplore.worlds.label.world_label` of result.json's world."""
        if self.labels.get("world"):
            return str(self.labels["world"])
        return world_label(str(self.result["world"])) if self.result.get("world") else "?"

    @property
    def method(self) -> str:
        if self.labels.get("method"):
            return str(self.labels["method"])
        method = str(self.result.get("method") or "frontier")
        selector = str(self.result.get("selector") or "")
        return selector if method == "frontier" and selector else method

    @property
    def seed(self) -> int:
        return int(self.labels.get("seed", self.result.get("seed", 0)) or 0)

    @property
    def ok(self) -> bool:
        return self.result.get("status", "ok") == "ok"

    @property
    def xy(self) -> np.ndarray:
        return self.trajectory[:, 1:3] if len(self.trajectory) else np.zeros((0, 2))

    def arrays(self) -> dict[str, np.ndarray]:
        """episode.npz (world_cells, revealed, navigable, occupancy, resolution, origin), or {}."""
        if self._arrays is None:
            path = self.path / "episode.npz"
            self._arrays = {}
            if path.exists():
                try:
                    with np.load(path, allow_pickle=False) as data:
                        self._arrays = {k: data[k] for k in data.files}
                except (OSError, ValueError):
                    self._arrays = {}
        return self._arrays


def _read_csv(path: Path, columns: tuple[str, ...]) -> np.ndarray:
    if not path.exists():
        return np.zeros((0, len(columns)))
    rows: list[list[float]] = []
    with path.open(newline="", encoding="utf-8") as fh:
        reader = csv.DictReader(fh)
        if reader.fieldnames is None:
            return np.zeros((0, len(columns)))
        missing = [c for c in columns if c not in reader.fieldnames]
        if missing:
            raise EpisodeError(f"{path}: missing column(s) {', '.join(missing)}")
        for row in reader:
            try:
                rows.append([float(row[c]) for c in columns])
            except (TypeError, ValueError):
                continue  # a torn last line of an interrupted run
    return np.asarray(rows, dtype=float).reshape(-1, len(columns))


def load_episode(folder: str | Path) -> Episode:
    """Read an episode folder; raises :class:`EpisodeError` when result.json is unreadable."""
    path = Path(folder)
    try:
        result = json.loads((path / "result.json").read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise EpisodeError(f"{path}: no result.json (not an episode folder)") from None
    except (OSError, json.JSONDecodeError) as exc:
        raise EpisodeError(f"{path}: unreadable result.json ({exc})") from None
    if not isinstance(result, dict):
        raise EpisodeError(f"{path}: result.json is not an object")
    labels: dict[str, Any] = {}
    try:
        loaded = json.loads((path / BENCH_FILE).read_text(encoding="utf-8"))
        if isinstance(loaded, dict):
            labels = loaded
    except (OSError, json.JSONDecodeError):
        pass
    decisions: list[dict[str, Any]] = []
    events: list[dict[str, Any]] = []
    djson = path / "decisions.jsonl"
    if djson.exists():
        for line in djson.read_text(encoding="utf-8").splitlines():
            line = line.strip()
            if not line:
                continue
            try:
                entry = json.loads(line)
            except json.JSONDecodeError:
                continue
            if not isinstance(entry, dict):
                continue
            # decision lines have a "decision" number and no "event" key; event lines may carry the
            # number of the decision they belong to ({"event": "nav", "decision": 3, ...})
            (decisions if "decision" in entry and "event" not in entry else events).append(entry)
    return Episode(
        path=path,
        result=result,
        trajectory=_read_csv(path / "trajectory.csv", ("t", "x", "y", "yaw")),
        coverage=_read_csv(path / "coverage.csv", ("distance_m", "coverage")),
        decisions=decisions,
        events=events,
        labels=labels,
    )


def find_episodes(root: str | Path) -> list[Path]:
    """Every folder under ``root`` (itself included) holding a result.json, sorted; temp folders
    of a running or killed bench (names starting with '.') are skipped."""
    base = Path(root)
    if not base.is_dir():
        raise EpisodeError(f"not a folder: {base}")
    found = []
    for res in base.rglob("result.json"):
        rel = res.parent.relative_to(base)
        if any(part.startswith(".") for part in rel.parts):
            continue
        found.append(res.parent)
    return sorted(found)


def cumulative_distance(xy: np.ndarray) -> np.ndarray:
    """Path length from the first point to each point of a polyline (N,)."""
    pts = np.asarray(xy, dtype=float).reshape(-1, 2)
    if len(pts) == 0:
        return np.zeros(0)
    return np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])


def distance_to_coverage(coverage: np.ndarray, level: float) -> float:
    """Distance driven when coverage first reached ``level`` (fraction), linearly interpolated
    between the two coverage.csv rows around the crossing; NaN when never reached."""
    cov = np.asarray(coverage, dtype=float).reshape(-1, 2)
    if len(cov) == 0:
        return math.nan
    d, c = cov[:, 0], cov[:, 1]
    hit = np.nonzero(c >= level - 1e-12)[0]
    if hit.size == 0:
        return math.nan
    k = int(hit[0])
    if k == 0 or c[k] <= c[k - 1]:
        return float(d[k])
    frac = (level - c[k - 1]) / (c[k] - c[k - 1])
    return float(d[k - 1] + frac * (d[k] - d[k - 1]))


def time_at_distance(trajectory: np.ndarray, distance_m: float) -> float:
    """Sim time at which the robot had driven ``distance_m`` (cumulative distance of the
    trajectory's true pose matched to ``t``); NaN for NaN, clipped to the trajectory's ends.

    Of several times with the same distance (the robot stood still or turned in place) the
    first is taken: the moment the distance was reached."""
    traj = np.asarray(trajectory, dtype=float).reshape(-1, 4)
    if len(traj) == 0 or not math.isfinite(distance_m):
        return math.nan
    s = cumulative_distance(traj[:, 1:3])
    k = int(np.searchsorted(s, distance_m, side="left"))
    if k <= 0:
        return float(traj[0, 0])
    if k >= len(s):
        return float(traj[-1, 0])
    s0, s1 = s[k - 1], s[k]
    t0, t1 = traj[k - 1, 0], traj[k, 0]
    frac = 0.0 if s1 <= s0 else (distance_m - s0) / (s1 - s0)
    return float(t0 + frac * (t1 - t0))


def _num(value: Any) -> float:
    try:
        out = float(value)
    except (TypeError, ValueError):
        return math.nan
    return out


def level_tag(level: float) -> str:
    return f"{round(level * 100):d}"


def episode_metrics(ep: Episode) -> dict[str, Any]:
    """One flat row of metrics (the columns of results.csv)."""
    r = ep.result
    traj_dist = float(cumulative_distance(ep.xy)[-1]) if len(ep.xy) else math.nan
    distance = _num(r.get("distance_m"))
    if not math.isfinite(distance):
        distance = traj_dist
    coverage = _num(r.get("coverage"))
    if not math.isfinite(coverage) and len(ep.coverage):
        coverage = float(ep.coverage[-1, 1])
    sim_time = _num(r.get("sim_time_s"))
    wall = _num(r.get("wall_time_s"))
    rtf = _num(r.get("realtime_factor"))
    if not math.isfinite(rtf) and math.isfinite(sim_time) and wall > 0:
        rtf = sim_time / wall
    row: dict[str, Any] = {
        "world": ep.world,
        "method": ep.method,
        "selector": r.get("selector", ""),
        "preset": r.get("preset", ""),
        "seed": ep.seed,
        "status": r.get("status", "ok"),
        "termination": r.get("termination", ""),
        "coverage": coverage,
        "distance_m": distance,
    }
    for level in COVERAGE_LEVELS:
        d = distance_to_coverage(ep.coverage, level)
        row[f"d{level_tag(level)}_m"] = d
    for level in COVERAGE_LEVELS:
        row[f"t{level_tag(level)}_s"] = time_at_distance(ep.trajectory, row[f"d{level_tag(level)}_m"])
    counts = revisit_counts(ep.xy) if len(ep.xy) else np.zeros(0, dtype=np.int64)
    row.update(
        {
            "decisions": int(_num(r.get("decisions")) if math.isfinite(_num(r.get("decisions"))) else len(ep.decisions)),
            "sim_time_s": sim_time,
            "wall_time_s": wall,
            "realtime_factor": rtf,
            "vlm_calls": _num(r.get("vlm_calls")),
            "vlm_wait_s": _num(r.get("vlm_wait_s")),
            "vlm_tokens_in": _num(r.get("vlm_tokens_in")),
            "vlm_tokens_out": _num(r.get("vlm_tokens_out")),
            "vlm_fallbacks": _num(r.get("vlm_fallbacks")),
            "revisit_points": int(counts.size),
            "revisited_frac": float(np.mean(counts > 0)) if counts.size else math.nan,
            "revisit_max": int(counts.max()) if counts.size else 0,
            "trajectory_distance_m": traj_dist,
            "error": r.get("error") or "",
            "folder": str(ep.path),
        }
    )
    return row


def episode_revisits(ep: Episode, spacing_m: float = SPACING_M, radius_m: float = RADIUS_M) -> np.ndarray:
    """The revisit histogram of an episode's trajectory (index = revisit count)."""
    return revisit_histogram(revisit_counts(ep.xy, spacing_m, radius_m))


def coverage_curve(ep: Episode) -> tuple[np.ndarray, np.ndarray]:
    """(distance_m, coverage) of coverage.csv; falls back to the final point when it is empty."""
    if len(ep.coverage):
        return ep.coverage[:, 0].copy(), ep.coverage[:, 1].copy()
    m = episode_metrics(ep)
    if math.isfinite(m["distance_m"]) and math.isfinite(m["coverage"]):
        return np.array([m["distance_m"]]), np.array([m["coverage"]])
    return np.zeros(0), np.zeros(0)
