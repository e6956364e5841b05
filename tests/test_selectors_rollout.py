"""The rollout reference: forks leave no trace, the same seed gives the same episode, the choice is
the cheapest continuation, and on average it does no worse than its base."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from vlmexplore.core.ports import Continuation
from vlmexplore.runner.episode import EpisodeSpec, run_episode
from vlmexplore.selectors.rollout import rollout_costs


def _cont(i: int, trace: list[tuple[float, float]], total: float | None = None) -> Continuation:
    return Continuation(choice=i, trace=trace, distance_m=total if total is not None else trace[-1][0],
                        time_s=1.0, termination="target")


def test_costs_are_distances_to_the_common_level() -> None:
    a = _cont(0, [(0.0, 0.5), (10.0, 0.9), (20.0, 0.99)])
    b = _cont(1, [(0.0, 0.5), (5.0, 0.95), (12.0, 0.99)])
    level, costs = rollout_costs([a, b], 0.99)
    assert level == pytest.approx(0.99)
    assert costs == [20.0, 12.0]


def test_a_copy_that_stops_short_pays_a_penalty_instead_of_winning() -> None:
    short = _cont(0, [(0.0, 0.5), (3.0, 0.8)], total=3.0)  # ends at 80 %: cheap, but leaves work
    full = _cont(1, [(0.0, 0.5), (4.0, 0.8), (15.0, 0.99)])
    level, costs = rollout_costs([short, full], 0.99)
    assert level == pytest.approx(0.99)
    # The failure rule (util.stats.FAILURE_RULE): 1.5 x the largest distance of the decision's copies.
    assert costs[1] == 15.0 and costs[0] == pytest.approx(1.5 * 15.0) and costs[0] > costs[1]


def test_distance_to_is_the_first_crossing() -> None:
    c = _cont(0, [(0.0, 0.2), (2.0, 0.6), (9.0, 0.95)])
    assert c.distance_to(0.6) == 2.0 and c.distance_to(0.7) == 9.0 and math.isinf(c.distance_to(0.99))


def _run(tmp: Path, world: str, selector: str, seed: int = 0, extra: list[str] | None = None) -> dict:
    spec = EpisodeSpec(world=world, selector=selector, seed=seed, overrides=list(extra or []))
    return run_episode(spec, tmp / f"{world}-{selector}-{seed}")


def _strip_wall(res: dict) -> dict:
    return {k: v for k, v in res.items() if k not in ("wall_time_s", "realtime_factor", "cpu_time_s")}


@pytest.mark.slow
def test_rollout_is_reproducible_and_its_forks_leave_no_trace(tmp_path: Path) -> None:
    a = _run(tmp_path / "a", "office", "rollout")
    b = _run(tmp_path / "b", "office", "rollout")
    assert _strip_wall(a) == _strip_wall(b)
    ta = (tmp_path / "a" / "office-rollout-0" / "trajectory.csv").read_bytes()
    tb = (tmp_path / "b" / "office-rollout-0" / "trajectory.csv").read_bytes()
    assert ta == tb
    assert a["termination"] == "complete" and a["coverage"] > 0.99
    files = sorted(p.name for p in (tmp_path / "a" / "office-rollout-0").iterdir())
    assert "decision_set" not in files  # capture is off: forks and look-ahead write nothing
    lines = [json.loads(x) for x in (tmp_path / "a" / "office-rollout-0" / "decisions.jsonl").read_text().splitlines()]
    chosen = [d for d in lines if d.get("selector") == "rollout"]
    assert chosen, "office has decision points"
    for d in chosen:
        r = d["rollout"]
        assert d["privileged"] is True
        assert len(r["cost_m"]) == len(d["candidates"]) == len(r["time_s"])
        assert r["regret_m"][d["choice"]] == 0.0 and min(r["regret_m"]) == 0.0


def test_forks_leave_the_robot_the_loop_and_the_random_streams_untouched(tmp_path: Path) -> None:
    import numpy as np

    from vlmexplore.core.config import make_config
    from vlmexplore.core.ports import Choice, Pose
    from vlmexplore.methods.frontier_loop import FrontierLoop
    from vlmexplore.runner.record import EpisodeRecorder
    from vlmexplore.selectors.random_choice import RandomSelector
    from vlmexplore.sim.robot import SimRobot
    from vlmexplore.worlds.catalogue import load_world

    cfg = make_config("default", None, ["loop.sweep_candidates=5"])
    world = load_world("office")
    robot = SimRobot(world, cfg, np.random.default_rng([0, 1]), Pose(*world.start))
    seen: list[tuple[bool, int]] = []

    def state() -> tuple:
        return (robot.pose(), robot.odometer(), robot.now(), robot.coverage(), robot.occupancy().data.tobytes(),
                str(robot.rng.bit_generator.state), robot.collisions, len(robot.trajectory_rows()))

    class Probe:
        name = "probe"

        def choose(self, ctx):  # type: ignore[no-untyped-def]
            before = (state(), str(ctx.rng.bit_generator.state), list(loop.dps.points), list(loop.blacklist.points))
            conts = [ctx.simulate(i, RandomSelector(), 0.99, 15.0) for i in range(len(ctx.frontiers))]
            after = (state(), str(ctx.rng.bit_generator.state), list(loop.dps.points), list(loop.blacklist.points))
            seen.append((before == after, sum(len(c.trace) for c in conts)))
            assert all(c.distance_m > 0 for c in conts)
            return Choice(index=0, reason="probe")

        def outcome(self, record):  # type: ignore[no-untyped-def]
            pass

        def close(self) -> None:
            pass

    loop = FrontierLoop(cfg, Probe(), np.random.default_rng(0))
    rec = EpisodeRecorder(out_dir=tmp_path)
    rec.open()
    calls = [0]

    def stop() -> str | None:
        calls[0] += 1
        return "max_decisions" if len(seen) >= 2 else None

    loop.run(robot, rec, stop)
    rec.close()
    assert len(seen) == 2 and all(same for same, _ in seen) and all(n > 2 for _, n in seen)


@pytest.mark.slow
def test_rollout_does_no_worse_than_nearest_on_average(tmp_path: Path) -> None:
    from vlmexplore.eval.metrics import distance_to_coverage

    worlds = ["office", "apartment", "tb3_sandbox"]
    ratios = []
    for w in worlds:
        d = {}
        for sel in ("nearest", "rollout"):
            res = _run(tmp_path, w, sel)
            assert res["termination"] == "complete"
            import numpy as np

            cov = np.loadtxt(tmp_path / f"{w}-{sel}-0" / "coverage.csv", delimiter=",", skiprows=1)
            d[sel] = distance_to_coverage(cov, 0.99)
        ratios.append(d["rollout"] / d["nearest"])
    assert sum(ratios) / len(ratios) <= 1.02, ratios


def test_rollout_refuses_a_robot_it_cannot_fork() -> None:
    import numpy as np

    from vlmexplore.core.config import Config
    from vlmexplore.core.errors import UserError
    from vlmexplore.selectors.rollout import RolloutSelector

    sel = RolloutSelector(Config(), np.random.default_rng(0))

    class Ctx:
        frontiers = [object(), object()]
        simulate = None

    with pytest.raises(UserError, match="privileged"):
        sel.choose(Ctx())  # type: ignore[arg-type]
