"""Objects named by ``"package.module:attr"``: how the method, selector, provider and bench-runner
tables name their code, so that optional parts (VLM SDKs, ROS, Ray) load only when asked for."""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from typing import Any

from vlmexplore.util.suggest import unknown_name


def load_attr(spec: str) -> Any:
    """The attribute ``attr`` of module ``package.module`` for ``spec = "package.module:attr"``."""
    module, sep, attr = spec.partition(":")
    if not sep or not module or not attr:
        raise ValueError(f"expected 'package.module:attr', got {spec!r}")
    return getattr(importlib.import_module(module), attr)


def load_named(table: Mapping[str, str], name: str, kind: str, error: type[Exception] = KeyError) -> Any:
    """``load_attr(table[name])``; an unknown ``name`` raises ``error`` listing the known ones."""
    if name not in table:
        raise error(unknown_name(kind, name, table))
    return load_attr(table[name])
