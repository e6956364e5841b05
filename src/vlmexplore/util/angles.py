"""Angles: the one ``wrap_angle`` used by the simulator, the navigator, the methods and ROS."""

from __future__ import annotations

import math


def wrap_angle(a: float) -> float:
    """``a`` (radians) wrapped into [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi
