"""What the explorer shows in RViz: frontiers and their numbers, the chosen goal, the decision
points and the blacklist, as one ``visualization_msgs/MarkerArray`` per update.

``build_specs`` is ROS-free (plain dataclasses, tested without ROS, reusable by a ROS 2 port);
``to_marker_array`` turns them into ROS 1 or ROS 2 messages (imports visualization_msgs lazily);
``summary`` is what the explorer writes to ``markers.jsonl`` for each array it published, and
``summary_from_msg`` reads the same summary back from a received message (for checkers).

Namespaces (``ns``): ``frontiers`` (POINTS, one marker per frontier, its contour points),
``frontier_labels`` (TEXT_VIEW_FACING, the number at each frontier's goal point), ``goal``
(SPHERE at the chosen goal), ``decision_points`` (SPHERE_LIST), ``blacklist`` (CUBE_LIST),
``caption`` (TEXT_VIEW_FACING "decision N: chose i (reason)" above the robot). The first marker of
each array is a DELETEALL, so labels of earlier decisions disappear.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from vlmexplore.core.ports import Frontier

# visualization_msgs/Marker types and actions
ARROW, CUBE, SPHERE, CYLINDER, LINE_STRIP, LINE_LIST, CUBE_LIST, SPHERE_LIST, POINTS, TEXT_VIEW_FACING = range(10)
ADD, DELETE, DELETEALL = 0, 2, 3

YELLOW = (1.0, 0.86, 0.0, 1.0)
MAGENTA = (1.0, 0.0, 1.0, 1.0)
CYAN = (0.0, 0.9, 0.9, 0.9)
DARK_RED = (0.6, 0.0, 0.0, 0.9)
WHITE = (1.0, 1.0, 1.0, 1.0)


@dataclass
class MarkerSpec:
    ns: str
    id: int
    type: int
    action: int = ADD
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    points: list[tuple[float, float, float]] = field(default_factory=list)
    scale: tuple[float, float, float] = (0.1, 0.1, 0.1)
    color: tuple[float, float, float, float] = WHITE
    text: str = ""


def build_specs(frontiers: Sequence[Frontier], goal: tuple[float, float] | None,
                decision_points: Sequence[tuple[float, float]], blacklist: Sequence[tuple[float, float]],
                caption: str = "", robot_xy: tuple[float, float] | None = None,
                max_points_per_frontier: int = 400) -> list[MarkerSpec]:
    specs = [MarkerSpec(ns="", id=0, type=ARROW, action=DELETEALL)]
    for f in frontiers:
        pts = [(float(x), float(y), 0.02) for x, y in f.points]
        if len(pts) > max_points_per_frontier:
            step = (len(pts) + max_points_per_frontier - 1) // max_points_per_frontier
            pts = pts[::step]
        specs.append(MarkerSpec(ns="frontiers", id=f.index, type=POINTS, points=pts, scale=(0.05, 0.05, 0.05),
                                color=YELLOW))
        specs.append(MarkerSpec(ns="frontier_labels", id=f.index, type=TEXT_VIEW_FACING,
                                position=(float(f.goal[0]), float(f.goal[1]), 0.3), scale=(0.0, 0.0, 0.4),
                                color=MAGENTA, text=str(f.index)))
    if goal is not None:
        specs.append(MarkerSpec(ns="goal", id=0, type=SPHERE, position=(float(goal[0]), float(goal[1]), 0.1),
                                scale=(0.25, 0.25, 0.25), color=MAGENTA))
    if decision_points:
        specs.append(MarkerSpec(ns="decision_points", id=0, type=SPHERE_LIST, scale=(0.2, 0.2, 0.2), color=CYAN,
                                points=[(float(x), float(y), 0.05) for x, y in decision_points]))
    if blacklist:
        specs.append(MarkerSpec(ns="blacklist", id=0, type=CUBE_LIST, scale=(0.12, 0.12, 0.12), color=DARK_RED,
                                points=[(float(x), float(y), 0.05) for x, y in blacklist]))
    if caption:
        rx, ry = robot_xy if robot_xy is not None else (0.0, 0.0)
        specs.append(MarkerSpec(ns="caption", id=0, type=TEXT_VIEW_FACING, position=(float(rx), float(ry), 0.8),
                                scale=(0.0, 0.0, 0.3), color=WHITE, text=caption))
    return specs


def _r(v: float) -> float:
    return round(float(v), 3)


def summary(specs: Sequence[MarkerSpec]) -> dict[str, Any]:
    """The content of a marker array in a comparable form (rounded to the millimetre)."""
    out: dict[str, Any] = {"labels": [], "goal": None, "decision_points": [], "blacklist": [], "caption": "",
                           "frontier_points": {}}
    for s in specs:
        if s.action != ADD:
            continue
        if s.ns == "frontier_labels":
            out["labels"].append({"text": s.text, "xy": [_r(s.position[0]), _r(s.position[1])]})
        elif s.ns == "frontiers":
            out["frontier_points"][str(s.id)] = len(s.points)
        elif s.ns == "goal":
            out["goal"] = [_r(s.position[0]), _r(s.position[1])]
        elif s.ns == "decision_points":
            out["decision_points"] = [[_r(p[0]), _r(p[1])] for p in s.points]
        elif s.ns == "blacklist":
            out["blacklist"] = [[_r(p[0]), _r(p[1])] for p in s.points]
        elif s.ns == "caption":
            out["caption"] = s.text
    out["labels"].sort(key=lambda d: d["text"])
    return out


def to_marker_array(specs: Sequence[MarkerSpec], frame_id: str, stamp: Any) -> Any:
    """``visualization_msgs/MarkerArray`` from the specs (ROS 1 or ROS 2: the same fields; ``stamp``
    is the client library's time message)."""
    from geometry_msgs.msg import Point
    from std_msgs.msg import ColorRGBA
    from visualization_msgs.msg import Marker, MarkerArray

    arr = MarkerArray()
    for s in specs:
        m = Marker()
        m.header.frame_id = frame_id
        m.header.stamp = stamp
        m.ns = s.ns
        m.id = s.id
        m.type = s.type
        m.action = s.action
        m.pose.position.x, m.pose.position.y, m.pose.position.z = s.position
        m.pose.orientation.w = 1.0
        m.scale.x, m.scale.y, m.scale.z = s.scale
        m.color = ColorRGBA(r=s.color[0], g=s.color[1], b=s.color[2], a=s.color[3])
        m.text = s.text
        m.points = [Point(x=x, y=y, z=z) for x, y, z in s.points]
        m.frame_locked = False
        arr.markers.append(m)
    return arr


def specs_from_msg(arr: Any) -> list[MarkerSpec]:
    """The inverse of ``to_marker_array`` (for checkers that subscribe to the topic)."""
    out = []
    for m in arr.markers:
        out.append(MarkerSpec(ns=m.ns, id=m.id, type=m.type, action=m.action,
                              position=(m.pose.position.x, m.pose.position.y, m.pose.position.z),
                              points=[(p.x, p.y, p.z) for p in m.points], scale=(m.scale.x, m.scale.y, m.scale.z),
                              color=(m.color.r, m.color.g, m.color.b, m.color.a), text=m.text))
    return out
