"""The stop rule (limits and stall, on robot time at every call), the terminations table, and
the progress display."""

from __future__ import annotations

import io
from pathlib import Path

import pytest

from vlmexplore.commands.main import main
from vlmexplore.core.config import LimitsConfig
from vlmexplore.methods.base import TERMINATIONS as BASE_TERMINATIONS
from vlmexplore.runner.progress import Display, LogProgress, auto_progress
from vlmexplore.runner.stop import StopRule
from vlmexplore.runner.terminations import MEANINGS, TERMINATIONS, method_termination


class Clockwork:
    """A robot whose clock, odometer and coverage the test sets."""

    def __init__(self) -> None:
        self.t = 0.0
        self.odo = 0.0
        self.cov = 0.1

    def now(self) -> float:
        return self.t

    def odometer(self) -> float:
        return self.odo

    def coverage(self) -> float:
        return self.cov


def rule(robot: Clockwork, decisions: list[int] | None = None, wall: list[float] | None = None,
         **limits: float) -> StopRule:
    n = decisions if decisions is not None else [0]
    w = wall if wall is not None else [0.0]
    return StopRule(LimitsConfig(**limits), robot, lambda: n[0], progress=robot.coverage,  # type: ignore[arg-type]
                    wall_clock=lambda: w[0])


def test_stall_fires_on_robot_time_at_the_first_call_past_the_limit() -> None:
    robot = Clockwork()
    stop = rule(robot, stall_s=30.0)
    robot.t = 30.0
    assert stop() is None  # exactly stall_s without growth: not yet
    robot.t, robot.cov = 30.5, 0.1005  # grew, but by less than 0.1 %: no new best
    assert stop() == "stuck"


def test_growth_restarts_the_stall_clock_and_a_pause_does_too() -> None:
    robot = Clockwork()
    stop = rule(robot, stall_s=30.0)
    robot.t, robot.cov = 25.0, 0.2
    assert stop() is None
    robot.t = 54.0
    assert stop() is None  # 29 s since coverage last grew
    robot.t = 200.0  # the user held the robot (ROS pause) for a long time ...
    stop.restart_stall_clock()  # ... which is not a stall
    robot.t = 229.0
    assert stop() is None
    robot.t = 231.0
    assert stop() == "stuck"


def test_stall_zero_is_off() -> None:
    robot = Clockwork()
    stop = rule(robot, stall_s=0.0)
    robot.t = 1e4
    assert stop() is None


def test_limits_in_order() -> None:
    robot, n, wall = Clockwork(), [0], [0.0]
    stop = rule(robot, n, wall, stall_s=0.0, max_distance_m=10.0, max_sim_time_s=100.0, max_wall_time_s=60.0,
                max_decisions=5)
    assert stop() is None
    n[0] = 5
    assert stop() == "max_decisions"
    wall[0] = 60.0
    assert stop() == "max_time"
    wall[0], robot.t = 0.0, 100.0
    assert stop() == "max_time"
    robot.odo = 10.0
    assert stop() == "max_distance"


def test_an_interrupt_comes_first() -> None:
    robot = Clockwork()
    robot.odo = 1e6
    stop = StopRule(LimitsConfig(), robot, lambda: 0, interrupted=lambda: True)
    assert stop() == "interrupted"


def test_every_termination_has_a_meaning_and_the_methods_share_the_list() -> None:
    assert BASE_TERMINATIONS == TERMINATIONS == tuple(MEANINGS)
    assert {"complete", "no_frontiers", "stuck", "vlm_error", "rejected", "interrupted", "error"} <= set(TERMINATIONS)
    assert all(MEANINGS[t] for t in TERMINATIONS)
    assert method_termination("complete", "frontier") == "complete"
    assert method_termination("complete", "explore_lite") == "no_frontiers"
    assert method_termination("stuck", "tour") == "stuck"


def test_every_termination_is_documented() -> None:
    doc = (Path(__file__).resolve().parents[1] / "docs" / "evaluation.md").read_text(encoding="utf-8")
    section = doc.split("## Terminations", 1)[1].split("\n## ", 1)[0]
    for t in TERMINATIONS:
        assert f"`{t}`" in section, t


def test_progress_lines_when_not_a_terminal() -> None:
    out = io.StringIO()
    sink = auto_progress(out)
    assert isinstance(sink, LogProgress)
    robot = Clockwork()
    robot.t, robot.odo, robot.cov = 410.0, 63.0, 0.412
    display = Display(sink, robot)
    display.tick()
    display.tick()  # within the throttle: nothing more
    assert out.getvalue() == "progress: coverage 41.2%, 63.0 m, 410 s simulated\n"


def test_explore_logs_progress_lines_to_a_non_terminal(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["explore", "--world", "tb3_sandbox", "--out", str(tmp_path / "ep")]) == 0
    err = capsys.readouterr().err
    assert "progress: coverage" in err and "\r" not in err  # lines, not a bar
    capsys.readouterr()
    assert main(["explore", "--world", "tb3_sandbox", "--out", str(tmp_path / "q"), "--quiet"]) == 0
    assert "progress:" not in capsys.readouterr().err


def test_stuck_with_nothing_left_to_see_is_explored_and_only_in_simulation() -> None:
    from vlmexplore.runner.terminations import EXPLORED, FINISHED, judged_termination

    assert judged_termination("stuck", 0.999, 0.995) == EXPLORED
    assert judged_termination("stuck", 0.99, 0.995) == "stuck"  # space left: a failure
    assert judged_termination("stuck", 1.0, 0.0) == "stuck"  # off
    assert judged_termination("no_frontiers", 1.0, 0.995) == "no_frontiers"  # only stuck is judged
    assert EXPLORED in FINISHED and "stuck" not in FINISHED


def test_an_nbv_episode_that_idles_at_full_coverage_ends_explored(tmp_path: Path) -> None:
    # with its own stop rules off, nbv idles on this office once it has seen it all, until the
    # stall rule ends the episode: `explored`, and `stuck` with the judgement off
    from vlmexplore.runner.episode import EpisodeSpec, run_episode

    off = ["nbv.no_progress_timeout_s=0", "nbv.no_growth_stop_s=0", "limits.stall_s=200"]
    res = run_episode(EpisodeSpec(world="generated:office:3:12x10", method="nbv", overrides=off), tmp_path / "a")
    assert res["coverage"] >= 0.995 and res["termination"] == "explored"
    strict = run_episode(EpisodeSpec(world="generated:office:3:12x10", method="nbv",
                                     overrides=[*off, "limits.explored_coverage=0"]), tmp_path / "b")
    assert strict["termination"] == "stuck" and strict["coverage"] == res["coverage"]
