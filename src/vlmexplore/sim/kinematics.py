"""A differential-drive (unicycle) ground robot with a swept collision check.

A command (v, w) held for ``duration`` seconds moves the robot along an exact arc. The motion is
sampled at steps of at most half a grid cell (and at most a few degrees of turn); at every sample
the clearance of the cell holding the robot's centre must be at least the robot radius. The
motion stops at the last collision-free sample. Because every cell within ``radius`` of a wall
(3.6 cells at 0.05 m for the paper's 0.18 m robot) is forbidden and samples are half a cell
apart, no motion can jump over a wall, whatever its thickness, direction or the speed.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from vlmexplore.core.ports import Pose
from vlmexplore.sim.geometry import Geometry
from vlmexplore.util.angles import wrap_angle


def arc_pose(x: float, y: float, yaw: float, v: float, w: float, t: float) -> tuple[float, float, float]:
    """Exact unicycle pose after holding (v, w) for t seconds."""
    if abs(w) < 1e-9:
        return x + v * t * math.cos(yaw), y + v * t * math.sin(yaw), yaw
    th = yaw + w * t
    r = v / w
    return x + r * (math.sin(th) - math.sin(yaw)), y - r * (math.cos(th) - math.cos(yaw)), th


class Kinematics:
    """Clips commands to the robot's limits and integrates them with collision checks."""

    def __init__(self, geom: Geometry, max_speed_mps: float, max_yaw_rate_rps: float,
                 max_step_m: float | None = None, max_step_rad: float = math.radians(5.0)) -> None:
        self.geom = geom
        self.max_v = float(max_speed_mps)
        self.max_w = float(max_yaw_rate_rps)
        res = geom.world.resolution
        self.step_m = min(0.5 * res, max_step_m) if max_step_m else 0.5 * res
        self.step_rad = float(max_step_rad)
        self._clr = geom.clearance_m
        self._h, self._w = geom.clearance_m.shape
        self._ox = float(geom.world.origin[0])
        self._oy = float(geom.world.origin[1])
        self._inv_res = 1.0 / res
        self._rad = geom.robot_radius_m - 1e-6

    def clip(self, v: float, w: float) -> tuple[float, float]:
        if not (math.isfinite(v) and math.isfinite(w)):
            return 0.0, 0.0
        return max(-self.max_v, min(self.max_v, v)), max(-self.max_w, min(self.max_w, w))

    def integrate(self, pose: Pose, v: float, w: float, duration: float,
                  on_sample: Callable[[float, Pose], None] | None = None) -> tuple[Pose, bool]:
        """Move from ``pose``; returns (final pose, collided). ``on_sample`` sees each free sample:
        (t, pose) along the arc, spaced at most ``step_m`` / ``step_rad``, the last at
        ``duration``; a sample whose cell is nearer than the robot radius to a wall (or off the
        map) stops the motion."""
        v, w = self.clip(v, w)
        if duration <= 0 or (v == 0.0 and w == 0.0):
            return pose, False
        last = pose
        n = max(1, math.ceil(max(abs(v) * duration / self.step_m, abs(w) * duration / self.step_rad) - 1e-9))
        dt = duration / n
        x0, y0, yaw0 = pose.x, pose.y, pose.yaw
        clr, h, w_cells, ox, oy, inv, rad = self._clr, self._h, self._w, self._ox, self._oy, self._inv_res, self._rad
        for i in range(1, n + 1):
            t = dt * i
            x, y, yaw = arc_pose(x0, y0, yaw0, v, w, t)
            if v != 0.0:
                c = int(math.floor((x - ox) * inv))
                r = int(math.floor((y - oy) * inv))
                if not (0 <= r < h and 0 <= c < w_cells and clr[r, c] >= rad):
                    return last, True
            last = Pose(x, y, wrap_angle(yaw))
            if on_sample is not None:
                on_sample(t, last)
        return last, False
