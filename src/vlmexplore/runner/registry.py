"""Names users type (``--selector``, ``--method``) mapped to the code that builds them.

Entries are import paths so that optional parts (VLM SDKs, ROS) load only when asked for.
A selector factory is ``f(cfg: Config, rng: numpy.random.Generator, out_dir: Path | None) -> Selector``;
a method factory is ``f(cfg: Config, rng, out_dir) -> Strategy`` (see ``vlmexplore.methods``).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any

from vlmexplore.core.errors import UserError

SELECTORS: dict[str, str] = {
    "nearest": "vlmexplore.selectors.nearest:make_selector",
    "gain": "vlmexplore.selectors.gain:make_selector",
    "random": "vlmexplore.selectors.random_choice:make_selector",
    "vlm": "vlmexplore.selectors.vlm:make_selector",
}

# The paper's loop is the method "frontier" (the default); it takes --selector.
METHODS: dict[str, str] = {
    "frontier": "vlmexplore.methods.frontier_loop:make_method",
    "explore_lite": "vlmexplore.methods.explore_lite:make_method",
    "nbv": "vlmexplore.methods.nbv:make_method",
    "tour": "vlmexplore.methods.tour:make_method",
}


class UnknownName(UserError):
    pass


def _load(table: dict[str, str], name: str, kind: str) -> Callable[..., Any]:
    if name not in table:
        raise UnknownName(f"unknown {kind} {name!r}; choose from {', '.join(sorted(table))}")
    module, _, attr = table[name].partition(":")
    return getattr(importlib.import_module(module), attr)  # type: ignore[no-any-return]


def selector_factory(name: str) -> Callable[..., Any]:
    return _load(SELECTORS, name, "selector")


def method_factory(name: str) -> Callable[..., Any]:
    return _load(METHODS, name, "method")
