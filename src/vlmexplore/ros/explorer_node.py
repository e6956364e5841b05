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

``termination`` is the loop's (``complete``, ``max_distance``, ``stuck``, ...), or ``rejected`` when
move_base rejected every goal sent, ``error`` when a wait ran out mid-run (for example move_base
rejecting ``~max_rejections`` goals in a row, or the clock stopping).
Exit status: 0 when exploration ended (``complete``, a limit), 1 for ``stuck``, ``rejected`` or
``error``, 2 for
a setup problem (no map, no TF, no move_base: one log line saying what to check), 130 on Ctrl-C.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import sys
import time
import traceback
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np

from vlmexplore.core.ports import Frontier
from vlmexplore.ros.markers import build_specs, summary, to_marker_array
from vlmexplore.runner.record import EpisodeRecorder
from vlmexplore.util.jsonsafe import jsonable

log = logging.getLogger(__name__)

EXPLORER_DEFAULTS: dict[str, Any] = {
    "marker_topic": "~markers",
    "resume_topic": "~resume",
    "return_to_start": False,
    "start_paused": False,
}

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


def _default_out(selector: str) -> Path:
    from vlmexplore.runner.episode import new_run_dir

    return new_run_dir(f"ros-{selector}")


def run_explorer(args: argparse.Namespace) -> int:
    from vlmexplore import __version__
    from vlmexplore.commands.explore import vlm_overrides
    from vlmexplore.core.config import make_config
    from vlmexplore.core.errors import UserError
    from vlmexplore.methods.frontier_loop import make_method
    from vlmexplore.ros import RosSetupError, require_rospy
    from vlmexplore.ros.convert import parse_ros_args, resolve_params
    from vlmexplore.ros.robot import RosRobot, RosRobotParams, RosTimeout, Shutdown

    rospy = require_rospy()
    from std_msgs.msg import Bool
    from visualization_msgs.msg import MarkerArray

    try:
        ros_args = parse_ros_args(list(args.ros_args))
    except ValueError as exc:
        raise UserError(str(exc)) from None
    cfg = make_config(args.preset, args.config_file, list(args.overrides) + vlm_overrides(args))
    if args.max_distance is not None:
        if not (args.max_distance > 0 and math.isfinite(args.max_distance)):
            raise UserError(f"--max-distance must be a positive number of metres, got {args.max_distance}")
        cfg.limits.max_distance_m = float(args.max_distance)
    out = Path(args.out) if args.out else _default_out(args.selector)
    if (out / "result.json").exists() and not args.force:
        raise UserError(f"{out} already holds an episode (result.json); choose another --out or pass --force")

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

    def on_resume(msg: Any) -> None:
        if msg.data:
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
    method = make_method(cfg, rng, out, selector=args.selector)
    start = robot.pose()
    run_config = {"node": rospy.get_name(), "selector": args.selector, "preset": args.preset, "seed": args.seed,
                  "params": params, "overrides": list(args.overrides), "config": cfg.to_dict()}
    import yaml

    (out / "config.yaml").write_text(yaml.safe_dump(jsonable(run_config), sort_keys=False))
    rec.open()
    lim = cfg.limits
    t_wall0 = time.monotonic()

    def stop() -> str | None:
        if rospy.is_shutdown():
            return "interrupted"
        if robot.odometer() >= lim.max_distance_m:
            return "max_distance"
        if robot.now() >= lim.max_sim_time_s or time.monotonic() - t_wall0 >= lim.max_wall_time_s:
            return "max_time"
        return None

    rospy.loginfo(f"exploring with {method.name} ({args.preset} preset); markers on "
                  f"{rospy.resolve_name(params['marker_topic'])}, pause/resume on "
                  f"{rospy.resolve_name(params['resume_topic'])}")
    error: str | None = None
    try:
        termination = method.run(robot, rec, stop)
    except (Shutdown, KeyboardInterrupt):
        termination = "interrupted"
    except RosTimeout as exc:
        termination, error = "error", str(exc)
        rospy.logerr(f"exploration stopped: {exc}")
    except Exception as exc:
        termination, error = "error", f"{type(exc).__name__}: {exc}"
        rospy.logerr(f"exploration failed: {error}\n{traceback.format_exc()}")
    if robot.goals_sent > 0 and robot.goals_rejected == robot.goals_sent and termination != "interrupted":
        rospy.logerr(f"move_base rejected every goal ({robot.goals_rejected} of {robot.goals_sent}); the robot "
                     "never moved: check move_base and ~move_base_action")
        termination = "rejected"
    rospy.loginfo(f"exploration ended: {termination} after {rec.decisions} decisions, {robot.odometer():.1f} m")
    returned: bool | None = None
    if params["return_to_start"] and termination not in ("interrupted", "error"):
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
    wall = time.monotonic() - t_wall0
    rec.close()
    robot.close()
    _write_outputs(out, robot, rec, start, termination, error, wall, returned, args, cfg, __version__)
    rospy.loginfo(f"wrote {out}")
    if termination == "interrupted":
        return 130
    return 1 if termination in ("stuck", "error", "rejected") else 0


def _write_outputs(out: Path, robot: Any, rec: RosRecorder, start: Any, termination: str, error: str | None,
                   wall: float, returned: bool | None, args: argparse.Namespace, cfg: Any, version: str) -> None:
    from vlmexplore.draw.annotate import annotate_map, encode_png

    rows = robot.trajectory_rows()
    lines = ["t,x,y,yaw"] + [f"{a:.4f},{b:.4f},{c:.4f},{d:.4f}" for a, b, c, d in rows]
    (out / "trajectory.csv").write_text("\n".join(lines) + "\n")
    grid = robot.last_map()
    last = rows[-1] if rows else (0.0, start.x, start.y, start.yaw)
    if grid is not None:
        from vlmexplore.core.ports import Pose

        xy = np.asarray([(r[1], r[2]) for r in rows], dtype=float).reshape(-1, 2)
        img = annotate_map(grid, Pose(last[1], last[2], last[3]), xy, rec.scan_points, rec.frontiers,
                           rec.decision_points, rec.blacklist, None, max_px=1024)
        (out / "map.png").write_bytes(encode_png(img))
    result = {
        "world": "ros", "method": "frontier", "selector": args.selector, "preset": args.preset, "seed": args.seed,
        "start": [start.x, start.y, start.yaw], "coverage": None, "distance_m": robot.odometer(),
        "termination": termination, "decisions": rec.decisions, "sim_time_s": last[0], "wall_time_s": wall,
        "ros_time_s": last[0], "final_pose": [last[1], last[2], last[3]], "returned_to_start": returned,
        "goals_sent": robot.goals_sent, "goals_rejected": robot.goals_rejected, "markers_published": rec.published,
        "scan_points": [list(p) for p in rec.scan_points], "known_free_m2": (
            float((grid.data == 0).sum()) * grid.resolution ** 2 if grid is not None else None),
        "vlm_calls": rec.vlm.calls, "vlm_wait_s": rec.vlm.wait_s, "vlm_fallbacks": rec.vlm.fallbacks,
        **rec.extra, "status": "ok" if termination != "error" else "failed", "error": error,
        "config": cfg.to_dict(), "version": version,
    }
    (out / "result.json").write_text(json.dumps(jsonable(result), indent=1))
