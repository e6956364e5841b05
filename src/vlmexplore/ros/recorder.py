"""The recorder of a live episode: it writes ``decisions.jsonl`` as in simulation and, after every
decision (and every navigation result, backtrack or blacklist change), builds the RViz markers
(:func:`vlmexplore.ros.markers.build_specs`), hands them to the node to publish, writes a summary
line to ``markers.jsonl`` and logs the decision. ROS-free: the ROS 1 and ROS 2 nodes pass a
``publish(specs)`` that turns the specs into their ``MarkerArray``.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import IO, Any

import numpy as np

from vlmexplore.core.ports import Frontier
from vlmexplore.ros.markers import build_specs, summary
from vlmexplore.runner.record import EpisodeRecorder
from vlmexplore.util.jsonsafe import jsonable

log = logging.getLogger(__name__)

REPUBLISH_EVENTS = ("nav", "backtrack", "blacklist_all", "dp_removed", "final_sweep", "sweep_unreachable",
                    "return_to_start")


@dataclass
class RosRecorder(EpisodeRecorder):
    """The episode recorder that also publishes markers and logs each decision."""

    publish: Any = None  # callable(list[MarkerSpec]) or None: the adapter turns specs into its message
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
                self.publish(specs)
            except Exception as exc:  # shutting down: publishers are closed
                log.debug("marker publish failed: %s", exc)


def robot_xy(robot: Any) -> Callable[[], tuple[float, float] | None]:
    """Where the caption marker goes: the robot's position, or None while the pose is unknown."""

    def xy() -> tuple[float, float] | None:
        try:
            pz = robot.pose()
            return (pz.x, pz.y)
        except Exception:
            return None

    return xy


def resume_handler(gate: Any, info: Callable[[str], None]) -> Callable[[Any], None]:
    """The resume topic's callback (``std_msgs/Bool``): False pauses before the next goal, True resumes."""

    def on_resume(msg: Any) -> None:
        if not msg.data and gate.set(False):
            info("pause requested: holding before the next goal")
        elif msg.data:
            gate.set(True)

    return on_resume
