"""The one runner of an episode: a method (with its selector) driving a robot to its stop rule.

:func:`run_loop` is the part every episode shares: the method and selector built from their
names and the seed, the stop rule (``cfg.limits`` and the stall rule), the recorder opened and
closed around :func:`drive`. The simulator's :func:`~vlmexplore.runner.episode.run_episode` calls
it with the simulated robot; :func:`run_live` wraps it for a robot that runs by itself (ROS 1,
ROS 2, your own adapter): the configuration written first, the stall rule on the known free area
of the robot's own map (:class:`KnownArea`; a real robot has no ground truth), pause/resume
restarting the stall clock, ``rejected`` when the navigation server rejected every goal, the
optional return to the start pose, then ``trajectory.csv``, ``map.png`` and ``result.json``
through the episode writer, and the exit status.

An adapter only plumbs messages: it builds its robot (:class:`LiveRobot`), a recorder (the ROS
nodes' publishes markers), a :class:`NodeLog`, connects, and calls :func:`run_live`. Nothing here
imports a ROS client library.

Exit status of :func:`run_live`: 0 when exploration ended (``complete``, a limit), 1 for
``stuck`` (also when the server failed every goal it was sent: none reached), ``rejected`` or
``error``, 130 when interrupted (Ctrl-C, SIGTERM, the node shut down).
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from vlmexplore import __version__
from vlmexplore.core.config import Config, make_config
from vlmexplore.core.errors import EpisodeStop, UserError
from vlmexplore.core.grid import FREE, OccupancyGrid
from vlmexplore.core.ports import NavResult, Pose, Robot, Selector
from vlmexplore.runner.record import EpisodeRecorder, StopCheck, vlm_fields
from vlmexplore.runner.registry import method_factory, selector_factory
from vlmexplore.runner.stop import COVERAGE_MIN_GAIN, StopRule
from vlmexplore.runner.terminations import ERROR, FINISHED, INTERRUPTED, REJECTED, STUCK, method_termination
from vlmexplore.runner.writer import EpisodeWriter
from vlmexplore.util import signals
from vlmexplore.util.atomic import storage_failure

log = logging.getLogger(__name__)

KNOWN_AREA_MIN_GAIN_M2 = 0.25  # the stall rule on a live robot: "grew" means by at least this much known free area


@dataclass
class RunSpec:
    """What to run, whatever the robot: the method, its selector, the config and the seed."""

    method: str = "frontier"
    selector: str = "nearest"
    preset: str = "default"
    seed: int = 0
    config_file: str | None = None
    overrides: list[str] = field(default_factory=list)
    max_distance: float | None = None

    def config(self) -> Config:
        return make_run_config(self.preset, self.config_file, self.overrides, self.max_distance)


def make_run_config(preset: str, config_file: str | None, overrides: list[str],
                    max_distance: float | None = None) -> Config:
    """The config of a run: the preset, then the config file, then ``--set`` overrides, then
    ``--max-distance`` (a UserError when it is not a positive number of metres)."""
    cfg = make_config(preset, config_file, overrides)
    if max_distance is not None:
        if not (max_distance > 0 and math.isfinite(max_distance)):
            raise UserError(f"--max-distance must be a positive number of metres, got {max_distance}")
        cfg.limits.max_distance_m = float(max_distance)
    return cfg


def build_selector(name: str, cfg: Config, rng: np.random.Generator, out_dir: Path | None) -> Selector:
    """The selector ``--selector NAME`` names (see :mod:`vlmexplore.runner.registry`)."""
    selector: Selector = selector_factory(name)(cfg, rng, out_dir)
    return selector


SelectorHook = Callable[[Selector], Selector]


def build_method(method: str, selector: str, cfg: Config, rng: np.random.Generator, out_dir: Path | None,
                 selector_hook: SelectorHook | None = None) -> Any:
    """The Strategy for ``--method``; the paper's loop (``frontier``) gets the selector built here
    (passed through ``selector_hook`` when one is given: a wrapper that watches its decisions)."""
    factory = method_factory(method)
    if method == "frontier":
        sel = build_selector(selector, cfg, rng, out_dir)
        return factory(cfg, rng, out_dir, selector=selector_hook(sel) if selector_hook else sel)
    return factory(cfg, rng, out_dir)


def drive(strategy: Any, robot: Robot, rec: EpisodeRecorder, stop: StopCheck, method: str,
          interrupts: tuple[type[BaseException], ...] = (KeyboardInterrupt,),
          known_errors: tuple[type[Exception], ...] = ()) -> tuple[str, str | None]:
    """Run ``strategy`` to its end; returns (termination, error message or None).

    ``interrupts`` end it ``interrupted``; :class:`~vlmexplore.core.errors.EpisodeStop` ends it with
    its own termination; a :class:`UserError` and a failed write (a full or read-only disk,
    :func:`~vlmexplore.util.atomic.storage_failure`) propagate (said in one line); any other
    exception ends it ``error`` (logged with its traceback, except ``known_errors``: their message
    says it all). A baseline's ``complete`` becomes ``no_frontiers``."""
    try:
        termination = strategy.run(robot, rec, stop)
    except interrupts:
        return INTERRUPTED, None
    except EpisodeStop as exc:
        return exc.termination, str(exc)
    except UserError:
        raise
    except known_errors as exc:
        log.error("episode stopped: %s", exc)
        return ERROR, str(exc)
    except Exception as exc:  # keep what was done, record the error
        if storage_failure(exc) is not None:
            raise
        if signals.caused_by_stop(exc):  # the signal's exception, wrapped by the C code it reached
            return INTERRUPTED, None
        log.exception("episode failed")
        return ERROR, f"{type(exc).__name__}: {exc}"
    return method_termination(termination, method), None


@dataclass
class Outcome:
    termination: str
    error: str | None
    wall_s: float
    cpu_s: float
    rule: StopRule


def run_loop(spec: RunSpec, cfg: Config, robot: Any, rec: EpisodeRecorder, out_dir: Path | None,
             progress: Callable[[], float] | None, *, min_gain: float = COVERAGE_MIN_GAIN,
             interrupted: Callable[[], bool] | None = None,
             interrupts: tuple[type[BaseException], ...] = (KeyboardInterrupt,),
             known_errors: tuple[type[Exception], ...] = (), tick: Callable[[], None] | None = None,
             wall_clock: Callable[[], float] = time.perf_counter,
             on_rule: Callable[[StopRule], None] | None = None, strategy: Any = None,
             keep_open: bool = False) -> Outcome:
    """Build the method (unless given), open the recorder, run to the stop rule, close it (or,
    with ``keep_open``, leave it open for what the caller records after the episode).

    ``progress`` is the stall rule's measure (coverage in simulation, :class:`KnownArea` live);
    ``tick`` runs after each stop check (a progress display: it must only read the robot);
    ``on_rule`` sees the stop rule before the method starts (pause/resume restart its stall clock)."""
    if strategy is None:
        strategy = build_method(spec.method, spec.selector, cfg, np.random.default_rng(spec.seed), out_dir)
    rec.open()
    try:
        rule = StopRule(cfg.limits, robot, lambda: rec.decisions, progress=progress, min_gain=min_gain,
                        interrupted=interrupted, wall_clock=wall_clock)
        if on_rule is not None:
            on_rule(rule)

        def stop() -> str | None:
            signals.raise_pending()  # a signal held back while the episode was set up
            reason = rule()
            if tick is not None:
                tick()
            return reason

        t_cpu0 = time.process_time()
        termination, error = drive(strategy, robot, rec, stop, spec.method, interrupts, known_errors)
    except BaseException:
        rec.close()
        raise
    if not keep_open:
        rec.close()
    return Outcome(termination, error, rule.wall_elapsed(), time.process_time() - t_cpu0, rule)


class KnownArea:
    """The live stall rule's progress measure: the known free area (m^2) of the latest map.

    Coverage needs the ground truth, which a real robot does not have; the free area its map
    knows grows as it explores. Computed once per map received."""

    def __init__(self, robot: Any) -> None:
        self.robot = robot
        self._count = -1
        self._value = 0.0

    def __call__(self) -> float:
        n = self.robot.map_count()
        if n != self._count:
            self._count = n
            self._value = free_area(self.robot.last_map()) or 0.0
        return self._value


def free_area(grid: OccupancyGrid | None) -> float | None:
    return float((grid.data == FREE).sum()) * grid.resolution ** 2 if grid is not None else None


class LiveRobot(Robot, Protocol):
    """A robot that runs by itself: the Robot port plus what the live runner reports."""

    goals_sent: int
    goals_rejected: int
    goals_aborted: int

    def last_map(self) -> OccupancyGrid | None: ...

    def map_count(self) -> int: ...

    def trajectory_rows(self) -> list[tuple[float, float, float, float]]: ...

    def close(self) -> None: ...


class NodeLog(Protocol):
    """How the adapter logs and says it is shutting down."""

    def info(self, text: str) -> None: ...

    def warn(self, text: str) -> None: ...

    def error(self, text: str) -> None: ...

    def is_shutdown(self) -> bool: ...


@dataclass
class LiveRun:
    """One live episode's setting, as the adapter knows it."""

    spec: RunSpec
    cfg: Config
    out: Path
    node: NodeLog
    node_name: str  # written to config.yaml
    params: dict[str, Any]  # the node's resolved parameters, written to config.yaml
    world: str = "ros"  # result.json "world": a real robot's map has no catalogue name
    server: str = "move_base"  # how the log names the navigation server ...
    server_param: str = "~move_base_action"  # ... and the parameter naming it
    return_to_start: bool = False
    interrupts: tuple[type[BaseException], ...] = (KeyboardInterrupt,)
    known_errors: tuple[type[Exception], ...] = ()
    on_rule: list[Callable[[StopRule], None]] = field(default_factory=list)


def run_live(run: LiveRun, robot: LiveRobot, rec: EpisodeRecorder) -> int:
    """The episode on a connected live robot; writes the episode folder; returns the exit status."""
    spec, cfg, node, out = run.spec, run.cfg, run.node, run.out
    out.mkdir(parents=True, exist_ok=True)
    strategy = build_method(spec.method, spec.selector, cfg, np.random.default_rng(spec.seed), out)
    start = robot.pose()
    writer = EpisodeWriter(out)
    writer.config({"node": run.node_name, "selector": spec.selector, "preset": spec.preset, "seed": spec.seed,
                   "params": run.params, "overrides": list(spec.overrides), "config_file": spec.config_file,
                   "max_distance": spec.max_distance, "config": cfg.to_dict()})

    def on_rule(rule: StopRule) -> None:
        for hook in run.on_rule:
            hook(rule)

    res = run_loop(spec, cfg, robot, rec, out, KnownArea(robot), min_gain=KNOWN_AREA_MIN_GAIN_M2,
                   interrupted=node.is_shutdown, interrupts=run.interrupts, known_errors=run.known_errors,
                   wall_clock=time.monotonic, on_rule=on_rule, strategy=strategy, keep_open=True)
    termination, error = res.termination, res.error
    if termination == ERROR:
        node.error(f"exploration stopped: {error}")
    sent, rejected, aborted = robot.goals_sent, robot.goals_rejected, robot.goals_aborted
    if sent > 0 and rejected == sent and termination != INTERRUPTED:
        node.error(f"{run.server} rejected every goal ({rejected} of {sent}); the robot never moved: check "
                   f"{run.server} and {run.server_param}")
        termination = REJECTED
    elif sent > 0 and rejected + aborted == sent and termination in FINISHED:
        node.error(f"{run.server} failed every goal ({aborted} aborted, {rejected} rejected of {sent}); the robot "
                   f"reached none: check {run.server} and {run.server_param}")
        termination = STUCK
    node.info(f"exploration ended: {termination} after {rec.decisions} decisions, {robot.odometer():.1f} m")
    returned: bool | None = None
    if run.return_to_start and termination not in (INTERRUPTED, ERROR):
        returned = return_to(start, robot, rec, node, run.interrupts + run.known_errors)
    rec.close()
    robot.close()
    write_live_outputs(EpisodeWriter(out), robot, rec, start, termination, error, res.wall_s, returned, run)
    node.info(f"wrote {out}")
    if termination == INTERRUPTED:
        return 130
    return 1 if termination in (STUCK, ERROR, REJECTED) else 0


def return_to(start: Pose, robot: LiveRobot, rec: EpisodeRecorder, node: NodeLog,
              failures: tuple[type[BaseException], ...]) -> bool:
    """Drive back to ``start`` (recorded as two events); True when it got there."""
    rec.event({"event": "return_to_start", "to": [start.x, start.y], "t": robot.now()})
    node.info(f"returning to the start ({start.x:.2f}, {start.y:.2f})")
    try:
        res: NavResult = robot.navigate(start.x, start.y, start.yaw, monitor=node.is_shutdown)
        rec.event({"event": "nav", "decision": "return_to_start", "goal": [start.x, start.y],
                   "success": res.success, "reason": res.reason, "distance_m": res.distance_m,
                   "duration_s": res.duration_s, "t": robot.now()})
        return res.success
    except failures as exc:
        node.warn(f"return to start failed: {exc or type(exc).__name__}")
        return False


def write_live_outputs(writer: EpisodeWriter, robot: LiveRobot, rec: EpisodeRecorder, start: Pose,
                       termination: str, error: str | None, wall: float, returned: bool | None,
                       run: LiveRun) -> None:
    """trajectory.csv, map.png (when a map arrived) and result.json of a live episode."""
    spec = run.spec
    rows = robot.trajectory_rows()
    writer.trajectory(rows)
    grid = robot.last_map()
    last = rows[-1] if rows else (0.0, start.x, start.y, start.yaw)
    if grid is not None:
        writer.map_png(grid, Pose(last[1], last[2], last[3]), rows, rec)
    result = {
        "world": run.world, "method": spec.method, "selector": spec.selector, "preset": spec.preset,
        "seed": spec.seed, "start": [start.x, start.y, start.yaw], "coverage": None,
        "distance_m": robot.odometer(), "termination": termination, "decisions": rec.decisions,
        "sim_time_s": last[0], "wall_time_s": wall, "ros_time_s": last[0],
        "final_pose": [last[1], last[2], last[3]], "returned_to_start": returned,
        "goals_sent": robot.goals_sent, "goals_rejected": robot.goals_rejected,
        "goals_aborted": robot.goals_aborted,
        "markers_published": getattr(rec, "published", 0), "scan_points": [list(p) for p in rec.scan_points],
        "known_free_m2": free_area(grid), **vlm_fields(rec), **rec.extra, "status": "ok" if termination != ERROR else "failed",
        "error": error, "config": run.cfg.to_dict(), "version": __version__,
    }
    writer.result(result)
