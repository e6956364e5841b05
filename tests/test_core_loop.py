"""The paper's exploration loop (Section III) against a scripted robot and a scripted selector.

Each frontier here is a small unknown pocket (see ``fakes.robot.pocket``); with
``frontier.snap_goal=False`` its goal is the pocket's centre, so the tests know every goal exactly.
The radius of the frontier filter and of the decision-point check is 1.0 m, and every loop
parameter a test depends on is set in ``SETTINGS`` rather than taken from a preset.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from fakes.robot import ScriptedRobot, fill, pocket, walled_grid
from vlmexplore.core.config import Config, make_config
from vlmexplore.core.grid import FREE, OCCUPIED, OccupancyGrid
from vlmexplore.core.ports import Choice, DecisionContext, DecisionRecord, NavReason, NavResult, Pose
from vlmexplore.methods.frontier_loop import FrontierLoop
from vlmexplore.runner.record import EpisodeRecorder

Point = tuple[float, float]
RADIUS = 1.0

SETTINGS: dict[str, Any] = {
    "frontier.min_contour_points": 8,  # a pocket's ring has 16 contour points
    "frontier.max_distance_m": RADIUS,
    "frontier.max_frontiers": 5,
    "frontier.snap_goal": False,  # goal = the pocket's centre
    "frontier.distance_to": "goal",
    "frontier.drop_zero_area": False,
    "frontier.min_new_area_m2": 0.0,  # every frontier counts, however little unknown it shows
    "frontier.new_area_range_m": 5.0,
    "frontier.max_path_m": 0.0,  # the radius alone decides
    "loop.scan_turns": 9,
    "loop.scan_step_deg": 40.0,
    "loop.scan_on_goal": True,
    "loop.rescan_min_move_m": 0.25,
    "loop.blacklist_mode": "radius",
    "loop.blacklist_radius_m": 0.3,
    "loop.backtrack_check_radius_m": RADIUS,
    "loop.dp_merge_radius_m": 0.3,
    "loop.final_sweep": False,
    "loop.final_sweep_radius_m": 60.0,
    "loop.face_frontier_yaw": False,
    "loop.max_consecutive_failures": 25,
    "loop.backtrack_to": "decision_point",
    "loop.backtrack_order": "euclidean",
    "loop.backtrack_pop_picked": False,  # a decision point stays listed until found dead
    "loop.backtrack_via_graph": False,
    "loop.sweep_candidates": 1,  # the final sweep drives to its nearest frontier
    "loop.sweep_min_area_per_m": 0.0,
    "loop.sweep_worth_share": 0.0,
    "loop.stop_when_worthless": False,
    "limits.max_iterations": 500,
    "limits.max_decisions": 500,
    # the planner behind the final sweep's path lengths
    "sim.robot_radius_m": 0.18,
    "nav.inflation_m": 0.05,
    "nav.allow_unknown": True,
    "nav.goal_snap_m": 0.5,
    "nav.cost_near_wall": 2.0,
}

# A layout on the 6 x 6 m map (every point on a cell centre). From S the robot sees A and B
# (0.8 m each); from A it sees C and D; C and B see nothing within 1 m; D sees nothing.
S: Point = (1.05, 2.05)
A: Point = (1.85, 2.05)
B: Point = (1.05, 2.85)
C: Point = (2.65, 2.05)
D: Point = (1.85, 1.25)
E: Point = (0.35, 2.05)  # 0.7 m west of S
G: Point = (1.05, 1.25)  # 0.8 m south of S
F: Point = (4.65, 4.65)  # far from everything


def config(**changes: Any) -> Config:
    """SETTINGS, then ``changes`` (keys with ``__`` for the dot: ``loop__final_sweep=True``)."""
    cfg = Config()
    values = dict(SETTINGS)
    values.update({k.replace("__", "."): v for k, v in changes.items()})
    for key, value in values.items():
        section, name = key.split(".")
        obj = getattr(cfg, section)
        assert hasattr(obj, name), f"config has no {key}"
        setattr(obj, name, value)
    return cfg


def near(p: Any, q: Any, tol: float = 1e-6) -> bool:
    return math.hypot(p[0] - q[0], p[1] - q[1]) <= tol


def pt(p: Any) -> Point:
    """A point as the tests write it (cell-centre maths leaves a last-digit difference)."""
    return (round(float(p[0]), 6), round(float(p[1]), 6))


def pts(ps: Any) -> list[Point]:
    return [pt(p) for p in ps]


@dataclass
class ScriptedSelector:
    """Replies in order: an int is the index returned, a point picks the frontier whose goal is nearest it."""

    replies: list[int | Point] = field(default_factory=list)
    name: str = "scripted"
    asked: list[DecisionContext] = field(default_factory=list)
    outcomes: list[DecisionRecord] = field(default_factory=list)

    def choose(self, ctx: DecisionContext) -> Choice:
        self.asked.append(ctx)
        reply = self.replies[len(self.asked) - 1] if len(self.asked) <= len(self.replies) else 0
        if isinstance(reply, int):
            return Choice(index=reply, reason="scripted")
        goals = [f.goal for f in ctx.frontiers]
        best = min(range(len(goals)), key=lambda i: math.hypot(goals[i][0] - reply[0], goals[i][1] - reply[1]))
        return Choice(index=best, reason="scripted")

    def outcome(self, record: DecisionRecord) -> None:
        self.outcomes.append(record)

    def close(self) -> None:
        pass

    def offered(self) -> list[list[Point]]:
        """The goals shown at each call."""
        return [pts(f.goal for f in ctx.frontiers) for ctx in self.asked]


@dataclass
class Run:
    end: str
    loop: FrontierLoop
    robot: ScriptedRobot
    selector: ScriptedSelector
    lines: list[dict[str, Any]]

    @property
    def decisions(self) -> list[dict[str, Any]]:
        return [x for x in self.lines if "decision" in x and "kind" in x]

    def events(self, name: str) -> list[dict[str, Any]]:
        return [x for x in self.lines if x.get("event") == name]

    def went_to(self) -> list[Point]:
        return pts(self.robot.navigations())

    def points(self, event: str, key: str = "point") -> list[Point]:
        return [pt(e[key]) for e in self.events(event)]

    def blacklisted(self, p: Point) -> bool:
        return any(near(p, q) for q in self.loop.blacklist.points)

    def goals_by_kind(self) -> dict[str, int]:
        return self.loop.goals


def run_loop(tmp_path: Path, robot: ScriptedRobot, cfg: Config | None = None,
             selector: ScriptedSelector | None = None, stop: Callable[[], str | None] | None = None,
             seed_dps: tuple[Point, ...] = ()) -> Run:
    cfg = cfg or config()
    selector = selector or ScriptedSelector()
    loop = FrontierLoop(cfg, selector, np.random.default_rng(0))
    for dp in seed_dps:
        loop.dps.push(dp)
    rec = EpisodeRecorder(out_dir=tmp_path / "episode")
    rec.open()
    try:
        end = loop.run(robot, rec, stop or (lambda: None))
    finally:
        rec.close()
    text = (tmp_path / "episode" / "decisions.jsonl").read_text()
    lines = [json.loads(line) for line in text.splitlines()]
    return Run(end, loop, robot, selector, lines)


def world(*pockets: Point, reveal: bool = True, start: Point = S) -> ScriptedRobot:
    """The 6 x 6 m map with a pocket at each point; reaching a pocket reveals it when ``reveal``."""
    grid = walled_grid(6.0, 6.0, 0.1)
    robot = ScriptedRobot(grid, start=Pose(start[0], start[1], 0.0))
    for p in pockets:
        box = pocket(grid, *p)
        if reveal:
            robot.reveal_on_reach(p, box)
    return robot


# ---------------------------------------------------------------------------------- decision points
def test_two_frontiers_make_a_decision_point_and_only_then_the_selector_is_asked(tmp_path: Path) -> None:
    robot = world(A, B)
    r = run_loop(tmp_path, robot, selector=ScriptedSelector([A]))
    assert r.end == "complete"
    assert len(r.selector.asked) == 1
    (ctx,) = r.selector.asked
    assert sorted(pts(f.goal for f in ctx.frontiers)) == sorted([A, B])
    assert [f.index for f in ctx.frontiers] == [0, 1]
    assert pts(ctx.decision_points) == [S]  # pushed before the selector is asked
    assert r.loop.decision_points_seen == 1
    assert [d["kind"] for d in r.decisions] == ["decision_point", "single"]
    assert r.decisions[0]["selector"] == "scripted" and r.decisions[1]["selector"] == "none"
    assert r.went_to() == [A, S, B]  # nothing within 1 m of A: back to S, where B is the only one
    # the decision point dies once its frontiers are gone, and the episode ends
    assert r.points("dp_removed") == [S]
    assert len(r.loop.dps) == 0


def test_three_frontiers_are_offered_nearest_first(tmp_path: Path) -> None:
    east = (1.95, 2.05)  # 0.9 m east of S
    robot = world(east, B, E)
    r = run_loop(tmp_path, robot, selector=ScriptedSelector([E]))
    offered = r.selector.offered()[0]
    assert offered == [E, B, east]  # 0.7, 0.8, 0.9 m
    assert r.went_to()[0] == E


def test_one_frontier_is_driven_to_without_the_selector_and_no_decision_point(tmp_path: Path) -> None:
    robot = world(A)
    r = run_loop(tmp_path, robot)
    assert r.end == "complete"
    assert r.selector.asked == []
    assert r.went_to() == [A]
    assert r.loop.decision_points_seen == 0 and r.events("dp_removed") == []
    (d,) = r.decisions
    assert (d["kind"], d["selector"], d["choice"], d["reason"]) == ("single", "none", 0, "only_frontier")


def test_no_frontier_near_and_no_decision_point_ends_at_once_saying_frontiers_are_left(tmp_path: Path) -> None:
    robot = world(F)  # only a far frontier, beyond the 1 m filter
    r = run_loop(tmp_path, robot, cfg=config(loop__final_sweep=False))
    assert r.end == "frontiers_left" and r.loop.frontiers_left(robot.occupancy(), robot.pose()) == 1
    assert r.selector.asked == [] and r.went_to() == [] and r.decisions == []
    assert r.loop.decision_points_seen == 0


def test_a_scan_is_nine_40_degree_turns_at_the_start_and_after_each_move(tmp_path: Path) -> None:
    robot = world(A)
    run_loop(tmp_path, robot)
    turns = [c[1][0] for c in robot.calls if c[0] == "rotate"]
    assert len(turns) == 18  # at S, then at A
    assert turns == pytest.approx([math.radians(40.0)] * 18)
    kinds = [c[0] for c in robot.calls]
    assert kinds.index("navigate") == 9


def test_a_failed_navigation_does_not_rescan_where_the_robot_stands(tmp_path: Path) -> None:
    robot = world(A, B)
    robot.fail_at(A, "no_path")
    run_loop(tmp_path, robot, selector=ScriptedSelector([A]))
    kinds = [c[0] for c in robot.calls]
    first, second = [i for i, k in enumerate(kinds) if k == "navigate"][:2]
    assert "rotate" not in kinds[first:second]


# ---------------------------------------------------------------------------------- backtracking
def test_backtracking_goes_to_the_nearest_live_decision_point_pushed_by_the_loop(tmp_path: Path) -> None:
    # S sees A and B; A sees C and D; C is a dead end. From C the decision point A (0.8 m) is
    # nearer than S (1.6 m) and still has D; after D, A is dead and S still has B.
    robot = world(A, B, C, D)
    r = run_loop(tmp_path, robot, selector=ScriptedSelector([A, C]))
    assert r.end == "complete"
    assert r.went_to() == [A, C, A, D, S, B]
    assert r.points("backtrack", "to") == [A, S]
    assert r.points("dp_removed") == [A, S]
    assert [pts(ctx.decision_points) for ctx in r.selector.asked] == [[S], [S, A]]
    assert [d["kind"] for d in r.decisions] == ["decision_point", "decision_point", "single", "single"]


def test_backtracking_sorts_by_euclidean_distance_and_skips_dead_decision_points(tmp_path: Path) -> None:
    # The robot stands at R with nothing within 1 m. Decision points: DEAD (1.0 m, nothing near
    # it), D1 (1.5 m, a pocket near it, but behind a wall: about 3.7 m by path), D2 (2.0 m, open).
    R, DEAD, D1, D2 = (3.05, 3.05), (4.05, 3.05), (3.05, 1.55), (1.05, 3.05)
    P1, P2 = (3.05, 0.85), (1.05, 3.75)
    robot = world(P1, P2, start=R)
    fill(robot.grid, (1.65, 2.25, 5.95, 2.35), OCCUPIED)  # the wall between R and D1
    r = run_loop(tmp_path, robot, seed_dps=(D2, DEAD, D1))
    assert r.end == "complete"
    assert r.went_to() == [D1, P1, D2, P2]
    assert DEAD not in r.went_to()
    assert r.points("dp_removed") == [DEAD, D1, D2]
    assert r.selector.asked == []


def test_an_unreachable_decision_point_is_dropped(tmp_path: Path) -> None:
    R, D1, D2 = (3.05, 3.05), (3.05, 1.55), (1.05, 3.05)
    P1, P2 = (3.05, 0.85), (1.05, 3.75)
    robot = world(P1, P2, start=R)
    robot.fail_at(D1, "no_path")
    r = run_loop(tmp_path, robot, seed_dps=(D1, D2))
    assert r.went_to() == [D1, D2, P2]
    removed = r.events("dp_removed")
    assert (pt(removed[0]["point"]), removed[0]["reason"]) == (D1, "no_path")
    assert r.end == "frontiers_left"  # P1, by the unreachable decision point


def test_standing_on_a_decision_point_with_nothing_left_removes_it(tmp_path: Path) -> None:
    robot = world(A, B, reveal=False)
    robot.fail_all = "no_path"
    r = run_loop(tmp_path, robot, selector=ScriptedSelector([A]))
    assert r.went_to() == [A, B]  # both fail: blacklisted, the robot never left S
    assert r.points("dp_removed") == [S]
    assert r.events("backtrack") == [] and r.end == "complete"


@pytest.mark.parametrize(("check_radius", "visited"), [(0.5, False), (1.0, True)])
def test_a_decision_point_is_alive_while_a_frontier_lies_within_the_check_radius(
        tmp_path: Path, check_radius: float, visited: bool) -> None:
    R, D1, P1 = (3.05, 3.05), (3.05, 1.55), (3.05, 0.75)  # the pocket is 0.8 m from D1
    robot = world(P1, start=R)
    r = run_loop(tmp_path, robot, cfg=config(loop__backtrack_check_radius_m=check_radius), seed_dps=(D1,))
    assert r.went_to() == ([D1, P1] if visited else [])
    assert r.points("dp_removed") == [D1] and r.end == ("complete" if visited else "frontiers_left")


def test_a_decision_point_the_robot_stands_on_is_removed_even_if_alive(tmp_path: Path) -> None:
    # The check radius (1.5 m) reaches a pocket the 1 m filter does not: going "back" to the
    # decision point the robot stands on would change nothing, so it is removed.
    robot = world((2.35, 2.05))  # 1.3 m east of S
    r = run_loop(tmp_path, robot, cfg=config(loop__backtrack_check_radius_m=1.5), seed_dps=(S,))
    assert r.points("dp_removed") == [S]
    assert r.went_to() == [] and r.events("backtrack") == [] and r.end == "frontiers_left"


# ---------------------------------------------------------------------------------- blacklist
def test_a_reached_frontier_is_blacklisted_and_never_offered_again(tmp_path: Path) -> None:
    robot = world(A, B, reveal=False)  # reaching A leaves its frontier on the map
    r = run_loop(tmp_path, robot, selector=ScriptedSelector([A]))
    assert r.end == "complete"
    assert r.blacklisted(A) and r.blacklisted(B)
    assert r.went_to() == [A, S, B]  # at A nothing is offered: back to S, where only B is left
    assert r.went_to().count(A) == 1
    later = r.decisions[1:]
    assert later and all(not near(c["goal"], A) for d in later for c in d["candidates"])
    nav = r.events("nav")
    assert (nav[0]["success"], nav[0]["reason"]) == (True, "reached")


@pytest.mark.parametrize("reason", ["no_path", "no_progress", "timeout", "blocked", "rejected"])
def test_a_failed_frontier_is_blacklisted_and_never_offered_again(tmp_path: Path, reason: NavReason) -> None:
    robot = world(A, B, reveal=False)
    robot.fail_at(A, reason)
    r = run_loop(tmp_path, robot, selector=ScriptedSelector([A]))
    assert r.blacklisted(A)
    assert r.went_to() == [A, B]
    assert [d["kind"] for d in r.decisions] == ["decision_point", "single"]
    assert [pt(c["goal"]) for c in r.decisions[1]["candidates"]] == [B]
    nav = r.events("nav")
    assert (nav[0]["success"], nav[0]["reason"]) == (False, reason)
    assert r.selector.outcomes[0].outcome == reason
    assert r.end == "complete"


def test_a_cancelled_goal_is_not_blacklisted(tmp_path: Path) -> None:
    robot = world(A, B)
    r = run_loop(tmp_path, robot, selector=ScriptedSelector([A]),
                 stop=lambda: "max_time" if robot.count("navigate") else None)
    assert r.end == "max_time"
    assert r.events("nav")[0]["reason"] == "cancelled"
    assert len(r.loop.blacklist) == 0


@pytest.mark.parametrize("reply", [-1, 3, 99])
def test_an_invalid_reply_blacklists_every_frontier_shown(tmp_path: Path, reply: int) -> None:
    robot = world(A, B, E, reveal=False)
    r = run_loop(tmp_path, robot, selector=ScriptedSelector([reply]))
    assert len(r.selector.asked) == 1 and len(r.selector.offered()[0]) == 3
    assert r.went_to() == []
    assert all(r.blacklisted(p) for p in (A, B, E))
    (ev,) = r.events("blacklist_all")
    assert sorted(pts(ev["goals"])) == sorted([A, B, E])
    assert r.decisions[0]["choice"] == reply
    assert r.end == "complete"  # nothing left near S: its decision point is removed


def test_blacklist_all_leaves_frontiers_not_shown(tmp_path: Path) -> None:
    robot = world(A, B, E)
    r = run_loop(tmp_path, robot, cfg=config(frontier__max_frontiers=2), selector=ScriptedSelector([-1]))
    shown = r.selector.offered()[0]  # E (0.7 m) and one of A and B (0.8 m)
    (rest,) = [p for p in (A, B, E) if p not in shown]
    assert pts(r.events("blacklist_all")[0]["goals"]) == shown
    assert r.went_to() == [rest]  # the one not shown is still offered, as the only frontier


# ---------------------------------------------------------------------------------- final sweep
def test_final_sweep_goes_to_a_far_frontier_when_no_decision_point_is_left(tmp_path: Path) -> None:
    robot = world(F)
    r = run_loop(tmp_path, robot, cfg=config(loop__final_sweep=True))
    assert r.end == "complete"
    assert r.went_to() == [F]
    (d,) = r.decisions
    assert (d["kind"], d["selector"], d["reason"]) == ("sweep", "sweep", "final_sweep")
    assert r.selector.asked == []
    assert len(r.events("final_sweep")) == 1
    assert r.blacklisted(F)


def test_final_sweep_takes_the_frontier_nearest_by_path(tmp_path: Path) -> None:
    # H is nearer in a straight line (3.0 m against 5.1 m) but behind a wall (about 8 m by path
    # against 6 m to F).
    H = (4.05, 1.05)
    robot = world(F, H, start=(1.05, 1.05))
    fill(robot.grid, (2.95, 0.05, 3.05, 4.5), OCCUPIED)  # a wall, open at the top
    r = run_loop(tmp_path, robot, cfg=config(loop__final_sweep=True))
    assert r.went_to()[0] == F
    assert r.went_to() == [F, H]
    assert r.end == "complete"


def test_without_the_final_sweep_an_empty_decision_point_list_ends_with_the_far_frontier_left(tmp_path: Path) -> None:
    robot = world(A, F)
    r = run_loop(tmp_path, robot, cfg=config(loop__final_sweep=False))
    assert r.end == "frontiers_left"
    assert r.went_to() == [A]  # F is left unexplored
    assert r.events("final_sweep") == []


def test_final_sweep_blacklists_unreachable_frontiers_and_ends(tmp_path: Path) -> None:
    robot = world(F)
    fill(robot.grid, (4.05, 4.05, 5.25, 5.25), OCCUPIED)  # a closed box around F ...
    fill(robot.grid, (4.25, 4.25, 5.05, 5.05), FREE)  # ... free inside ...
    pocket(robot.grid, *F)  # ... with the pocket in the middle
    r = run_loop(tmp_path, robot, cfg=config(loop__final_sweep=True, nav__goal_snap_m=0.0))
    assert r.end == "complete" and r.went_to() == []
    assert len(r.events("sweep_unreachable")) == 1 and r.blacklisted(F)


# ---------------------------------------------------------------------------------- endings
def test_consecutive_failures_end_stuck(tmp_path: Path) -> None:
    robot = world(A, B, E, G)
    robot.fail_all = "no_path"
    r = run_loop(tmp_path, robot, cfg=config(loop__max_consecutive_failures=3))
    assert r.end == "stuck"
    assert len(r.went_to()) == 3
    assert [len(g) for g in r.selector.offered()] == [4, 3, 2]
    # three decisions where the robot stands, one decision point
    assert [pts(ctx.decision_points) for ctx in r.selector.asked] == [[S]] * 3


def test_failures_below_the_limit_do_not_end_the_episode(tmp_path: Path) -> None:
    robot = world(A, B, E, G)
    robot.fail_all = "no_path"
    r = run_loop(tmp_path, robot, cfg=config(loop__max_consecutive_failures=5))
    assert len(r.went_to()) == 4  # three choices and the last single frontier, all failed
    assert r.end == "complete"


def test_a_success_resets_the_failure_count(tmp_path: Path) -> None:
    # B fails, A (the only one left at S) is reached, C fails: never two failures in a row.
    robot = world(A, B, C, D)
    robot.fail_at(B)
    robot.fail_at(C)
    r = run_loop(tmp_path, robot, cfg=config(loop__max_consecutive_failures=2), selector=ScriptedSelector([B, C]))
    assert [e["success"] for e in r.events("nav")][:3] == [False, True, False]
    assert r.went_to()[:4] == [B, A, C, D]
    assert r.end == "complete"


def test_failed_backtracks_count_toward_the_failure_limit(tmp_path: Path) -> None:
    # Three live decision points (a pocket 0.7 m from each), 1.3, 1.5 and 2.0 m away; none reachable.
    R, D1, D2, D3 = (3.05, 3.05), (3.05, 1.55), (1.05, 3.05), (4.35, 3.05)
    robot = world((3.05, 0.85), (1.05, 3.75), (5.05, 3.05), start=R)
    robot.fail_all = "no_path"
    r = run_loop(tmp_path, robot, cfg=config(loop__max_consecutive_failures=2), seed_dps=(D1, D2, D3))
    assert r.end == "stuck"
    assert r.went_to() == [D3, D1]


@pytest.mark.parametrize("reason", ["max_time", "max_distance", "interrupted"])
def test_the_stop_checks_reason_is_returned(tmp_path: Path, reason: str) -> None:
    robot = world(A, B, C, D)
    r = run_loop(tmp_path, robot, selector=ScriptedSelector([A, C]),
                 stop=lambda: reason if robot.odometer() > 1.0 else None)
    assert r.end == reason
    assert r.went_to() == [A, C]  # stopped after the second goal (1.6 m driven)


def test_a_stop_before_the_first_decision_returns_at_once(tmp_path: Path) -> None:
    robot = world(A, B)
    r = run_loop(tmp_path, robot, stop=lambda: "interrupted")
    assert r.end == "interrupted" and r.went_to() == [] and r.decisions == []


def test_max_iterations_ends_stuck(tmp_path: Path) -> None:
    r = run_loop(tmp_path, world(A, B, C, D), cfg=config(limits__max_iterations=1), selector=ScriptedSelector([A, C]))
    assert r.end == "stuck" and r.went_to() == [A]


def test_grid_helpers_place_one_frontier_per_pocket() -> None:
    from vlmexplore.core.frontiers import detect_frontiers

    grid: OccupancyGrid = walled_grid(6.0, 6.0, 0.1)
    box = pocket(grid, *A)
    assert [f.centroid for f in detect_frontiers(grid, 8, snap=False)] == [pytest.approx(A)]
    fill(grid, box, FREE)
    assert detect_frontiers(grid, 8) == []


# ---------------------------------------------------------------------------------- loop options
@pytest.mark.parametrize("pop", [False, True])
def test_backtrack_pop_picked_removes_a_decision_point_when_it_is_picked(tmp_path: Path, pop: bool) -> None:
    R, D1, P1 = (3.05, 3.05), (3.05, 1.55), (3.05, 0.85)
    robot = world(P1, start=R)
    r = run_loop(tmp_path, robot, cfg=config(loop__backtrack_pop_picked=pop), seed_dps=(D1,))
    assert r.went_to() == [D1, P1] and r.end == "complete"
    assert r.events("backtrack")[0]["decision_points"] == (0 if pop else 1)
    assert r.points("dp_removed") == ([] if pop else [D1])  # popped, or found dead later


def test_backtrack_order_path_goes_to_the_decision_point_nearest_by_path(tmp_path: Path) -> None:
    # As in the Euclidean test: D1 is 1.5 m away in a straight line but about 3.7 m by path; D2 is 2.0 m.
    R, DEAD, D1, D2 = (3.05, 3.05), (4.05, 3.05), (3.05, 1.55), (1.05, 3.05)
    P1, P2 = (3.05, 0.85), (1.05, 3.75)
    robot = world(P1, P2, start=R)
    fill(robot.grid, (1.65, 2.25, 5.95, 2.35), OCCUPIED)
    r = run_loop(tmp_path, robot, cfg=config(loop__backtrack_order="path"), seed_dps=(D2, DEAD, D1))
    assert r.went_to() == [D2, P2, D1, P1]
    assert r.end == "complete"


def test_sweep_candidates_hands_the_nearest_far_frontiers_to_the_selector(tmp_path: Path) -> None:
    H = (4.05, 1.05)  # 3.0 m from the start; F is 5.1 m
    robot = world(F, H, start=(1.05, 1.05))
    r = run_loop(tmp_path, robot, cfg=config(loop__final_sweep=True, loop__sweep_candidates=2),
                 selector=ScriptedSelector([1]))
    assert r.selector.offered() == [[H, F]]  # nearest by path first
    assert [d["kind"] for d in r.decisions] == ["sweep_decision", "sweep"]
    assert r.went_to() == [F, H]
    assert r.end == "complete"


@pytest.mark.parametrize(("min_area", "offered"), [(0.0, True), (0.5, False)])
def test_min_new_area_skips_a_frontier_that_can_reveal_almost_nothing(
        tmp_path: Path, min_area: float, offered: bool) -> None:
    robot = world(A)  # 9 unknown cells: 0.09 m2
    r = run_loop(tmp_path, robot, cfg=config(frontier__min_new_area_m2=min_area))
    assert r.went_to() == ([A] if offered else [])
    assert (r.loop.departures.skipped_small > 0) is not offered
    assert r.end == "complete"


# ---------------------------------------------------------------------------------- wasted metres
def test_max_path_m_leaves_a_frontier_behind_a_wall_to_the_final_sweep(tmp_path: Path) -> None:
    # A is 0.8 m from S in a straight line, but a wall between them, open at the top, makes the
    # path about 5 m long.
    def walled() -> ScriptedRobot:
        robot = world(A)
        fill(robot.grid, (1.45, 0.05, 1.55, 4.5), OCCUPIED)
        return robot

    r = run_loop(tmp_path / "radius", walled())
    assert [d["kind"] for d in r.decisions] == ["single"] and r.went_to() == [A]  # the radius alone
    r = run_loop(tmp_path / "path", walled(), cfg=config(frontier__max_path_m=2.0))
    assert r.went_to() == [] and r.end == "frontiers_left"  # not near by path; no sweep
    r = run_loop(tmp_path / "sweep", walled(), cfg=config(frontier__max_path_m=2.0, loop__final_sweep=True))
    assert [d["kind"] for d in r.decisions] == ["sweep"] and r.went_to() == [A]


def test_max_path_m_keeps_near_frontiers_and_gives_the_selector_their_path_lengths(tmp_path: Path) -> None:
    robot = world(A, B)
    r = run_loop(tmp_path, robot, cfg=config(frontier__max_path_m=2.0), selector=ScriptedSelector([B]))
    assert r.selector.offered()[0] == [A, B]
    d = r.selector.asked[0].path_distances()
    assert len(d) == 2 and all(0.7 < x < 1.0 for x in d)  # 0.8 m each, on the planner's 8-connected cells
    assert r.decisions[0]["path_distances"] == d


def test_a_decision_point_with_its_frontier_only_behind_a_wall_is_dead_under_max_path_m(tmp_path: Path) -> None:
    # D1's frontier P1 is 0.7 m away in a straight line, beyond a wall; the path is about 5 m.
    R, D1, P1 = (4.05, 4.05), (1.05, 1.05), (1.75, 1.05)
    robot = world(P1, start=R)
    fill(robot.grid, (1.35, 0.05, 1.45, 3.0), OCCUPIED)
    r = run_loop(tmp_path, robot, cfg=config(frontier__max_path_m=2.0), seed_dps=(D1,))
    assert r.went_to() == [] and r.points("dp_removed") == [D1]


def test_backtrack_to_sweep_drives_to_the_nearest_frontier_by_path_not_to_a_decision_point(tmp_path: Path) -> None:
    R, D1, P1 = (3.05, 3.05), (3.05, 1.55), (3.05, 0.85)
    robot = world(P1, start=R)
    r = run_loop(tmp_path, robot, cfg=config(loop__backtrack_to="sweep", loop__final_sweep=True), seed_dps=(D1,))
    assert r.went_to() == [P1] and r.end == "complete"
    assert r.events("backtrack") == [] and r.goals_by_kind()["sweep"] == 1


@dataclass
class SteppingRobot(ScriptedRobot):
    """Drives in ``step_m`` steps, asking the monitor after each, and reveals ``box`` once it has
    driven past ``reveal_after_m`` of a drive (what it sees on the way)."""

    step_m: float = 0.1
    reveal_after_m: float = math.inf
    box: tuple[float, float, float, float] | None = None

    def navigate(self, x: float, y: float, yaw: float | None = None, monitor: Any = None) -> Any:
        self.calls.append(("navigate", (x, y)))
        x0, y0 = self._pose.x, self._pose.y
        total = math.hypot(x - x0, y - y0)
        n = max(1, math.ceil(total / self.step_m))
        for i in range(1, n + 1):
            f = i / n
            self._pose = Pose(x0 + f * (x - x0), y0 + f * (y - y0), self._pose.yaw)
            self.driven_m += total / n
            self.clock_s += total / n / self.speed_mps
            if self.box is not None and f * total >= self.reveal_after_m:
                fill(self.grid, self.box, FREE)
                self.box = None
            if i < n and monitor is not None and monitor():
                return NavResult(False, "cancelled", distance_m=f * total)
        return NavResult(True, "reached", distance_m=total)


@pytest.mark.parametrize("stop_early", [False, True])
def test_stop_when_worthless_ends_a_drive_once_the_goal_was_seen_on_the_way(tmp_path: Path, stop_early: bool) -> None:
    goal = (4.05, 2.05)  # 3 m east of S, in one straight drive
    robot = SteppingRobot(walled_grid(6.0, 6.0, 0.1), start=Pose(*S, 0.0), reveal_after_m=1.0)
    robot.box = pocket(robot.grid, *goal, cells=3)  # 0.49 m2 of unknown, all seen after 1 m
    cfg = config(frontier__max_distance_m=4.0, frontier__min_new_area_m2=0.2, loop__stop_when_worthless=stop_early)
    r = run_loop(tmp_path, robot, cfg=cfg)
    (nav,) = r.events("nav")
    if stop_early:
        assert nav["success"] and nav["reason"] == "seen_on_the_way"
        assert 1.0 <= robot.driven_m <= 1.0 + 0.4 + 0.1 + 1e-9  # stopped at the next check
        assert not r.blacklisted(pt(nav["goal"]))  # worth nothing now, so skipped anyway
    else:
        assert nav["reason"] == "reached" and robot.driven_m > 2.5
    assert r.end == "complete"


@pytest.mark.parametrize(("share", "driven"), [(0.0, False), (0.01, True)])
def test_sweep_worth_share_drives_to_a_far_frontier_holding_a_fair_share_of_the_map(
        tmp_path: Path, share: float, driven: bool) -> None:
    robot = world()
    box = pocket(robot.grid, *F, cells=3)  # 0.49 m2 of unknown, about 1.4 % of the 34 m2 mapped
    robot.reveal_on_reach(F, box)
    cfg = config(loop__final_sweep=True, frontier__min_new_area_m2=0.2, loop__sweep_min_area_per_m=10.0,
                 loop__sweep_worth_share=share, loop__sweep_leftovers=False)
    r = run_loop(tmp_path, robot, cfg=cfg)
    assert bool(r.went_to()) is driven
    assert len(r.events("sweep_not_worth")) == (0 if driven else 1)


@pytest.mark.parametrize("leftovers", [False, True])
def test_sweep_leftovers_are_driven_to_last_instead_of_left_behind(tmp_path: Path, leftovers: bool) -> None:
    # a far pocket that no rule finds worth the drive: without leftovers the episode ends with it
    # unseen; with them the robot goes there once nothing else is left, and the episode then ends
    robot = world()
    box = pocket(robot.grid, *F, cells=3)
    robot.reveal_on_reach(F, box)
    cfg = config(loop__final_sweep=True, frontier__min_new_area_m2=0.2, loop__sweep_min_area_per_m=10.0,
                 loop__sweep_worth_share=0.0, loop__sweep_leftovers=leftovers)
    r = run_loop(tmp_path, robot, cfg=cfg)
    (not_worth,) = r.events("sweep_not_worth")
    assert not_worth["leftovers"] is leftovers
    assert r.went_to() == ([F] if leftovers else [])
    assert r.end == "complete"


# ---------------------------------------------------------------------------------- the paper preset
def paper_config() -> Config:
    """The ``paper`` preset itself, with only what the scripted map needs: a pocket's ring has 16
    contour points, and its contour is kept whatever its moment area."""
    return make_config("paper", overrides=["frontier.min_contour_points=8", "frontier.drop_zero_area=false"])


def test_paper_preset_backtracks_to_a_decision_point_with_a_frontier_within_3_m(tmp_path: Path) -> None:
    # From R nothing lies within the 3 m filter (P is 5.3 m away); the decision point D1 has P
    # 2.5 m away, within the paper's 3 m check: the robot goes back to D1, then to P.
    R, D1, P = (5.05, 5.05), (3.05, 3.05), (1.05, 1.55)
    r = run_loop(tmp_path, world(P, start=R), cfg=paper_config(), seed_dps=(D1,))
    assert r.went_to() == [D1, P]
    assert r.end == "complete"


def test_paper_preset_stops_with_a_far_frontier_left_and_says_so(tmp_path: Path) -> None:
    # No frontier within 3 m of the robot, no decision point, no final sweep (the paper's code):
    # the loop stops at once, and the termination says a frontier is left.
    R, P = (5.05, 5.05), (1.05, 1.55)
    r = run_loop(tmp_path, world(P, start=R), cfg=paper_config())
    assert r.went_to() == [] and r.end == "frontiers_left"


def test_paper_preset_blacklists_every_candidate_after_an_unreadable_reply(tmp_path: Path) -> None:
    robot = world(A, B, E, reveal=False)
    r = run_loop(tmp_path, robot, cfg=paper_config(), selector=ScriptedSelector([-1]))
    assert r.went_to() == [] and len(r.selector.asked) == 1
    assert len(r.loop.blacklist) == 3 and all(r.blacklisted(p) for p in (A, B, E))


@pytest.mark.parametrize("via_graph", [True, False])
def test_backtracking_over_the_graph_arrives_with_the_yaw_of_its_last_edge(tmp_path: Path, via_graph: bool) -> None:
    # S -> A (the selector's choice), nothing near A: back to S over the graph of scan positions,
    # whose last edge runs from A to S (west, yaw pi); then B, the only frontier left, from S.
    robot = world(A, B)
    r = run_loop(tmp_path, robot, cfg=config(loop__backtrack_via_graph=via_graph), selector=ScriptedSelector([A]))
    assert r.went_to() == [A, S, B]
    at_s = r.decisions[1]  # B from S, after the backtrack and a full scan
    assert pt(at_s["pose"][:2]) == S
    assert abs(math.cos(at_s["pose"][2]) - (-1.0 if via_graph else 1.0)) < 1e-6


def test_the_contexts_trajectory_is_the_driven_path_converted_piece_by_piece() -> None:
    loop = FrontierLoop(Config(), selector=None, rng=np.random.default_rng(0))  # type: ignore[arg-type]
    assert loop._trajectory_array().shape == (0, 2)
    rng = np.random.default_rng(1)
    given = []
    for n in (1, 5, 0, 40):
        loop.trajectory.extend((float(x), float(y)) for x, y in rng.normal(size=(n, 2)))
        got = loop._trajectory_array()
        assert np.array_equal(got, np.asarray(loop.trajectory, dtype=float).reshape(-1, 2))
        given.append(got)
    given[-1][:] = 0.0  # a selector that writes to its copy changes nothing kept
    fork = loop.fork(selector=None)  # type: ignore[arg-type]
    fork.trajectory.append((9.0, 9.0))
    assert np.array_equal(fork._trajectory_array(), np.asarray(fork.trajectory, dtype=float))
    assert np.array_equal(loop._trajectory_array(), np.asarray(loop.trajectory, dtype=float))
