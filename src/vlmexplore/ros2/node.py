"""An rclpy node for the vlmexplore commands: ROS arguments (``--ros-args -p name:=value``,
``--params-file FILE.yaml``), parameters declared with their defaults, an executor spinning in a
background thread, and Ctrl-C / SIGTERM turned into a stop the main thread sees (the first signal
asks the command to finish and write its files; a second one interrupts it at once).
"""

from __future__ import annotations

import signal
import sys
import threading
from types import FrameType
from typing import Any

from vlmexplore.core.errors import UserError
from vlmexplore.ros.convert import resolve_params
from vlmexplore.ros2 import require_rclpy


class Ros2Node:
    def __init__(self, name: str, ros_args: list[str]) -> None:
        self.rclpy = require_rclpy()
        from rclpy.signals import SignalHandlerOptions

        self.stopping = threading.Event()
        argv = [sys.argv[0], "--ros-args", *ros_args] if ros_args else [sys.argv[0]]
        self.context = self.rclpy.Context()
        try:
            self.rclpy.init(args=argv, context=self.context, signal_handler_options=SignalHandlerOptions.NO)
            self.node = self.rclpy.create_node(name, context=self.context)
        except Exception as exc:  # a bad --ros-args or params file: rcl says what
            self._shutdown_context()
            raise UserError(f"bad ROS arguments {' '.join(ros_args)!r}: {str(exc).splitlines()[0][:300]}") from None
        self._previous = {s: signal.signal(s, self._on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
        self._thread: threading.Thread | None = None
        self.executor: Any = None

    def _on_signal(self, signum: int, frame: FrameType | None) -> None:
        if self.stopping.is_set():
            raise KeyboardInterrupt
        self.stopping.set()

    def declare(self, defaults: dict[str, Any], flags: dict[str, Any]) -> dict[str, Any]:
        """Declare each parameter with its default; each value from its flag (when given), else the
        parameter (``-p``, a params file), else the default, coerced to the default's type."""
        from rcl_interfaces.msg import ParameterDescriptor

        dynamic = ParameterDescriptor(dynamic_typing=True)
        for name, default in defaults.items():
            self.node.declare_parameter(name, default, dynamic)
        try:
            return resolve_params(defaults, flags, lambda n, d: self.node.get_parameter(n).value)
        except ValueError as exc:
            raise UserError(f"parameter {exc}") from None

    def start(self) -> None:
        """Spin the node in a background thread (callbacks run there; the caller's thread blocks)."""
        from rclpy.executors import MultiThreadedExecutor

        self.executor = MultiThreadedExecutor(num_threads=4, context=self.context)
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, name="rclpy-executor", daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        from rclpy.executors import ExternalShutdownException

        try:
            self.executor.spin()
        except ExternalShutdownException:
            pass
        except Exception as exc:  # the executor died: stop the command rather than hang
            self.node.get_logger().error(f"executor stopped: {exc}")
        self.stopping.set()

    def info(self, text: str) -> None:
        self.node.get_logger().info(text)

    def warn(self, text: str) -> None:
        self.node.get_logger().warning(text)

    def error(self, text: str) -> None:
        self.node.get_logger().error(text)

    def is_shutdown(self) -> bool:
        return self.stopping.is_set()

    def _shutdown_context(self) -> None:
        try:
            if self.context.ok():
                self.rclpy.shutdown(context=self.context)
        except Exception:
            pass

    def close(self) -> None:
        for s, handler in getattr(self, "_previous", {}).items():
            signal.signal(s, handler)
        if self.executor is not None:
            self.executor.shutdown(timeout_sec=2.0)
        try:
            self.node.destroy_node()
        except Exception:
            pass
        self._shutdown_context()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
