"""A small TF tree for the planar pose (ROS-free): the latest transform of each frame to its
parent, as ``tf2_msgs/TFMessage`` on ``/tf`` and ``/tf_static`` carries them, composed along the
chain from a frame up to an ancestor (``map -> odom -> base_link``).

``tf2_ros`` (the buffer with time interpolation) is not in the package registry; the explorer
needs only "where is base_link in map now", so each lookup composes the latest transforms.
"""

from __future__ import annotations

import math
import threading

from vlmexplore.core.ports import Pose


def compose(a: Pose, b: Pose) -> Pose:
    """``b`` (given in ``a``'s frame) in ``a``'s parent frame."""
    c, s = math.cos(a.yaw), math.sin(a.yaw)
    return Pose(a.x + c * b.x - s * b.y, a.y + s * b.x + c * b.y, math.atan2(math.sin(a.yaw + b.yaw),
                                                                             math.cos(a.yaw + b.yaw)))


class FrameTree:
    def __init__(self, max_depth: int = 16) -> None:
        self._parent: dict[str, tuple[str, Pose]] = {}
        self._lock = threading.Lock()
        self.max_depth = max_depth

    @staticmethod
    def _name(frame: str) -> str:
        return frame.lstrip("/")

    def set(self, parent: str, child: str, pose: Pose) -> None:
        """``child``'s pose in ``parent`` (the transform parent -> child)."""
        with self._lock:
            self._parent[self._name(child)] = (self._name(parent), pose)

    def lookup(self, target: str, source: str) -> Pose | None:
        """``source``'s origin in ``target`` when ``target`` is an ancestor of ``source``, else None."""
        target, frame = self._name(target), self._name(source)
        acc = Pose(0.0, 0.0, 0.0)
        with self._lock:
            for _ in range(self.max_depth):
                if frame == target:
                    return acc
                link = self._parent.get(frame)
                if link is None:
                    return None
                frame, pose = link
                acc = compose(pose, acc)
        return None
