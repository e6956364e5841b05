"""``vlmexplore decisions make``: run rollout episodes, keep every decision as a VLM would see it.

Each episode runs the paper's loop with the ``rollout`` selector and ``rollout.capture`` on: at
every decision point the selector first builds what the ``vlm`` selector would send (the
annotated map, one image per frontier: the robot turns to take them, as in a VLM run), then forks
the episode once per candidate. ``DecisionCapture`` writes those parts and the costs into the
episode folder; ``make_set`` gathers the episodes into one versioned set.
"""

from __future__ import annotations

import json
import shutil
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from vlmexplore import __version__
from vlmexplore.core.config import Config
from vlmexplore.core.errors import UserError
from vlmexplore.core.ports import Choice, DecisionContext, DecisionRecord
from vlmexplore.decisions.fmt import FORMAT, MANIFEST, README, VERSION
from vlmexplore.util.atomic import atomic_write
from vlmexplore.util.jsonsafe import jsonable
from vlmexplore.vlm.prompt import prompt_pngs
from vlmexplore.worlds.label import world_label

CAPTURE_DIR = "decision_set"  # inside an episode folder


def _encode(png: bytes, fmt: str) -> tuple[bytes, str]:
    if fmt == "png":
        return png, "png"
    import cv2

    img = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)
    if img is None:
        raise RuntimeError("PNG decoding failed")
    ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, 90])
    if not ok:
        raise RuntimeError("JPEG encoding failed")
    return buf.tobytes(), "jpg"


@dataclass
class DecisionCapture:
    """Writes each decision of one episode into ``out_dir/decision_set``."""

    out_dir: Path
    cfg: Config
    image_format: str = "png"
    rows: list[dict[str, Any]] = field(default_factory=list)
    _pending: dict[str, Any] | None = None

    @property
    def folder(self) -> Path:
        return self.out_dir / CAPTURE_DIR

    def before(self, ctx: DecisionContext) -> None:
        """Capture the prompt parts (the robot turns toward each frontier, as in a VLM run)."""
        n = len(ctx.frontiers)
        images = [ctx.capture(i) for i in range(n)]
        map_png, pngs = prompt_pngs(ctx, self.cfg.vlm, images)
        did = f"{len(self.rows):04d}"
        d = self.folder / "d" / did
        d.mkdir(parents=True, exist_ok=True)
        files: dict[str, Any] = {"map": f"d/{did}/map.png", "frontiers": []}
        (d / "map.png").write_bytes(map_png)
        for i, png in enumerate(pngs):
            data, ext = _encode(png, self.image_format)
            (d / f"f{i}.{ext}").write_bytes(data)
            files["frontiers"].append(f"d/{did}/f{i}.{ext}")
            files[f"f{i}"] = f"d/{did}/f{i}.{ext}"
        pts = [np.asarray(f.points, dtype=np.float32).reshape(-1, 2) for f in ctx.frontiers]
        np.savez_compressed(d / "grid.npz", data=ctx.grid.data, resolution=np.float64(ctx.grid.resolution),
                            origin=np.asarray(ctx.grid.origin, dtype=np.float64),
                            points=np.concatenate(pts) if pts else np.zeros((0, 2), np.float32),
                            offsets=np.cumsum([0] + [len(p) for p in pts]).astype(np.int64))
        files["grid"] = f"d/{did}/grid.npz"
        self._pending = {
            "order": len(self.rows), "step": ctx.step, "pose": [ctx.pose.x, ctx.pose.y, ctx.pose.yaw],
            "candidates": [{"index": f.index, "goal": [round(f.goal[0], 4), round(f.goal[1], 4)],
                            "centroid": [round(f.centroid[0], 4), round(f.centroid[1], 4)],
                            "size": f.size, "distance_m": round(f.distance_m, 4)} for f in ctx.frontiers],
            "decision_points": [list(p) for p in ctx.decision_points],
            "blacklist": [list(p) for p in ctx.blacklist],
            "path_distances": [round(x, 4) if np.isfinite(x) else None for x in ctx.path_distances()],
            "files": files,
        }

    def after(self, choice: Choice) -> None:
        if self._pending is None:
            return
        r = choice.record.get("rollout", {})
        regret = r.get("regret_m", [])
        self._pending.update(kind="decision_point", cost_m=r.get("cost_m"), regret_m=regret, level=r.get("level"),
                             best=int(np.argmin(regret)) if regret else choice.index, chosen=choice.index,
                             final_coverage=r.get("final_coverage"), termination=r.get("termination"))
        self.rows.append(self._pending)
        self._pending = None
        self._flush()

    def outcome(self, record: DecisionRecord) -> None:
        if self.rows and self.rows[-1]["step"] == record.step:
            self.rows[-1]["outcome"] = record.outcome
            self._flush()

    def _flush(self) -> None:
        atomic_write(self.folder / "rows.jsonl", "".join(json.dumps(jsonable(r)) + "\n" for r in self.rows))


def episode_name(world: str, seed: int) -> str:
    return f"{world_label(world)}-s{seed}"


def make_set(worlds: list[str], seeds: list[int], out: Path, preset: str = "default", overrides: list[str] | None = None,
             image_format: str = "png", force: bool = False, progress: bool = True,
             random_start: bool = False) -> dict[str, Any]:
    """Run one rollout episode per world and seed and write the decision set to ``out``
    (``random_start``: each seed chooses its own start instead of the world's)."""
    from vlmexplore.runner.episode import EpisodeSpec, run_episode
    from vlmexplore.vlm.prompt import load_prompt

    out = Path(out)
    if out.exists() and any(out.iterdir()) and not force:
        raise UserError(f"--out {out} exists and is not empty; give --force to replace it")
    if image_format not in ("png", "jpeg"):
        raise UserError(f"--image-format must be png or jpeg, got {image_format!r}")
    overrides = list(overrides or []) + ["rollout.capture=true", f"rollout.image_format={image_format}"]
    work = out / ".episodes"
    if out.exists() and force:
        shutil.rmtree(out)
    work.mkdir(parents=True)
    episodes: list[dict[str, Any]] = []
    decisions: list[dict[str, Any]] = []
    cfg_dict: dict[str, Any] = {}
    for world in worlds:
        for seed in seeds:
            name = episode_name(world, seed)
            folder = work / name
            if progress:
                print(f"decisions make: {name} ...", file=sys.stderr, flush=True)
            spec = EpisodeSpec(world=world, selector="rollout", preset=preset, seed=seed, overrides=overrides,
                               random_start=random_start)
            result = run_episode(spec, folder)
            cfg_dict = result.get("config", {})
            rows_file = folder / "decision_set" / "rows.jsonl"
            rows = [json.loads(x) for x in rows_file.read_text().splitlines()] if rows_file.exists() else []
            for r in rows:
                r["id"] = f"{name}-{r['order']:04d}"
                r["episode"] = name
                r["world"] = world
                r["seed"] = seed
                new_files: dict[str, Any] = {}
                for key, rel in r["files"].items():
                    if key == "frontiers":
                        continue
                    dst = Path("d") / name / Path(rel).relative_to("d")
                    (out / dst).parent.mkdir(parents=True, exist_ok=True)
                    shutil.copyfile(folder / "decision_set" / rel, out / dst)
                    new_files[key] = str(dst)
                new_files["frontiers"] = [new_files[f"f{i}"] for i in range(len(r["candidates"]))]
                r["files"] = new_files
                decisions.append(r)
            episodes.append({"episode": name, "world": world, "seed": seed, "random_start": random_start,
                             "start": result.get("start"), "decisions": len(rows),
                             "coverage": result.get("coverage"), "distance_m": result.get("distance_m"),
                             "termination": result.get("termination"), "selector_share": result.get("selector_share")})
            if progress:
                print(f"decisions make: {name}: {len(rows)} decisions, {result.get('termination')} at "
                      f"{100 * (result.get('coverage') or 0):.1f}% after {result.get('distance_m', 0):.1f} m",
                      file=sys.stderr, flush=True)
    from vlmexplore.core.config import config_from_dict

    cfg = config_from_dict(cfg_dict) if cfg_dict else None
    prompt = load_prompt(cfg.vlm.prompt) if cfg is not None else load_prompt()
    atomic_write(out / "prompt.txt", prompt)
    header = {"format": FORMAT, "version": VERSION, "vlmexplore": __version__, "preset": preset,
              "overrides": overrides, "image_format": image_format, "config": cfg_dict, "episodes": episodes,
              "decisions": len(decisions)}
    atomic_write(out / MANIFEST, "".join(json.dumps(jsonable(x)) + "\n" for x in [header, *decisions]))
    ep_lines = "\n".join(f"- {e['world']} (seed {e['seed']}): {e['decisions']} decisions" for e in episodes)
    atomic_write(out / "README.md", README.format(fmt=FORMAT, version=VERSION, n_ep=len(episodes), vv=__version__,
                                                  preset=preset, episodes=ep_lines,
                                                  ext="jpg" if image_format == "jpeg" else "png"))
    shutil.rmtree(work, ignore_errors=True)
    return header
