"""Coercion of a value (text from ``--set``, a YAML value, a ROS parameter) to the type of a default.

One rule everywhere:

- a bool accepts a bool, or ``true/false``, ``yes/no``, ``on/off``, ``1/0`` as text;
- an int accepts an int, a float with no fractional part, or integer text;
- a float accepts a number or number text, and must be finite;
- a str accepts anything (``str(value)``);
- any other default (a list, ``None``): text is read as YAML, anything else is kept.

A value that does not fit raises ``error`` (``ValueError`` unless the caller names its own, such
as ``ConfigError``) with a message that names ``key`` and the type expected.
"""

from __future__ import annotations

import math
from typing import Any

TRUE_WORDS = ("1", "true", "yes", "on")
FALSE_WORDS = ("0", "false", "no", "off")


def _fail(error: type[Exception], key: str, expected: str, value: Any) -> Exception:
    where = f"{key}: " if key else ""
    return error(f"{where}expected {expected}, got {value!r}")


def coerce_like(value: Any, like: Any, key: str = "", error: type[Exception] = ValueError) -> Any:
    """``value`` as the type of ``like`` (see the module docstring)."""
    if isinstance(like, bool):
        if isinstance(value, bool):
            return value
        if isinstance(value, str):
            low = value.strip().lower()
            if low in TRUE_WORDS:
                return True
            if low in FALSE_WORDS:
                return False
        elif isinstance(value, int) and value in (0, 1):
            return bool(value)
        raise _fail(error, key, "true/false", value)
    if isinstance(like, int):
        if isinstance(value, bool):
            raise _fail(error, key, "an integer", value)
        if isinstance(value, int):
            return value
        if isinstance(value, float) and value.is_integer():
            return int(value)
        if isinstance(value, str):
            try:
                return int(value.strip())
            except ValueError:
                pass
        raise _fail(error, key, "an integer", value)
    if isinstance(like, float):
        if isinstance(value, bool) or not isinstance(value, (int, float, str)):
            raise _fail(error, key, "a number", value)
        try:
            out = float(value)
        except ValueError:
            raise _fail(error, key, "a number", value) from None
        if not math.isfinite(out):
            raise _fail(error, key, "a finite number", value)
        return out
    if isinstance(like, str):
        return value if isinstance(value, str) else str(value)
    if isinstance(value, str):
        import yaml

        return yaml.safe_load(value)
    return value
