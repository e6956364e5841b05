"""The ROS-free half of the ROS layer: message fields <-> our types, and the small controllers.

Nothing here imports rospy, so it is tested in the main test suite and shared by a ROS 2 port:
a node only unpacks a message into plain fields and calls these functions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from vlmexplore.core.grid import FREE, OCCUPIED, UNKNOWN, OccupancyGrid
from vlmexplore.core.ports import NavReason
from vlmexplore.util.angles import wrap_angle
from vlmexplore.util.coerce import coerce_like

# actionlib_msgs/GoalStatus values (the same numbers in ROS 2's action_msgs/GoalStatus differ:
# see docs/ros.md; a ROS 2 port maps its own states onto the same reasons).
PENDING, ACTIVE, PREEMPTED, SUCCEEDED, ABORTED, REJECTED, PREEMPTING, RECALLING, RECALLED, LOST = range(10)
TERMINAL_STATES = frozenset({PREEMPTED, SUCCEEDED, ABORTED, REJECTED, RECALLED, LOST})
STATE_NAMES = {
    PENDING: "PENDING", ACTIVE: "ACTIVE", PREEMPTED: "PREEMPTED", SUCCEEDED: "SUCCEEDED", ABORTED: "ABORTED",
    REJECTED: "REJECTED", PREEMPTING: "PREEMPTING", RECALLING: "RECALLING", RECALLED: "RECALLED", LOST: "LOST",
}
# move_base terminal state -> NavResult.reason
STATE_REASONS: dict[int, NavReason] = {
    SUCCEEDED: "reached",
    ABORTED: "no_path",  # move_base aborts when its planners give up
    REJECTED: "rejected",
    PREEMPTED: "cancelled",
    RECALLED: "cancelled",
    LOST: "no_path",
}


def nav_reason(state: int) -> NavReason:
    """NavResult.reason for a terminal move_base (actionlib) state."""
    return STATE_REASONS.get(int(state), "no_path")


def yaw_from_quaternion(x: float, y: float, z: float, w: float) -> float:
    """Yaw (rotation about +z) of a quaternion, REP 103."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def quaternion_from_yaw(yaw: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a pure rotation about +z."""
    return 0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0)


def grid_from_fields(width: int, height: int, resolution: float, origin_xy_yaw: tuple[float, float, float],
                     data: Any, occupied_threshold: int = 65, free_threshold: int = 25) -> OccupancyGrid:
    """A nav_msgs/OccupancyGrid's fields as our OccupancyGrid (-1 / 0 / 100).

    nav_msgs data is row-major from cell (0, 0) at the origin, like ours, so no flip. Values:
    -1 (or any negative) unknown; 0..``free_threshold`` free; ``occupied_threshold``..100
    occupied; values in between (a probabilistic mapper's uncertain cells) unknown.
    """
    if width <= 0 or height <= 0:
        raise ValueError(f"empty map ({width} x {height})")
    if not (resolution > 0 and math.isfinite(resolution)):
        raise ValueError(f"bad map resolution {resolution}")
    raw = np.frombuffer(data, dtype=np.int8) if isinstance(data, (bytes, bytearray, memoryview)) \
        else np.asarray(data, dtype=np.int16)
    if raw.size != width * height:
        raise ValueError(f"map data has {raw.size} cells, expected {width} x {height} = {width * height}")
    v = raw.astype(np.int16).reshape(height, width)
    out = np.full((height, width), UNKNOWN, dtype=np.int8)
    out[(v >= 0) & (v <= free_threshold)] = FREE
    out[v >= occupied_threshold] = OCCUPIED
    ox, oy, oyaw = origin_xy_yaw
    return OccupancyGrid(out, float(resolution), (float(ox), float(oy), float(oyaw)))


def grid_to_fields(grid: OccupancyGrid) -> dict[str, Any]:
    """Our grid as nav_msgs/OccupancyGrid fields (data as a flat list of int8)."""
    return {
        "width": grid.width, "height": grid.height, "resolution": float(grid.resolution),
        "origin": tuple(float(v) for v in grid.origin),
        "data": np.ascontiguousarray(grid.data, dtype=np.int8).ravel().tolist(),
    }


def image_from_fields(width: int, height: int, encoding: str, step: int, data: bytes) -> np.ndarray:
    """A sensor_msgs/Image (rgb8, bgr8, rgba8, bgra8 or mono8) as an RGB uint8 array (H, W, 3)."""
    enc = encoding.lower()
    channels = {"rgb8": 3, "bgr8": 3, "rgba8": 4, "bgra8": 4, "mono8": 1, "8uc3": 3, "8uc1": 1}.get(enc)
    if channels is None:
        raise ValueError(f"unsupported image encoding {encoding!r} (use rgb8 or bgr8)")
    buf = np.frombuffer(data, dtype=np.uint8)
    if step < width * channels or buf.size < step * height:
        raise ValueError(f"image data too short for {width} x {height} {encoding} (step {step})")
    rows = buf[: step * height].reshape(height, step)[:, : width * channels]
    img = rows.reshape(height, width, channels)
    if channels == 1:
        img = np.repeat(img, 3, axis=2)
    elif enc in ("bgr8", "bgra8", "8uc3"):
        img = img[:, :, 2::-1]
    else:
        img = img[:, :, :3]
    return np.ascontiguousarray(img)


@dataclass
class RotateController:
    """Closed-loop in-place turn by a relative angle on the measured yaw (the paper's rotate_deg):
    full speed, then slowing down linearly inside the last ``slow_zone_rad``, never below
    ``min_rate``; done within ``tolerance_rad`` or on overshoot."""

    angle: float
    max_rate: float = 0.6
    min_rate: float = 0.1
    slow_zone_rad: float = math.radians(10.0)
    tolerance_rad: float = math.radians(0.5)
    turned: float = 0.0
    _prev: float | None = None

    def update(self, yaw: float) -> float | None:
        """Feed the current yaw; returns the angular velocity to command, or None when done."""
        if self._prev is not None:
            self.turned += wrap_angle(yaw - self._prev)
        self._prev = yaw
        rem = self.angle - self.turned
        if abs(rem) <= self.tolerance_rad or rem * self.angle < 0:
            return None
        speed = self.max_rate if abs(rem) > self.slow_zone_rad else max(
            self.min_rate, self.max_rate * abs(rem) / self.slow_zone_rad)
        return math.copysign(speed, rem)


@dataclass
class ProgressWatch:
    """The paper's stuck check: fail when the robot moved less than ``min_m`` in ``window_s``, or
    after ``timeout_s`` on one goal. Times in robot seconds."""

    t0: float
    x0: float
    y0: float
    window_s: float = 60.0
    min_m: float = 0.1
    timeout_s: float = 300.0

    def __post_init__(self) -> None:
        self._wt, self._wx, self._wy = self.t0, self.x0, self.y0

    def check(self, t: float, x: float, y: float) -> NavReason | None:
        """None while fine; else ``timeout`` or ``no_progress``."""
        if t - self.t0 > self.timeout_s:
            return "timeout"
        if t - self._wt >= self.window_s:
            if math.hypot(x - self._wx, y - self._wy) < self.min_m:
                return "no_progress"
            self._wt, self._wx, self._wy = t, x, y
        return None


def parse_ros_args(items: list[str]) -> list[str]:
    """Check ``name:=value`` ROS remapping / private parameter arguments; returns them."""
    for it in items:
        if ":=" not in it:
            raise ValueError(f"unexpected argument {it!r}: ROS arguments look like name:=value or _param:=value")
    return list(items)


def resolve_params(defaults: dict[str, Any], flags: dict[str, Any], get: Any) -> dict[str, Any]:
    """Each parameter from its CLI flag when given (not None), else the private ROS parameter
    ``~name`` (``get(name, default)``), else the default; coerced to the default's type."""
    out: dict[str, Any] = {}
    for name, default in defaults.items():
        value = flags.get(name)
        if value is None:
            value = get(name, default)
        out[name] = coerce_like(value, default if default is not None else "", f"parameter {name}")
    return out


# ---------------------------------------------------------------- filling messages (ROS 1 and ROS 2)
# The message classes of both ROS versions have the same fields; a node builds the message object
# (and its time stamp) with its own client library, these fill in the rest.

def fill_transform(t: Any, parent: str, child: str, pose: Any, stamp: Any) -> Any:
    """A geometry_msgs/TransformStamped: ``child``'s planar pose in ``parent``."""
    t.header.stamp = stamp
    t.header.frame_id = parent
    t.child_frame_id = child
    t.transform.translation.x, t.transform.translation.y = float(pose.x), float(pose.y)
    r = t.transform.rotation
    r.x, r.y, r.z, r.w = quaternion_from_yaw(float(pose.yaw))
    return t


def fill_odometry(od: Any, parent: str, child: str, pose: Any, stamp: Any,
                  cmd: tuple[float, float, float] | None) -> Any:
    """A nav_msgs/Odometry: the pose, and the last commanded (v, w) as the twist."""
    od.header.stamp = stamp
    od.header.frame_id = parent
    od.child_frame_id = child
    od.pose.pose.position.x, od.pose.pose.position.y = float(pose.x), float(pose.y)
    o = od.pose.pose.orientation
    o.x, o.y, o.z, o.w = quaternion_from_yaw(float(pose.yaw))
    if cmd is not None:
        od.twist.twist.linear.x, od.twist.twist.angular.z = float(cmd[0]), float(cmd[1])
    return od


def fill_map(msg: Any, grid: OccupancyGrid, frame: str, stamp: Any, data: Any) -> Any:
    """A nav_msgs/OccupancyGrid of ``grid``; ``data`` is its cells as the client library wants them."""
    msg.header.stamp = stamp
    msg.header.frame_id = frame
    msg.info.map_load_time = stamp
    msg.info.resolution = float(grid.resolution)
    msg.info.width, msg.info.height = int(grid.width), int(grid.height)
    msg.info.origin.position.x, msg.info.origin.position.y = float(grid.origin[0]), float(grid.origin[1])
    msg.info.origin.orientation.w = 1.0
    msg.data = data
    return msg


def fill_image(msg: Any, img: np.ndarray, frame: str, stamp: Any, data: Any) -> Any:
    """A sensor_msgs/Image (rgb8) of ``img`` (H, W, 3); ``data`` is its bytes as the library wants them."""
    msg.header.stamp = stamp
    msg.header.frame_id = frame
    msg.height, msg.width = int(img.shape[0]), int(img.shape[1])
    msg.encoding = "rgb8"
    msg.is_bigendian = 0
    msg.step = msg.width * 3
    msg.data = data
    return msg
