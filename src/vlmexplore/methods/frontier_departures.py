"""Where the ``default`` preset departs from the paper's loop: the worth-the-drive rules.

:class:`Departures` is the object the paper's loop (:mod:`.frontier_loop`) asks at each point
where the preset may differ from the paper's code. Each rule is switched by its own config key and
answers as the paper's code does when it is off, so the ``paper`` preset (every rule off, see
``PAPER_OVERRIDES`` in core/config.py) runs the code's loop. The rules save metres
(docs/PARAMETERS.md):

- a frontier goal that can reveal almost nothing (a sliver, an opening through a gap narrower
  than the robot) is no candidate (``frontier.min_new_area_m2``, :meth:`Departures.worthless`);
- a frontier near in a straight line is a candidate only when its path is short too
  (``frontier.max_path_m``, :meth:`Departures.candidates`; a frontier a wall's width away can be a
  long drive round); a decision point is alive by the same rule (:meth:`Departures.alive`);
- decision points are tried nearest by path rather than in a straight line
  (``loop.backtrack_order``, :meth:`Departures.order`);
- a drive ends as soon as its goal can reveal almost nothing more (``loop.stop_when_worthless``,
  :meth:`Departures.seen_check`);
- with no decision point left, the final sweep looks for frontiers anywhere on the map
  (``loop.final_sweep``, which the paper's code has but disabled; :meth:`Departures.sweep`), and
  drives to its nearest by path that are worth the drive (``loop.sweep_min_area_per_m``), never
  leaving one that holds a fair share of the map (``loop.sweep_worth_share``).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from vlmexplore.core.config import Config
from vlmexplore.core.grid import FREE, OCCUPIED, OccupancyGrid
from vlmexplore.core.ports import Frontier, Pose, Robot
from vlmexplore.methods.frontier_areas import SightMemo
from vlmexplore.nav.gridops import TiledInflation
from vlmexplore.nav.planner import Planner
from vlmexplore.runner.events import FinalSweep, SweepNotWorth, SweepUnreachable
from vlmexplore.runner.record import EpisodeRecorder

SEEN_CHECK_M = 0.4  # driven metres between two checks of loop.stop_when_worthless (two sensing steps)
SEARCH_ALL = 10_000  # a frontier search that keeps every candidate (the rules cut the list themselves)

# find(grid, x, y, radius=None, limit=None): the loop's frontier search around (x, y)
FindFrontiers = Callable[..., list[Frontier]]


class SeenCheck:
    """Asked during a drive: has the goal been seen on the way? (``loop.stop_when_worthless``)"""

    def __init__(self, test: Callable[[], bool]) -> None:
        self.test = test
        self.seen = False

    def check(self) -> bool:
        self.seen = self.test()
        return self.seen


@dataclass
class Sweep:
    """What the final sweep hands the loop: frontiers nearest by path first; 1 = go there, 2+ = a
    decision."""

    frontiers: list[Frontier]


def area_key(goal: tuple[float, float]) -> tuple[float, float]:
    return (round(goal[0], 3), round(goal[1], 3))


class Departures:
    """The ``default`` preset's rules, asked by the paper's loop (see the module docstring).

    ``find`` is the loop's frontier search (the paper's detection and blacklist) and ``planner``
    builds the navigation planner on the robot's current map."""

    def __init__(self, cfg: Config, find: FindFrontiers, planner: Callable[[Robot], Planner]) -> None:
        self.cfg = cfg
        self.find = find
        self.planner = planner
        self.skipped_small = 0  # frontier goals skipped as worth nothing (frontier.min_new_area_m2)
        # the unknown area each goal can reveal, per map snapshot: (grid, its inflated walls, areas)
        self._areas: tuple[OccupancyGrid | None, TiledInflation | None, dict[tuple[float, float], float]] = \
            (None, None, {})
        # the same estimates across snapshots, while the map around a goal is unchanged
        self._sight = SightMemo(cfg.frontier.new_area_range_m, cfg.nav.goal_snap_m, cfg.sim.robot_radius_m)

    def fork(self, find: FindFrontiers, planner: Callable[[Robot], Planner]) -> Departures:
        """The rules of a forked loop (the look-ahead): its own search, planner and count; the
        areas of the current map snapshot are shared (they depend on the map alone)."""
        new = copy.copy(self)
        new.find, new.planner = find, planner
        return new

    # -- what a frontier can reveal ---------------------------------------------------------
    def area_now(self, grid: OccupancyGrid, goal: tuple[float, float], count: bool = False) -> float:
        """The unknown area ``goal`` can reveal on ``grid`` (cached per map snapshot); ``count``: a
        goal found worth nothing counts in ``frontiers_skipped_small`` (once per snapshot)."""
        fcfg = self.cfg.frontier
        if self._areas[0] is not grid:
            # the walls (occupied cells grown by the robot radius) only around the goals asked about
            self._areas = (grid, TiledInflation(grid.data, OCCUPIED, self.cfg.sim.robot_radius_m / grid.resolution), {})
        _, walls, areas = self._areas
        assert walls is not None
        key = area_key(goal)
        if key not in areas:
            areas[key] = self._sight.area(grid, walls, goal)
            if count and areas[key] < fcfg.min_new_area_m2:
                self.skipped_small += 1
        return float(areas[key])

    def known_worthless(self, grid: OccupancyGrid) -> Callable[[tuple[float, float]], bool] | None:
        """Goals already found worth nothing on ``grid`` (nothing is computed or counted)."""
        min_area = self.cfg.frontier.min_new_area_m2
        if min_area <= 0 or self._areas[0] is not grid:
            return None
        areas = self._areas[2]
        return lambda goal: areas.get(area_key(goal), math.inf) < min_area

    def worthless(self, grid: OccupancyGrid) -> Callable[[tuple[float, float]], bool] | None:
        """With ``frontier.min_new_area_m2`` > 0: a test of goals whose frontier can reveal almost
        nothing; None (every frontier counts, as the paper) otherwise."""
        min_area = self.cfg.frontier.min_new_area_m2
        if min_area <= 0:
            return None
        return lambda goal: self.area_now(grid, goal, count=True) < min_area

    # -- candidates and decision points ----------------------------------------------------
    def candidates(self, robot: Robot, grid: OccupancyGrid, x: float, y: float,
                   radius: float | None = None) -> tuple[list[Frontier], list[float] | None]:
        """The candidates at (x, y): frontiers within the radius, nearest first, at most
        ``frontier.max_frontiers`` (the paper). With ``frontier.max_path_m`` > 0 only those whose
        path from (x, y) is at most that long; then their path lengths come back too (else None).
        When no frontier within the radius has a path at all (a robot the map shows boxed in), the
        radius alone decides, as without the rule."""
        limit_m = self.cfg.frontier.max_path_m
        if limit_m <= 0:
            return self.find(grid, x, y, radius), None
        near = self.find(grid, x, y, radius, limit=SEARCH_ALL)
        if not near:
            return near, []
        dists = self.planner(robot).path_lengths((x, y), [f.goal for f in near], snap_m=self.cfg.nav.goal_snap_m)
        k = self.cfg.frontier.max_frontiers
        if not any(math.isfinite(d) for d in dists):
            return [replace(f, index=j) for j, f in enumerate(near[:k])], dists[:k]
        keep = [i for i, d in enumerate(dists) if d <= limit_m][:k]
        return [replace(near[i], index=j) for j, i in enumerate(keep)], [dists[i] for i in keep]

    def alive(self, robot: Robot, grid: OccupancyGrid, dp: tuple[float, float]) -> bool:
        """A decision point is alive while a frontier lies within ``loop.backtrack_check_radius_m``
        of it (the paper) and, with ``frontier.max_path_m``, within that path length of it."""
        radius = self.cfg.loop.backtrack_check_radius_m
        if self.cfg.frontier.max_path_m <= 0:
            return bool(self.find(grid, dp[0], dp[1], radius=radius, limit=1))
        return bool(self.candidates(robot, grid, dp[0], dp[1], radius=radius)[0])

    def order(self, robot: Robot, p: Pose, points: list[tuple[float, float]]) -> list[tuple[float, float]]:
        """Decision points nearest first: in a straight line as given (the paper), or with
        ``loop.backtrack_order: path`` by path length (unreachable ones last, by distance)."""
        if self.cfg.loop.backtrack_order != "path" or len(points) < 2:
            return points
        dists = self.planner(robot).path_lengths((p.x, p.y), points, snap_m=self.cfg.nav.goal_snap_m)
        euclid = [math.hypot(q[0] - p.x, q[1] - p.y) for q in points]
        keyed = sorted(range(len(points)), key=lambda i: (dists[i] if math.isfinite(dists[i]) else 1e9 + euclid[i]))
        return [points[i] for i in keyed]

    # -- driving ----------------------------------------------------------------------------
    def seen_check(self, robot: Robot, goal: tuple[float, float]) -> SeenCheck | None:
        """With ``loop.stop_when_worthless`` (and ``frontier.min_new_area_m2`` > 0): a test, asked
        during the drive to ``goal``, whether the goal can still reveal that much on the robot's
        current map; when it cannot, what the robot drove there to see was seen on the way."""
        min_area = self.cfg.frontier.min_new_area_m2
        if not self.cfg.loop.stop_when_worthless or min_area <= 0:
            return None
        return SeenCheck(lambda: self.area_now(robot.occupancy(), goal) < min_area)

    # -- the final sweep --------------------------------------------------------------------
    def sweep(self, robot: Robot, rec: EpisodeRecorder, grid: OccupancyGrid, p: Pose,
              blacklist: Callable[[tuple[float, float]], None]) -> Sweep | None:
        """With ``loop.final_sweep``: the frontiers anywhere on the map (within
        ``loop.final_sweep_radius_m``), nearest by path first, at most ``loop.sweep_candidates``
        of those worth the drive; when none is worth it, the nearest of them all
        (``loop.sweep_leftovers``, else None); None when there is none (the loop then stops).
        When none is reachable on the current map, each is blacklisted (``blacklist``)."""
        lcfg = self.cfg.loop
        if not lcfg.final_sweep:
            return None
        far = self.find(grid, p.x, p.y, radius=lcfg.final_sweep_radius_m, limit=SEARCH_ALL)
        if not far:
            return None
        worth = self.sweep_worth(grid, far)
        k = max(1, min(lcfg.sweep_candidates, self.cfg.frontier.max_frontiers))
        # Lengths only as far as the k nearest worth-the-drive frontiers (nan: farther than those).
        dists = self.planner(robot).nearest_lengths((p.x, p.y), [f.goal for f in far],
                                                    snap_m=self.cfg.nav.goal_snap_m, k=k, accept=worth)
        order = sorted((i for i in range(len(far)) if math.isfinite(dists[i])), key=lambda i: dists[i])
        if not order:
            # None reachable on the current map: blacklist them all and finish.
            for f in far:
                blacklist(f.goal)
            rec.write(SweepUnreachable(goals=[list(f.goal) for f in far]))
            return None
        if worth is not None:
            kept = [i for i in order if worth(i, dists[i])]
            if not kept:
                rec.write(SweepNotWorth(goals=[list(far[i].goal) for i in order], path_m=[dists[i] for i in order],
                                        t=robot.now(), leftovers=lcfg.sweep_leftovers))
                if not lcfg.sweep_leftovers:
                    return None
                # Nothing else is left to explore: the leftovers, nearest by path, are what the
                # robot has still to see; no frontier worth more competes for these metres now.
                kept = order
            order = kept
        picked = [replace(far[i], index=j) for j, i in enumerate(order[:k])]
        rec.write(FinalSweep(candidates=len(far), offered=len(picked), t=robot.now()))
        return Sweep(picked)

    def sweep_worth(self, grid: OccupancyGrid, far: list[Frontier]) -> Callable[[int, float], bool] | None:
        """With ``loop.sweep_min_area_per_m``: whether far frontier ``i`` is worth a drive of so
        many metres (None: every one is). At the end of the episode a far frontier is only worth
        the drive when what it can reveal pays for the metres to get there (areas come from
        ``frontier.min_new_area_m2``); one that can reveal a fair share of what is mapped
        (``loop.sweep_worth_share``) is worth any drive: the coverage it holds matters more
        than the metres. A longer drive never makes a frontier worth more."""
        lcfg = self.cfg.loop
        if not (lcfg.sweep_min_area_per_m > 0 and self._areas[0] is grid):
            return None
        areas = self._areas[2]
        enough = (lcfg.sweep_worth_share * float(np.count_nonzero(grid.data == FREE)) * grid.resolution ** 2
                  if lcfg.sweep_worth_share > 0 else math.inf)
        area = [areas.get(area_key(f.goal), math.inf) for f in far]

        def worth(i: int, d: float) -> bool:
            return area[i] >= min(enough, lcfg.sweep_min_area_per_m * max(1.0, d))

        return worth
