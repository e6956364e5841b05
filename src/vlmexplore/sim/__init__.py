"""The headless 2D simulator: ground truth, kinematics, depth scan, mapper, coverage, RGB render.

``SimRobot`` implements ``ports.Robot`` and ``ports.MobileBase``; see docs/simulator.md.
"""

from vlmexplore.sim.coverage import reveal_along
from vlmexplore.sim.geometry import SimError
from vlmexplore.sim.robot import SimRobot

__all__ = ["SimError", "SimRobot", "reveal_along"]
