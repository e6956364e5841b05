"""``vlmexplore decisions make``: run rollout episodes, keep every decision as data.

Each episode runs the paper's loop with the ``rollout`` selector, wrapped by a
:class:`CapturingSelector` (the episode runner's ``selector_hook``): before the rollout answers,
:class:`DecisionCapture` keeps what a selector is shown (pose, candidates, the robot's map and
path, the contours) and, after, each candidate's continuation cost. It never moves the robot nor
asks for a camera image, so an episode made with capture drives exactly the episode made without
it. Frontier images are rendered again on load (:mod:`vlmexplore.runner.views`) for catalogue and
generated worlds; for other worlds they are rendered the same way here and stored in the set.
"""

from __future__ import annotations

import json
import lzma
import os
import shutil
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from vlmexplore import __version__
from vlmexplore.core.config import Config, loop_config_hash
from vlmexplore.core.errors import UserError
from vlmexplore.core.ports import Choice, DecisionContext, DecisionRecord, Selector
from vlmexplore.decisions.fmt import (
    FORMAT,
    MANIFEST,
    OWN_FILES,
    README,
    VERSION,
    DecisionSetError,
    renders_images,
)
from vlmexplore.util.atomic import atomic_write
from vlmexplore.util.jsonsafe import jsonable


def _r(x: float) -> float:
    return round(float(x), 4)


@dataclass
class DecisionCapture:
    """Every decision of one episode as data: rows for the manifest and the arrays of its blob."""

    episode: str
    store_images: Any = None  # a View and a folder: render and write frontier images (worlds outside the catalogue)
    image_format: str = "png"
    rows: list[dict[str, Any]] = field(default_factory=list)
    chunks: list[bytes] = field(default_factory=list)
    size: int = 0
    _pending: dict[str, Any] | None = None

    def _put(self, arr: np.ndarray) -> int:
        off = self.size
        data = np.ascontiguousarray(arr).tobytes()
        self.chunks.append(data)
        self.size += len(data)
        return off

    def before(self, ctx: DecisionContext) -> None:
        grid = np.ascontiguousarray(ctx.grid.data, dtype=np.int8)
        traj = np.asarray(ctx.trajectory, dtype="<f4").reshape(-1, 2)
        cands = list(ctx.frontiers)
        others = list(ctx.all_frontiers)
        contours = [np.asarray(f.points, dtype="<f4").reshape(-1, 2) for f in cands + others]
        pd = ctx.path_distances()
        order = len(self.rows)
        did = f"{self.episode}-{order:04d}"
        row: dict[str, Any] = {
            "id": did, "episode": self.episode, "order": order, "step": ctx.step, "kind": ctx.kind,
            "pose": [_r(ctx.pose.x), _r(ctx.pose.y), _r(ctx.pose.yaw)],
            "candidates": [{"goal": [_r(f.goal[0]), _r(f.goal[1])], "centroid": [_r(f.centroid[0]), _r(f.centroid[1])],
                            "size": int(f.size), "distance_m": _r(f.distance_m),
                            "path_m": _r(d) if np.isfinite(d) else None, "points": len(c)}
                           for f, d, c in zip(cands, pd, contours, strict=False)],
            "frontiers": [{"goal": [_r(f.goal[0]), _r(f.goal[1])], "centroid": [_r(f.centroid[0]), _r(f.centroid[1])],
                           "size": int(f.size), "points": len(c)} for f, c in zip(others, contours[len(cands):], strict=True)],
            "decision_points": [[_r(p[0]), _r(p[1])] for p in ctx.decision_points],
            "blacklist": [[_r(p[0]), _r(p[1])] for p in ctx.blacklist],
            "scan_points": [[_r(p[0]), _r(p[1])] for p in ctx.scan_points],
            "grid": {"offset": self._put(grid), "shape": list(grid.shape),
                     "origin": [float(v) for v in (tuple(ctx.grid.origin) + (0.0, 0.0, 0.0))[:3]],
                     "resolution": float(ctx.grid.resolution)},
            "trajectory": {"offset": self._put(traj), "n": len(traj)},
            "contours": {"offset": self._put(np.concatenate(contours) if contours else np.zeros((0, 2), "<f4")),
                         "n": sum(len(c) for c in contours)},
        }
        if self.store_images is not None:
            view, folder = self.store_images
            files = []
            for i, f in enumerate(cands):
                rgb = view(ctx.pose.x, ctx.pose.y, float(np.arctan2(f.goal[1] - ctx.pose.y, f.goal[0] - ctx.pose.x)))
                rel = f"d/{did}/f{i}.{'jpg' if self.image_format == 'jpeg' else 'png'}"
                _write_image(Path(folder) / rel, rgb, self.image_format)
                files.append(rel)
            row["files"] = {"frontiers": files}
        self._pending = row

    def after(self, choice: Choice) -> None:
        if self._pending is None:
            return
        r = choice.record.get("rollout", {})
        costs = [float(c) for c in r.get("cost_m", [])]
        if len(costs) != len(self._pending["candidates"]):
            self._pending = None  # not a rollout choice (nothing to score)
            return
        least = min(costs)
        self._pending.update(cost_m=[_r(c) for c in costs], regret_m=[_r(c - least) for c in costs],
                             best=int(np.argmin(costs)), level=r.get("level"), chosen=int(choice.index),
                             final_coverage=r.get("final_coverage"), termination=r.get("termination"))
        self.rows.append(self._pending)
        self._pending = None

    def outcome(self, record: DecisionRecord) -> None:
        if self.rows and self.rows[-1]["step"] == record.step:
            self.rows[-1]["outcome"] = str(record.outcome)[:100]

    def blob(self) -> bytes:
        return lzma.compress(b"".join(self.chunks), preset=9 | lzma.PRESET_EXTREME)


def _write_image(path: Path, rgb: np.ndarray, fmt: str) -> None:
    import cv2

    path.parent.mkdir(parents=True, exist_ok=True)
    bgr = np.ascontiguousarray(rgb[:, :, ::-1])
    ok, buf = cv2.imencode(".jpg" if fmt == "jpeg" else ".png", bgr,
                           [cv2.IMWRITE_JPEG_QUALITY, 90] if fmt == "jpeg" else [])
    if not ok:
        raise RuntimeError("image encoding failed")
    atomic_write(path, buf.tobytes())


class CapturingSelector:
    """A selector that hands every decision to ``inner`` unchanged and lets ``capture`` watch it."""

    def __init__(self, inner: Selector, capture: DecisionCapture) -> None:
        self.inner = inner
        self.capture = capture

    def __getattr__(self, name: str) -> Any:  # name, privileged, summary() ... of the inner selector
        return getattr(self.inner, name)

    def choose(self, ctx: DecisionContext) -> Choice:
        self.capture.before(ctx)
        choice = self.inner.choose(ctx)
        self.capture.after(choice)
        return choice

    def outcome(self, record: DecisionRecord) -> None:
        self.inner.outcome(record)
        self.capture.outcome(record)

    def close(self) -> None:
        self.inner.close()


def episode_name(world: str, seed: int) -> str:
    from vlmexplore.worlds.label import world_label

    label = "".join(ch if ch.isalnum() or ch in "._+-" else "-" for ch in world_label(world)).strip("-.") or "world"
    return f"{label}-s{seed}"


def _run_one(job: dict[str, Any]) -> dict[str, Any]:
    """One rollout episode with capture (in a worker process): its rows, blob and result."""
    from vlmexplore.runner.episode import EpisodeSpec, run_episode
    from vlmexplore.runner.views import world_viewer

    spec = EpisodeSpec(world=job["world"], selector="rollout", preset=job["preset"], seed=job["seed"],
                       overrides=job["overrides"], random_start=job["random_start"])
    store = None
    if job["store_images"]:
        store = (world_viewer(job["world"], job["seed"], job["random_start"], spec.config()), job["out"])
    cap = DecisionCapture(job["name"], store, job["image_format"])
    result = run_episode(spec, Path(job["work"]), selector_hook=lambda sel: CapturingSelector(sel, cap))
    blob_rel = f"e/{job['name']}.xz"
    raw = b"".join(cap.chunks)
    path = Path(job["out"]) / blob_rel
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(path, cap.blob())
    return {"rows": cap.rows, "blob": blob_rel, "blob_bytes": len(raw), "result": result}


def make_set(worlds: list[str], seeds: list[int], out: Path, preset: str = "default", overrides: list[str] | None = None,
             image_format: str = "png", force: bool = False, progress: bool = True,
             random_start: bool = False, workers: int = 1, command: str = "") -> dict[str, Any]:
    """Run one rollout episode per world and seed and write the decision set to ``out``
    (``random_start``: each seed chooses its own start instead of the world's). Every argument is
    checked before ``out`` is touched; ``force`` removes only what this command writes."""
    from vlmexplore.runner.episode import make_run_config
    from vlmexplore.runner.outdir import check_out_dir

    out = Path(out)
    if image_format not in ("png", "jpeg"):
        raise UserError(f"--image-format must be png or jpeg, got {image_format!r}")
    if not 1 <= workers <= (os.cpu_count() or 1) * 4:
        raise UserError(f"--workers must be between 1 and {(os.cpu_count() or 1) * 4}, got {workers}")
    overrides = list(overrides or [])
    cfg: Config = make_run_config(preset, None, overrides)  # a bad --set is one line, before anything is written
    names = [(w, s, episode_name(w, s)) for w in worlds for s in seeds]
    dup = {n for _, _, n in names if [m for _, _, m in names].count(n) > 1}
    if dup:
        raise UserError(f"two episodes of the set would share the name {sorted(dup)[0]!r}; give each world once")
    check_out_dir(out, force=force)
    if force and out.is_dir():
        for name in OWN_FILES:  # only what this command writes; a user's other files stay
            p = out / name
            if p.is_dir() and not p.is_symlink():
                shutil.rmtree(p)
            elif p.exists() or p.is_symlink():
                p.unlink()
    work = out / ".episodes"
    work.mkdir(parents=True)
    jobs = [{"world": w, "seed": s, "name": n, "preset": preset, "overrides": overrides, "random_start": random_start,
             "image_format": image_format, "store_images": not renders_images(w), "out": str(out),
             "work": str(work / n)} for w, s, n in names]
    results: list[dict[str, Any]] = []
    if workers > 1 and len(jobs) > 1:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            for job, res in zip(jobs, pool.map(_run_one, jobs), strict=True):
                _report(job, res, progress)
                results.append(res)
    else:
        for job in jobs:
            res = _run_one(job)
            _report(job, res, progress)
            results.append(res)
    stored = any(j["store_images"] for j in jobs)
    episodes: list[dict[str, Any]] = []
    decisions: list[dict[str, Any]] = []
    cfg_dict = cfg.to_dict()
    for job, res in zip(jobs, results, strict=True):
        r = res["result"]
        episodes.append({"episode": job["name"], "world": job["world"], "seed": job["seed"],
                         "random_start": random_start, "start": r.get("start"), "blob": res["blob"],
                         "blob_bytes": res["blob_bytes"], "decisions": len(res["rows"]),
                         "coverage": r.get("coverage"), "distance_m": r.get("distance_m"),
                         "termination": r.get("termination"), "goals": r.get("goals"),
                         "selector_share": r.get("selector_share")})
        decisions.extend(res["rows"])
        if r.get("config") and loop_config_hash(r["config"]) != loop_config_hash(cfg_dict):
            raise DecisionSetError(f"episode {job['name']} ran under another loop configuration than the set's")
    header = {"format": FORMAT, "version": VERSION, "vlmexplore": __version__, "preset": preset,
              "overrides": overrides, "loop_config_hash": loop_config_hash(cfg), "config": cfg_dict,
              "images": "stored" if stored else "render", "image_format": image_format, "episodes": episodes,
              "decisions": len(decisions), "command": command}
    atomic_write(out / MANIFEST, "".join(json.dumps(jsonable(x)) + "\n" for x in [header, *decisions]))
    ep_lines = "\n".join(f"- {e['world']} (seed {e['seed']}): {e['decisions']}" for e in episodes)
    images = ("rendered on load by the simulator from the world, pose and bearing (no image files)" if not stored
              else "`d/<id>/f<i>.png` (or `.jpg`), rendered when the set was made")
    atomic_write(out / "README.md", README.format(fmt=FORMAT, version=VERSION, n_ep=len(episodes), vv=__version__,
                                                  preset=preset, hash=header["loop_config_hash"], n=len(decisions),
                                                  command=command or "vlmexplore decisions make ...",
                                                  episodes=ep_lines, images=images))
    shutil.rmtree(work, ignore_errors=True)
    return header


def _report(job: dict[str, Any], res: dict[str, Any], progress: bool) -> None:
    if progress:
        r = res["result"]
        print(f"decisions make: {job['name']}: {len(res['rows'])} decisions, {r.get('termination')} at "
              f"{100 * (r.get('coverage') or 0):.1f}% after {r.get('distance_m') or 0:.1f} m", file=sys.stderr, flush=True)
