"""The Strategy port: a whole exploration method (the paper's loop or a baseline).

Also the two small robot-side routines the baselines share: ``params`` (a method's ``DEFAULTS``
updated from ``cfg.method``) and ``spin`` (the 360-degree scan). Grid operations live in
:mod:`vlmexplore.nav.gridops`, the tour solver in :mod:`vlmexplore.nav.tsp`.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

from vlmexplore.core.config import ConfigError
from vlmexplore.core.ports import Robot
from vlmexplore.runner.record import EpisodeRecorder, StopCheck
from vlmexplore.runner.terminations import MEANINGS, TERMINATIONS
from vlmexplore.util.coerce import coerce_like

__all__ = ["MEANINGS", "TERMINATIONS", "Strategy", "params", "spin"]


@runtime_checkable
class Strategy(Protocol):
    name: str

    def run(self, robot: Robot, rec: EpisodeRecorder, stop: StopCheck) -> str:
        """Explore until done; return the termination reason (one of ``TERMINATIONS``). Must call
        ``stop()`` often (at least between goals and via the navigate monitor) and return its reason
        when it is not None. A baseline returns ``complete`` when its own stop rule fires; the runner
        records that as ``no_frontiers``."""
        ...


def params(defaults: dict[str, Any], overrides: dict[str, Any] | None, prefix: str) -> dict[str, Any]:
    """Method parameters: ``defaults`` updated by ``cfg.method`` entries.

    ``cfg.method`` may hold either ``{"explore_lite": {"potential_scale": 2.0}}`` or flat keys
    ``{"potential_scale": 2.0}`` / ``{"explore_lite.potential_scale": 2.0}``. Unknown keys that
    belong to this method (prefixed) raise ``ConfigError``; unprefixed unknown keys are ignored
    because they may belong to another method. Values are coerced to the default's type.
    """
    out = dict(defaults)
    for key, value in (overrides or {}).items():
        if key == prefix and isinstance(value, dict):
            for k, v in value.items():
                if k not in defaults:
                    raise ConfigError(f"unknown parameter method.{prefix}.{k}; known: {', '.join(sorted(defaults))}")
                out[k] = coerce_like(v, defaults[k], f"method.{prefix}.{k}", ConfigError)
        elif key.startswith(prefix + "."):
            k = key[len(prefix) + 1 :]
            if k not in defaults:
                raise ConfigError(f"unknown parameter method.{key}; known: {', '.join(sorted(defaults))}")
            out[k] = coerce_like(value, defaults[k], f"method.{key}", ConfigError)
        elif key in defaults:
            out[key] = coerce_like(value, defaults[key], f"method.{key}", ConfigError)
    return out


def spin(robot: Robot, rec: EpisodeRecorder, turns: int, step_rad: float, stop: StopCheck) -> str | None:
    """The 360-degree scan: ``turns`` in-place turns of ``step_rad``. Returns a stop reason or None."""
    p = robot.pose()
    rec.scan_point(p.x, p.y)
    for _ in range(max(0, turns)):
        reason = stop()
        if reason is not None:
            return reason
        robot.rotate(step_rad)
    return stop()
