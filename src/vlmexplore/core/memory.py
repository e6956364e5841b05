"""The decision-point list and the frontier blacklist (paper Section III-D)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import get_args

from vlmexplore.core.config import BlacklistMode
from vlmexplore.util.text import clip


@dataclass
class Blacklist:
    """Points (frontier goals) never to be chosen again.

    ``mode="radius"``: a goal is blacklisted when it lies within ``radius_m`` of a listed point (the
    paper's text). ``mode="grid"``: the paper's code — the point snapped to a 0.15 m grid and rounded
    to 0.1, then an exact key match (so only goals in the same ~0.15 m cell match).
    """

    radius_m: float = 0.5
    mode: BlacklistMode = "radius"
    points: list[tuple[float, float]] = field(default_factory=list)
    _keys: set[tuple[float, float]] = field(default_factory=set)

    def __post_init__(self) -> None:
        modes = get_args(BlacklistMode)
        if self.mode not in modes:
            raise ValueError(f"Blacklist mode must be one of {', '.join(map(repr, modes))}, got {clip(self.mode)}")
        if not (math.isfinite(self.radius_m) and self.radius_m >= 0):
            raise ValueError(f"Blacklist radius_m must be a finite number >= 0, got {clip(self.radius_m)}")

    @staticmethod
    def grid_key(p: tuple[float, float]) -> tuple[float, float]:
        return (round(round(p[0] / 0.15) * 0.15, 1), round(round(p[1] / 0.15) * 0.15, 1))

    def add(self, p: tuple[float, float]) -> None:
        p = (float(p[0]), float(p[1]))
        self.points.append(p)
        self._keys.add(self.grid_key(p))

    def contains(self, p: tuple[float, float]) -> bool:
        if self.mode == "grid":
            return self.grid_key(p) in self._keys
        # mode == "radius"
        r2 = self.radius_m * self.radius_m
        return any((p[0] - q[0]) ** 2 + (p[1] - q[1]) ** 2 <= r2 for q in self.points)

    __contains__ = contains

    def __len__(self) -> int:
        return len(self.points)


@dataclass
class DecisionPointList:
    """Places where the robot saw two or more frontiers, for nearest-first backtracking."""

    points: list[tuple[float, float]] = field(default_factory=list)

    def push(self, p: tuple[float, float]) -> None:
        self.points.append((float(p[0]), float(p[1])))

    def remove(self, p: tuple[float, float]) -> None:
        self.points.remove(p)

    def by_distance(self, x: float, y: float) -> list[tuple[float, float]]:
        """Decision points sorted by Euclidean distance from (x, y), nearest first (as the paper)."""
        return sorted(self.points, key=lambda q: math.hypot(q[0] - x, q[1] - y))

    def __len__(self) -> int:
        return len(self.points)

    def __bool__(self) -> bool:
        return bool(self.points)
