"""``vlmexplore ros``: the paper's loop (the same FrontierLoop and selector objects as in the
simulator) over a ``RosRobot``.

After each decision (and each navigation result, backtrack or blacklist change) it publishes a
``visualization_msgs/MarkerArray`` on ``~markers`` and logs the decision; ``std_msgs/Bool`` on
``~resume`` pauses (False: hold before the next goal) and resumes (True), as explore_lite's ROS 2
port; with ``~return_to_start`` it drives back to its start pose when exploration ends. It writes
to ``--out``: ``decisions.jsonl``, ``markers.jsonl`` (what it published, one line per array),
``trajectory.csv`` (map-frame pose as sampled from TF), ``map.png``, ``config.yaml`` and
``result.json``. Coverage is not known on a real robot (it needs the ground truth): the simulator
node reports it.

The episode is run by the simulator's runner pieces: the same stop rule (``cfg.limits``, with the
stall rule measured on the known free area of the map, see :class:`KnownArea`), the same
:func:`~vlmexplore.runner.episode.drive` and the same atomic episode writer.
``termination`` is one of :mod:`vlmexplore.runner.terminations`: the loop's (``complete``,
``max_distance``, ``stuck``, ...), or ``rejected`` when move_base rejected every goal sent,
``error`` when a wait ran out mid-run (for example move_base rejecting ``~max_rejections`` goals
in a row, or the clock stopping).
Exit status: 0 when exploration ended (``complete``, a limit), 1 for ``stuck``, ``rejected`` or
``error``, 2 for
a setup problem (no map, no TF, no move_base: one log line saying what to check), 130 on Ctrl-C.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np

from vlmexplore.core.grid import FREE
from vlmexplore.core.ports import Frontier, Pose
from vlmexplore.ros.markers import build_specs, summary, to_marker_array
from vlmexplore.runner.record import EpisodeRecorder
from vlmexplore.runner.terminations import ERROR, INTERRUPTED, REJECTED, STUCK
from vlmexplore.util.jsonsafe import jsonable

log = logging.getLogger(__name__)

EXPLORER_DEFAULTS: dict[str, Any] = {
    "marker_topic": "~markers",
    "resume_topic": "~resume",
    "return_to_start": False,
    "start_paused": False,
}

KNOWN_AREA_MIN_GAIN_M2 = 0.25  # the stall rule on ROS: "grew" means by at least this much known free area

REPUBLISH_EVENTS = ("nav", "backtrack", "blacklist_all", "dp_removed", "final_sweep", "sweep_unreachable",
                    "return_to_start")


@dataclass
class RosRecorder(EpisodeRecorder):
    """The episode recorder that also publishes markers and logs each decision."""

    publish: Any = None  # callable(MarkerArray) or None
    frame_id: str = "map"
    stamp: Any = None  # callable() -> ROS time
    loginfo: Any = None
    robot_xy: Any = None  # callable() -> (x, y)
    published: int = 0
    _goal: tuple[float, float] | None = None
    _caption: str = ""
    _labels: list[Frontier] = field(default_factory=list)
    _mfh: IO[str] | None = None

    def open(self) -> None:
        super().open()
        if self.out_dir is not None and self._mfh is None:
            self._mfh = (self.out_dir / "markers.jsonl").open("w", encoding="utf-8")

    def close(self) -> None:
        super().close()
        if self._mfh is not None:
            self._mfh.close()
            self._mfh = None

    def _say(self, text: str) -> None:
        if self.loginfo is not None:
            self.loginfo(text)

    def decision(self, entry: dict[str, Any]) -> None:
        super().decision(entry)
        cands = entry.get("candidates", [])
        choice = int(entry.get("choice", -1))
        by_goal = {(round(f.goal[0], 3), round(f.goal[1], 3)): f for f in self.frontiers}
        labels = []
        for c in cands:
            f = by_goal.get((c["goal"][0], c["goal"][1]))
            if f is None:  # a candidate not in the current list (the final sweep): its point only
                f = Frontier(index=int(c["index"]), goal=(float(c["goal"][0]), float(c["goal"][1])),
                             centroid=(float(c["goal"][0]), float(c["goal"][1])), points=np.empty((0, 2)),
                             size=int(c.get("size", 0)), distance_m=float(c.get("distance_m", 0.0)))
            labels.append(f)
        self._labels = labels
        ok = 0 <= choice < len(cands)
        self._goal = (float(cands[choice]["goal"][0]), float(cands[choice]["goal"][1])) if ok else None
        reason = entry.get("reason", "")
        self._caption = f"decision {self.decisions}: chose {choice} of {len(cands)} ({reason})"
        pose = entry.get("pose", [0.0, 0.0, 0.0])
        goal_txt = f"goal ({self._goal[0]:.2f}, {self._goal[1]:.2f})" if self._goal else "no goal"
        self._say(f"decision {self.decisions} [{entry.get('kind', '')}] at ({pose[0]:.2f}, {pose[1]:.2f}): "
                  f"{len(cands)} frontier(s), {entry.get('selector', '')} chose {choice} ({reason}), {goal_txt}")
        self._publish("decision")

    def event(self, entry: dict[str, Any]) -> None:
        super().event(entry)
        kind = entry.get("event", "")
        if kind == "nav":
            self._say(f"decision {entry.get('decision')}: navigation {entry.get('reason')} after "
                      f"{float(entry.get('distance_m', 0.0)):.2f} m")
        elif kind == "backtrack":
            to = entry.get("to", [0.0, 0.0])
            self._goal = (float(to[0]), float(to[1]))
            self._labels = []
            self._caption = f"backtrack to ({to[0]:.2f}, {to[1]:.2f})"
            self._say(f"no frontier here: backtracking to the decision point ({to[0]:.2f}, {to[1]:.2f})")
        elif kind == "return_to_start":
            to = entry.get("to", [0.0, 0.0])
            self._goal = (float(to[0]), float(to[1]))
            self._labels = []
            self._caption = "returning to start"
        if kind in REPUBLISH_EVENTS:
            self._publish(kind)

    def _publish(self, trigger: str) -> None:
        xy = self.robot_xy() if self.robot_xy is not None else None
        specs = build_specs(self._labels, self._goal, self.decision_points, self.blacklist, self._caption, xy)
        self.published += 1
        if self._mfh is not None:
            line = {"seq": self.published, "trigger": trigger, "decision": self.decisions, **summary(specs)}
            self._mfh.write(json.dumps(jsonable(line)) + "\n")
            self._mfh.flush()
        if self.publish is not None:
            try:
                self.publish(to_marker_array(specs, self.frame_id, self.stamp() if self.stamp else None))
            except Exception as exc:  # shutting down: publishers are closed
                log.debug("marker publish failed: %s", exc)


class KnownArea:
    """The ROS stall rule's progress measure: the known free area (m^2) of the latest map.

    Coverage needs the ground truth, which a real robot does not have; the free area its map
    knows grows as it explores. Computed once per map received."""

    def __init__(self, robot: Any) -> None:
        self.robot = robot
        self._count = -1
        self._value = 0.0

    def __call__(self) -> float:
        n = self.robot.map_count()
        if n != self._count:
            grid = self.robot.last_map()
            self._count = n
            self._value = float((grid.data == FREE).sum()) * grid.resolution ** 2 if grid is not None else 0.0
        return self._value


def run_explorer(args: argparse.Namespace) -> int:
    """``vlmexplore ros``: ``args`` as parsed by :mod:`vlmexplore.commands.ros` (its ``overrides``
    already hold the ``--vlm-*`` flags)."""
    from vlmexplore import __version__
    from vlmexplore.core.errors import UserError
    from vlmexplore.ros import RosSetupError, require_rospy
    from vlmexplore.ros.convert import parse_ros_args, resolve_params
    from vlmexplore.ros.robot import RosRobot, RosRobotParams, RosTimeout, Shutdown
    from vlmexplore.runner.episode import build_method, drive, make_run_config, new_run_dir
    from vlmexplore.runner.outdir import check_out_dir
    from vlmexplore.runner.stop import StopRule
    from vlmexplore.runner.writer import EpisodeWriter

    rospy = require_rospy()
    from std_msgs.msg import Bool
    from visualization_msgs.msg import MarkerArray

    try:
        ros_args = parse_ros_args(list(args.ros_args))
    except ValueError as exc:
        raise UserError(str(exc)) from None
    cfg = make_run_config(args.preset, args.config_file, list(args.overrides), args.max_distance)
    out = Path(args.out) if args.out else new_run_dir(f"ros-{args.selector}")
    check_out_dir(out, flag="--out", force=args.force, kind="episode")  # the rule explore follows

    rospy.init_node(args.node_name, argv=[sys.argv[0], *ros_args])
    robot_defaults = asdict(RosRobotParams(progress_window_s=cfg.nav.progress_window_s,
                                           progress_min_m=cfg.nav.progress_min_m,
                                           goal_timeout_s=cfg.nav.goal_timeout_s,
                                           max_yaw_rate=cfg.sim.max_yaw_rate_rps))
    flags = {k: getattr(args, k, None) for k in list(robot_defaults) + list(EXPLORER_DEFAULTS)}
    try:
        params = resolve_params({**robot_defaults, **EXPLORER_DEFAULTS}, flags,
                                lambda n, d: rospy.get_param("~" + n, d))
    except ValueError as exc:
        raise UserError(str(exc)) from None
    robot = RosRobot(RosRobotParams(**{k: params[k] for k in robot_defaults}))
    marker_pub = rospy.Publisher(params["marker_topic"], MarkerArray, queue_size=10, latch=True)

    def xy() -> tuple[float, float] | None:
        try:
            pz = robot.pose()
            return (pz.x, pz.y)
        except Exception:
            return None

    rec = RosRecorder(out_dir=out, publish=marker_pub.publish, frame_id=params["global_frame"],
                      stamp=rospy.get_rostime, loginfo=rospy.loginfo, robot_xy=xy)
    rules: list[StopRule] = []  # the stop rule, once the robot is connected

    def on_resume(msg: Any) -> None:
        if msg.data:
            if robot.paused.is_set():
                for rule in rules:
                    rule.restart_stall_clock()  # time held by the user is not a stall
            robot.paused.clear()
        else:
            if not robot.paused.is_set():
                rospy.loginfo("pause requested: holding before the next goal")
            robot.paused.set()

    if params["start_paused"]:
        robot.paused.set()
    rospy.Subscriber(params["resume_topic"], Bool, on_resume, queue_size=10)
    try:
        robot.connect()
    except RosSetupError as exc:
        rospy.logerr(str(exc))
        raise
    except Shutdown:
        return 130

    rng = np.random.default_rng(args.seed)
    out.mkdir(parents=True, exist_ok=True)
    method = build_method("frontier", args.selector, cfg, rng, out)
    start = robot.pose()
    writer = EpisodeWriter(out)
    writer.config({"node": rospy.get_name(), "selector": args.selector, "preset": args.preset, "seed": args.seed,
                   "params": params, "overrides": list(args.overrides), "config": cfg.to_dict()})
    rec.open()
    rule = StopRule(cfg.limits, robot, lambda: rec.decisions, progress=KnownArea(robot),
                    min_gain=KNOWN_AREA_MIN_GAIN_M2, interrupted=rospy.is_shutdown, wall_clock=time.monotonic)
    rules.append(rule)

    rospy.loginfo(f"exploring with {method.name} ({args.preset} preset); markers on "
                  f"{rospy.resolve_name(params['marker_topic'])}, pause/resume on "
                  f"{rospy.resolve_name(params['resume_topic'])}")
    termination, error = drive(method, robot, rec, rule, "frontier", interrupts=(Shutdown, KeyboardInterrupt),
                               known_errors=(RosTimeout,))
    if termination == ERROR:
        rospy.logerr(f"exploration stopped: {error}")
    if robot.goals_sent > 0 and robot.goals_rejected == robot.goals_sent and termination != INTERRUPTED:
        rospy.logerr(f"move_base rejected every goal ({robot.goals_rejected} of {robot.goals_sent}); the robot "
                     "never moved: check move_base and ~move_base_action")
        termination = REJECTED
    rospy.loginfo(f"exploration ended: {termination} after {rec.decisions} decisions, {robot.odometer():.1f} m")
    returned: bool | None = None
    if params["return_to_start"] and termination not in (INTERRUPTED, ERROR):
        rec.event({"event": "return_to_start", "to": [start.x, start.y], "t": robot.now()})
        rospy.loginfo(f"returning to the start ({start.x:.2f}, {start.y:.2f})")
        try:
            res = robot.navigate(start.x, start.y, start.yaw, monitor=rospy.is_shutdown)
            returned = res.success
            rec.event({"event": "nav", "decision": "return_to_start", "goal": [start.x, start.y],
                       "success": res.success, "reason": res.reason, "distance_m": res.distance_m,
                       "duration_s": res.duration_s, "t": robot.now()})
        except (Shutdown, RosTimeout) as exc:
            returned = False
            rospy.logwarn(f"return to start failed: {exc}")
    wall = rule.wall_elapsed()
    rec.close()
    robot.close()
    write_outputs(writer, robot, rec, start, termination, error, wall, returned, args, cfg, __version__)
    rospy.loginfo(f"wrote {out}")
    if termination == INTERRUPTED:
        return 130
    return 1 if termination in (STUCK, ERROR, REJECTED) else 0


def write_outputs(writer: Any, robot: Any, rec: RosRecorder, start: Any, termination: str, error: str | None,
                  wall: float, returned: bool | None, args: argparse.Namespace, cfg: Any, version: str) -> None:
    """trajectory.csv, map.png (when a map arrived) and result.json of a ROS episode."""
    rows = robot.trajectory_rows()
    writer.trajectory(rows)
    grid = robot.last_map()
    last = rows[-1] if rows else (0.0, start.x, start.y, start.yaw)
    if grid is not None:
        writer.map_png(grid, Pose(last[1], last[2], last[3]), rows, rec)
    result = {
        "world": "ros", "method": "frontier", "selector": args.selector, "preset": args.preset, "seed": args.seed,
        "start": [start.x, start.y, start.yaw], "coverage": None, "distance_m": robot.odometer(),
        "termination": termination, "decisions": rec.decisions, "sim_time_s": last[0], "wall_time_s": wall,
        "ros_time_s": last[0], "final_pose": [last[1], last[2], last[3]], "returned_to_start": returned,
        "goals_sent": robot.goals_sent, "goals_rejected": robot.goals_rejected, "markers_published": rec.published,
        "scan_points": [list(p) for p in rec.scan_points], "known_free_m2": (
            float((grid.data == FREE).sum()) * grid.resolution ** 2 if grid is not None else None),
        "vlm_calls": rec.vlm.calls, "vlm_wait_s": rec.vlm.wait_s, "vlm_fallbacks": rec.vlm.fallbacks,
        **rec.extra, "status": "ok" if termination != ERROR else "failed", "error": error,
        "config": cfg.to_dict(), "version": version,
    }
    writer.result(result)
