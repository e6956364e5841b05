"""One episode: a world, a simulated robot, a method; its folder of results.

``run_episode(spec, out_dir)`` is the single entry point used by ``vlmexplore explore`` and by
the benchmark runner. Every file is written atomically (temp file, then rename); Ctrl-C writes
what was done so far with ``termination: interrupted``.
"""

from __future__ import annotations

import csv
import io
import json
import logging
import math
import os
import platform
import tempfile
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from vlmexplore import __version__
from vlmexplore.core.config import Config, make_config
from vlmexplore.core.errors import UserError
from vlmexplore.core.ports import Pose
from vlmexplore.runner.record import EpisodeRecorder
from vlmexplore.runner.registry import METHODS, SELECTORS, method_factory
from vlmexplore.util.jsonsafe import jsonable

log = logging.getLogger(__name__)


@dataclass
class EpisodeSpec:
    world: str = "office"
    method: str = "frontier"
    selector: str = "nearest"
    preset: str = "default"
    seed: int = 0
    start: tuple[float, float, float] | None = None
    config_file: str | None = None
    overrides: list[str] = field(default_factory=list)
    max_distance: float | None = None

    def config(self) -> Config:
        cfg = make_config(self.preset, self.config_file, self.overrides)
        if self.max_distance is not None:
            if not (self.max_distance > 0 and math.isfinite(self.max_distance)):
                raise UserError(f"--max-distance must be a positive number of metres, got {self.max_distance}")
            cfg.limits.max_distance_m = float(self.max_distance)
        return cfg


def _atomic_write(path: Path, data: bytes | str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data.encode("utf-8") if isinstance(data, str) else data)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def _csv(header: list[str], rows: list[tuple[float, ...]], digits: int = 4) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for r in rows:
        w.writerow([f"{v:.{digits}f}" for v in r])
    return buf.getvalue()


def new_run_dir(name: str, root: Path = Path("runs")) -> Path:
    """A folder under ``root`` that does not exist yet: ``YYYYmmdd-HHMMSS-name[-k]``."""
    base = root / f"{time.strftime('%Y%m%d-%H%M%S')}-{name}"
    out, k = base, 1
    while out.exists():
        k += 1
        out = base.with_name(f"{base.name}-{k}")
    return out


def validate_names(spec: EpisodeSpec) -> None:
    if spec.method not in METHODS:
        raise UserError(f"unknown method {spec.method!r}; choose from {', '.join(sorted(METHODS))}")
    if spec.method == "frontier" and spec.selector not in SELECTORS:
        raise UserError(f"unknown selector {spec.selector!r}; choose from {', '.join(sorted(SELECTORS))}")


def run_episode(
    spec: EpisodeSpec,
    out_dir: Path,
    progress: bool = False,
    on_progress: Callable[[float, float], None] | None = None,
) -> dict[str, Any]:
    """Run one episode and write its folder; returns the result.json content.

    Raises UserError for bad input (unknown world, start in a wall, bad config) before anything runs.
    """
    from vlmexplore.sim.robot import SimRobot
    from vlmexplore.worlds.catalogue import choose_start, load_world, validate_start
    from vlmexplore.worlds.resample import resample

    validate_names(spec)
    cfg = spec.config()
    world = resample(load_world(spec.world, seed=spec.seed), cfg.sim.grid_cell_m)
    radius = cfg.sim.robot_radius_m
    if spec.start is not None:
        sx, sy, syaw = spec.start
        validate_start(world, sx, sy, syaw, radius)
        start = (float(sx), float(sy), float(syaw))
    elif world.start is not None:
        start = tuple(float(v) for v in world.start)  # type: ignore[assignment]
        validate_start(world, *start, radius)
    else:
        start = choose_start(world, radius)
    rng = np.random.default_rng(spec.seed)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    factory = method_factory(spec.method)
    if spec.method == "frontier":
        strategy = factory(cfg, rng, out_dir, selector=spec.selector)
    else:
        strategy = factory(cfg, rng, out_dir)
    selector_name = spec.selector if spec.method == "frontier" else ""
    run_config = {
        "world": spec.world, "method": spec.method, "selector": selector_name, "preset": spec.preset,
        "seed": spec.seed, "start": list(start), "max_distance": spec.max_distance,
        "overrides": list(spec.overrides), "config_file": spec.config_file, "config": cfg.to_dict(),
    }
    _atomic_write(out_dir / "config.yaml", yaml.safe_dump(jsonable(run_config), sort_keys=False))

    robot = SimRobot(world, cfg, np.random.default_rng([spec.seed, 1]), Pose(*start))
    rec = EpisodeRecorder(out_dir=out_dir)
    rec.open()
    lim = cfg.limits
    t_wall0 = time.perf_counter()
    t_cpu0 = time.process_time()
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=100, unit="%", bar_format="{desc} |{bar}| {n:.1f}% coverage {postfix}", leave=False)
    last_ui = [0.0]
    best = [robot.coverage(), robot.now()]  # best coverage so far, and the robot time it was reached

    def stop() -> str | None:
        now_wall = time.perf_counter()
        if now_wall - last_ui[0] > 0.2:
            last_ui[0] = now_wall
            cov = robot.coverage()
            if bar is not None:
                bar.n = round(100 * cov, 1)
                bar.set_postfix_str(f"{robot.odometer():.1f} m")
            if on_progress is not None:
                on_progress(cov, robot.odometer())
            if cov >= best[0] + 0.001:
                best[0], best[1] = cov, robot.now()
            elif lim.stall_s > 0 and robot.now() - best[1] > lim.stall_s:
                return "stuck"  # e.g. explore_lite switching between two goals for ever
        if robot.odometer() >= lim.max_distance_m:
            return "max_distance"
        if robot.now() >= lim.max_sim_time_s or now_wall - t_wall0 >= lim.max_wall_time_s:
            return "max_time"
        if rec.decisions >= lim.max_decisions:
            return "max_decisions"
        return None

    error: str | None = None
    try:
        termination = strategy.run(robot, rec, stop)
    except KeyboardInterrupt:
        termination = "interrupted"
    except UserError:
        rec.close()
        raise
    except Exception as exc:  # keep what was done, record the error
        log.exception("episode failed")
        termination = "error"
        error = f"{type(exc).__name__}: {exc}"
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - t_wall0
    rec.extra["cpu_time_s"] = time.process_time() - t_cpu0
    rec.close()
    result = write_outputs(out_dir, spec, cfg, world, robot, rec, start, termination, wall, error, selector_name)
    return result


def write_outputs(out_dir: Path, spec: EpisodeSpec, cfg: Config, world: Any, robot: Any, rec: EpisodeRecorder,
                  start: tuple[float, float, float], termination: str, wall: float, error: str | None,
                  selector_name: str) -> dict[str, Any]:
    from vlmexplore.draw.annotate import encode_png, final_map

    traj = robot.trajectory_rows()
    cov_rows = robot.coverage_log()
    sim_time = robot.now()
    result: dict[str, Any] = {
        "world": spec.world,
        "world_source": getattr(world, "source", ""),
        "method": spec.method,
        "selector": selector_name,
        "preset": spec.preset,
        "seed": spec.seed,
        "start": list(start),
        "coverage": robot.coverage(),
        "distance_m": robot.odometer(),
        "termination": termination,
        "decisions": rec.decisions,
        "sim_time_s": sim_time,
        "wall_time_s": wall,
        "realtime_factor": sim_time / wall if wall > 0 else None,
        "vlm_calls": rec.vlm.calls,
        "vlm_wait_s": rec.vlm.wait_s,
        "vlm_tokens_in": rec.vlm.tokens_in,
        "vlm_tokens_out": rec.vlm.tokens_out,
        "vlm_fallbacks": rec.vlm.fallbacks,
        "sensing_steps": getattr(robot, "sensing_steps", None),
        "collisions": getattr(robot, "collisions", None),  # motions the ground truth stopped
        "scan_points": [list(p) for p in rec.scan_points],
        "resolution": world.resolution,
        "origin": list(world.origin),
        **rec.extra,
        "status": "ok" if termination != "error" else "failed",
        "error": error,
        "config": cfg.to_dict(),
        "version": __version__,
        "python": platform.python_version(),
        "numpy": np.__version__,
    }
    _atomic_write(out_dir / "trajectory.csv", _csv(["t", "x", "y", "yaw"], [tuple(r) for r in traj]))
    _atomic_write(out_dir / "coverage.csv", _csv(["distance_m", "coverage"], [tuple(r) for r in cov_rows], 5))
    buf = io.BytesIO()
    np.savez_compressed(
        buf, world_cells=world.cells, revealed=robot.revealed_mask(), navigable=robot.navigable_mask(),
        occupancy=robot.occupancy().data, resolution=np.float64(world.resolution),
        origin=np.asarray(world.origin, dtype=np.float64),
    )
    _atomic_write(out_dir / "episode.npz", buf.getvalue())
    p = robot.pose()
    xy = np.asarray([(r[1], r[2]) for r in traj], dtype=float).reshape(-1, 2)
    img = final_map(robot.occupancy(), p, xy, rec.scan_points, rec.frontiers, rec.decision_points, rec.blacklist,
                    max_px=1024, min_contour_points=cfg.frontier.min_contour_points)
    _atomic_write(out_dir / "map.png", encode_png(img))
    _atomic_write(out_dir / "result.json", json.dumps(jsonable(result), indent=1))
    return result


def summary_line(result: dict[str, Any]) -> str:
    return (
        f"{result['termination']}: coverage {100 * result['coverage']:.1f}% after {result['distance_m']:.1f} m, "
        f"{result['decisions']} decisions, {result['sim_time_s']:.0f} s simulated in {result['wall_time_s']:.1f} s "
        f"({result['realtime_factor'] or 0:.0f}x real time)"
    )


__all__ = ["EpisodeSpec", "run_episode", "summary_line", "asdict"]
