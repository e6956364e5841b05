"""The headless 2D simulator: ground truth, kinematics, depth scan, mapper, coverage, RGB render.

``SimRobot`` implements ``ports.Robot`` and ``ports.MobileBase``; see docs/simulator.md.
"""

from .coverage import reveal_along
from .geometry import SimError
from .robot import SimRobot

__all__ = ["SimError", "SimRobot", "reveal_along"]
