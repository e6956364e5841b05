"""Values made fit for JSON and YAML: the one sanitiser behind result.json, decisions.jsonl,
config.yaml and the bench's files.

NumPy scalars and arrays become Python numbers and lists, tuples become lists, dict keys become
strings, and a float that is not finite becomes ``None`` (JSON has no NaN). Floats are rounded to
``digits`` decimals (6 by default: micrometres and microseconds) so that files stay short and
compare equal across runs; ``digits=None`` keeps them whole.
"""

from __future__ import annotations

import math
from pathlib import PurePath
from typing import Any

import numpy as np


def jsonable(obj: Any, digits: int | None = 6) -> Any:
    """``obj`` with every part JSON-safe (see the module docstring)."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v, digits) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v, digits) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist(), digits)
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (np.floating, float)):
        f = float(obj)
        if not math.isfinite(f):
            return None
        return round(f, digits) if digits is not None else f
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, PurePath):
        return str(obj)
    return obj
