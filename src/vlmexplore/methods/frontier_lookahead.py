"""The privileged look-ahead of the paper's loop (simulation only, for the ``rollout`` reference).

At a decision, a selector may ask how the episode would go on after each candidate
(``DecisionContext.simulate``): :func:`simulate` forks the simulated robot (``ports.Forkable``)
and the loop's memory, acts on the candidate, and lets ``base`` choose from then on until
coverage reaches a target, the copy drives ``horizon_m``, or it stops by the episode's own stop
rule (:class:`~vlmexplore.runner.stop.StopRule` on the copy's robot: limits and the stall rule,
without the wall-time and decision limits of the episode it looks ahead from).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from vlmexplore.core.errors import EpisodeStop
from vlmexplore.core.grid import OccupancyGrid
from vlmexplore.core.ports import Continuation, Forkable, Frontier, Pose, Robot, Selector
from vlmexplore.runner.record import EpisodeRecorder
from vlmexplore.runner.stop import StopRule

if TYPE_CHECKING:
    from vlmexplore.methods.frontier_loop import FrontierLoop

TARGET = "target"  # the copy reached the target coverage
HORIZON = "horizon"  # the copy drove horizon_m
GREW = 1e-12  # coverage above the last traced value by more than this is a new point of the trace


def simulate(loop: FrontierLoop, robot: Robot, rec: EpisodeRecorder, grid: OccupancyGrid, p: Pose,
             cands: list[Frontier], index: int, kind: str, base: Selector, target: float,
             horizon_m: float) -> Continuation:
    """Continue a copy of the episode after choosing ``cands[index]``, with ``base`` choosing from
    then on, until coverage reaches ``target``, the copy drives ``horizon_m`` (0 = no cap) or it
    ends (its termination, or the stop rule's)."""
    if not isinstance(robot, Forkable):
        raise TypeError("a look-ahead needs a robot that can fork (the simulator)")
    r2 = robot.fork()
    loop2 = loop.fork(base)
    rec2 = EpisodeRecorder(out_dir=None, decisions=rec.decisions, scan_points=list(rec.scan_points))
    odo0, t0 = r2.odometer(), r2.now()
    coverage = r2.coverage  # type: ignore[attr-defined]
    trace: list[tuple[float, float]] = [(0.0, float(robot.coverage()))]  # type: ignore[attr-defined]
    rule = StopRule(loop.cfg.limits, r2, decisions=None, progress=lambda: float(coverage()), wall_clock=None)

    def stop2() -> str | None:
        cov = float(coverage())
        d = r2.odometer() - odo0
        if cov > trace[-1][1] + GREW:
            trace.append((d, cov))
        if cov >= target:
            return TARGET
        if horizon_m > 0 and d >= horizon_m:
            return HORIZON
        return rule()

    n = rec.decisions + 1
    try:
        loop2.act(r2, rec2, stop2, p, grid, cands, index, n, kind)
        termination = stop2() or loop2.run(r2, rec2, stop2)
    except EpisodeStop as exc:
        termination = exc.termination
    stop2()
    return Continuation(choice=index, trace=trace, distance_m=r2.odometer() - odo0, time_s=r2.now() - t0,
                        termination=termination)
