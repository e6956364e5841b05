"""The headless 2D simulator: ground truth, kinematics, depth scan, mapper, coverage, RGB render.

``SimRobot`` implements the ``Robot`` and ``MobileBase`` ports of :mod:`vlmexplore.core.ports`; see
docs/simulator.md. Nothing outside ``sim/`` needs it except the runner and the ROS sim node: the
methods and selectors see only the ports.
"""

from vlmexplore.sim.coverage import reveal_along
from vlmexplore.sim.geometry import SimError
from vlmexplore.sim.robot import SimRobot

__all__ = ["SimError", "SimRobot", "reveal_along"]
