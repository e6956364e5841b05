"""One episode: a world, a simulated robot, a method; its folder of results.

``run_episode(spec, out_dir)`` is the single entry point used by ``vlmexplore explore`` and by
the benchmark runner. It runs the episode through the one runner of
:mod:`vlmexplore.runner.live` (:func:`~vlmexplore.runner.live.run_loop`: the method and selector,
the stop rule, :func:`drive`), which the ROS nodes run on a live robot; the files go through the
episode writer (:mod:`vlmexplore.runner.writer`). Every file is written atomically; Ctrl-C writes what was done so
far with ``termination: interrupted``. The terminations are listed in
:mod:`vlmexplore.runner.terminations`.

The same spec (world, method, selector, preset, seed, start, config) gives the same episode: every
limit but the wall-time one is checked on robot time at every ``stop()`` call, and the progress
display only reads the robot.
"""

from __future__ import annotations

import logging
import platform
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

import vlmexplore.core.frontiers  # noqa: F401  (registers compiled kernels that warm_kernels loads)
from vlmexplore import __version__
from vlmexplore.core.config import Config
from vlmexplore.core.errors import UserError
from vlmexplore.core.ports import Pose
from vlmexplore.runner.live import (
    RunSpec,
    SelectorHook,
    build_method,
    build_selector,
    drive,
    make_run_config,
    run_loop,
)
from vlmexplore.runner.outdir import clear_episode
from vlmexplore.runner.progress import Display, Progress, auto_progress
from vlmexplore.runner.record import SELECTOR_KINDS, EpisodeRecorder, vlm_fields
from vlmexplore.runner.registry import METHODS, SELECTORS
from vlmexplore.runner.terminations import ERROR, INTERRUPTED, judged_termination
from vlmexplore.runner.writer import EpisodeWriter
from vlmexplore.util import jit, signals
from vlmexplore.util.suggest import unknown_name

log = logging.getLogger(__name__)


@dataclass
class EpisodeSpec:
    world: str = "office"
    method: str = "frontier"
    selector: str = "nearest"
    preset: str = "default"
    seed: int = 0
    start: tuple[float, float, float] | None = None
    random_start: bool = False  # the start chosen by the seed, not the world's own (ignored with start)
    config_file: str | None = None
    overrides: list[str] = field(default_factory=list)
    max_distance: float | None = None

    def config(self) -> Config:
        return make_run_config(self.preset, self.config_file, self.overrides, self.max_distance)

    def run_spec(self) -> RunSpec:
        return RunSpec(self.method, self.selector, self.preset, self.seed, self.config_file, list(self.overrides),
                       self.max_distance)


def new_run_dir(name: str, root: Path = Path("runs")) -> Path:
    """A folder under ``root`` that does not exist yet: ``YYYYmmdd-HHMMSS-name[-k]``."""
    base = root / f"{time.strftime('%Y%m%d-%H%M%S')}-{name}"
    out, k = base, 1
    while out.exists():
        k += 1
        out = base.with_name(f"{base.name}-{k}")
    return out


def default_run_dir(world: str, method: str, selector: str, seed: int) -> Path:
    """``runs/<time>-<world label>-<selector or method>-s<seed>``: where ``explore`` writes by default."""
    from vlmexplore.worlds.label import world_label

    name = method if method != "frontier" else selector
    return new_run_dir(f"{world_label(world)}-{name}-s{seed}")


def validate_names(spec: EpisodeSpec) -> None:
    if spec.method not in METHODS:
        raise UserError(unknown_name("method", spec.method, METHODS))
    if spec.method == "frontier" and spec.selector not in SELECTORS:
        raise UserError(unknown_name("selector", spec.selector, SELECTORS))


def run_episode(
    spec: EpisodeSpec,
    out_dir: Path,
    progress: Progress | bool | None = None,
    selector_hook: SelectorHook | None = None,
    replace: bool = False,
) -> dict[str, Any]:
    """Run one episode and write its folder; returns the result.json content.

    ``selector_hook`` wraps the paper's loop's selector (the decision sets' capture uses it to
    watch every decision without changing it). ``replace``: first remove what an earlier episode
    wrote into ``out_dir`` (:func:`~vlmexplore.runner.outdir.clear_episode`, ``explore --force``),
    once the inputs are known to be good (before the method is built: a VLM selector opens its
    record then).

    ``progress``: True for a bar on a terminal and progress lines elsewhere
    (:func:`~vlmexplore.runner.progress.auto_progress`), or a :class:`Progress` of one's own.
    Raises UserError for bad input (unknown world, start in a wall, bad config) before anything runs.
    """
    from vlmexplore.sim.robot import SimRobot
    from vlmexplore.worlds.catalogue import load_world
    from vlmexplore.worlds.label import world_label
    from vlmexplore.worlds.resample import resample
    from vlmexplore.worlds.start import resolve_start

    validate_names(spec)
    cfg = spec.config()
    world = resample(load_world(spec.world, seed=spec.seed if spec.random_start else None), cfg.sim.grid_cell_m)
    start = resolve_start(world, spec.start, cfg.sim.robot_radius_m)
    rng = np.random.default_rng(spec.seed)
    out_dir = Path(out_dir)
    if replace:  # once the world, the start and the config are known to be good
        clear_episode(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    strategy = build_method(spec.method, spec.selector, cfg, rng, out_dir, selector_hook)
    selector_name = spec.selector if spec.method == "frontier" else ""
    writer = EpisodeWriter(out_dir)
    with signals.deferred(raise_at_end=False):  # from config.yaml on, a signal ends the episode at its first step
        writer.config({
            "world": spec.world, "method": spec.method, "selector": selector_name, "preset": spec.preset,
            "seed": spec.seed, "start": list(start), "max_distance": spec.max_distance,
            "overrides": list(spec.overrides), "config_file": spec.config_file, "config": cfg.to_dict(),
        })
        sink = auto_progress() if progress is True else (progress or None)
        begin = getattr(sink, "begin", None)
        if begin is not None:  # the first line, once the inputs are good, before the simulator loads
            begin(f"starting {world_label(spec.world)} with {selector_name or spec.method}, seed {spec.seed}, "
                  f"into {out_dir}")
        robot = SimRobot(world, cfg, np.random.default_rng([spec.seed, 1]), Pose(*start))
        warm_kernels()
        rec = EpisodeRecorder(out_dir=out_dir)
        display = Display(sink, robot)
    try:  # the display reads the robot only: it never changes the episode
        res = run_loop(spec.run_spec(), cfg, robot, rec, out_dir, robot.coverage, tick=display.tick,
                       strategy=strategy)
    finally:
        display.close()
    rec.extra["cpu_time_s"] = res.cpu_s
    termination = judged_termination(res.termination, robot.coverage(), cfg.limits.explored_coverage)
    if res.termination == INTERRUPTED and signals.received_name():
        rec.extra["interrupted_by"] = signals.received_name()  # SIGINT (Ctrl-C), SIGTERM or SIGHUP
    with signals.deferred():  # a signal now waits until the folder is whole
        return write_outputs(writer, spec, cfg, world, robot, rec, start, termination, res.wall_s, res.error,
                             selector_name)


def write_outputs(writer: EpisodeWriter, spec: EpisodeSpec, cfg: Config, world: Any, robot: Any,
                  rec: EpisodeRecorder, start: tuple[float, float, float], termination: str, wall: float,
                  error: str | None, selector_name: str) -> dict[str, Any]:
    traj = robot.trajectory_rows()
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
        **vlm_fields(rec),
        "sensing_steps": getattr(robot, "sensing_steps", None),
        "collisions": getattr(robot, "collisions", None),  # motions the ground truth stopped
        "scan_points": [list(p) for p in rec.scan_points],
        "resolution": world.resolution,
        "origin": list(world.origin),
        **rec.extra,
        "status": "ok" if termination != ERROR else "failed",
        "error": error,
        "config": cfg.to_dict(),
        "version": __version__,
        "python": platform.python_version(),
        "numpy": np.__version__,
    }
    writer.trajectory(traj)
    writer.coverage(robot.coverage_log())
    writer.arrays(
        world_cells=world.cells, revealed=robot.revealed_mask(), navigable=robot.navigable_mask(),
        occupancy=robot.occupancy().data, resolution=np.float64(world.resolution),
        origin=np.asarray(world.origin, dtype=np.float64),
    )
    writer.map_png(robot.occupancy(), robot.pose(), traj, rec)
    writer.result(result)
    return result


def summary_line(result: dict[str, Any]) -> str:
    line = (
        f"{result['termination']}: coverage {100 * result['coverage']:.1f}% after {result['distance_m']:.1f} m, "
        f"{result['decisions']} decisions{goals_summary(result.get('goals'))}, {result['sim_time_s']:.0f} s simulated "
        f"in {result['wall_time_s']:.1f} s ({result['realtime_factor'] or 0:.0f}x real time)"
    )
    return line + vlm_summary(result.get("vlm"))


def goals_summary(goals: dict[str, int] | None) -> str:
    """`` (the selector chose 12 of 20 goals)`` for the paper's loop, "" otherwise."""
    if not goals:
        return ""
    total = sum(goals.values())
    chosen = sum(goals.get(k, 0) for k in SELECTOR_KINDS)
    return f" (the selector chose {chosen} of {total} goals)" if total else ""


def counts_line(c: dict[str, Any]) -> str:
    """The summary line's part from the VLM selector's counts (``vlm/counts.py``): ``7 decisions
    (4 corrected), 1 fallback; 12 requests, 4 invalid replies, 1 retry`` (what is zero is left out
    after the first two)."""

    def n(value: int | float, one: str, many: str | None = None) -> str:
        return f"{int(value)} {one if int(value) == 1 else (many or one + 's')}"

    decisions = n(c.get("answered", 0), "decision")
    if c.get("corrected"):
        decisions += f" ({int(c['corrected'])} corrected)"
    text = f"{decisions}, {n(c.get('fallbacks', 0), 'fallback')}"
    if c.get("blacklisted_all"):
        text += f", {int(c['blacklisted_all'])} unreadable (all candidates blacklisted)"
    extra = [n(c.get("requests", 0), "request")]
    for key, one, many in (("invalid_replies", "invalid reply", "invalid replies"), ("retries", "retry", "retries"),
                           ("context_resets", "context reset", None)):
        if c.get(key):
            extra.append(n(c[key], one, many))
    return text + "; " + ", ".join(extra)


def vlm_summary(vlm: dict[str, Any] | None) -> str:
    """``; VLM: 12 decisions (2 corrected), 1 fallback; 15 requests, 2 invalid replies, 1 retry``
    (a replay says whose), or "" without a VLM."""
    if not vlm:
        return ""
    label = f"VLM (replay of {vlm['replay_of']})" if vlm.get("replay_of") else "VLM"
    return f"; {label}: {counts_line(vlm)}"


__all__ = ["EpisodeSpec", "build_method", "build_selector", "default_run_dir", "drive", "make_run_config",
           "new_run_dir", "run_episode", "summary_line"]


def warm_kernels() -> None:
    """Load the compiled kernels the drive will call (a few milliseconds each, the first time in a
    process) before its clock starts; the robot's first sensing step has loaded its own."""
    import vlmexplore.nav.navigator  # noqa: F401  (with core.frontiers, the modules that register kernels)
    import vlmexplore.sim.kernels  # noqa: F401

    jit.warm_up()
