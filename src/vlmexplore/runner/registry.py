"""Names users type (``--selector``, ``--method``) mapped to the code that builds them.

Entries are import paths so that optional parts (VLM SDKs, ROS) load only when asked for.
A selector factory is ``f(cfg: Config, rng: numpy.random.Generator, out_dir: Path | None) -> Selector``;
a method factory is ``f(cfg: Config, rng, out_dir) -> Strategy`` (see ``vlmexplore.methods``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from vlmexplore.core.config import Config
from vlmexplore.core.errors import UserError
from vlmexplore.util.loader import load_named

SELECTORS: dict[str, str] = {
    "nearest": "vlmexplore.selectors.nearest:make_selector",
    "gain": "vlmexplore.selectors.gain:make_selector",
    "random": "vlmexplore.selectors.random_choice:make_selector",
    "vlm": "vlmexplore.selectors.vlm:make_selector",
    "rollout": "vlmexplore.selectors.rollout:make_selector",  # privileged reference (simulation only)
}

# The paper's loop is the method "frontier" (the default); it takes --selector.
METHODS: dict[str, str] = {
    "frontier": "vlmexplore.methods.frontier_loop:make_method",
    "explore_lite": "vlmexplore.methods.explore_lite:make_method",
    "nbv": "vlmexplore.methods.nbv:make_method",
    "tour": "vlmexplore.methods.tour:make_method",
}


# Checks a selector needs before a bench starts its episodes, ``f(cfg: Config) -> None`` raising a
# one-line UserError (an unreachable server, a refused key); selectors without one need none.
PREFLIGHTS: dict[str, str] = {
    "vlm": "vlmexplore.selectors.vlm:preflight",
}


class UnknownName(UserError):
    pass


def selector_factory(name: str) -> Callable[..., Any]:
    factory: Callable[..., Any] = load_named(SELECTORS, name, "selector", UnknownName)
    return factory


def method_factory(name: str) -> Callable[..., Any]:
    factory: Callable[..., Any] = load_named(METHODS, name, "method", UnknownName)
    return factory


def preflight(selector: str, cfg: Config) -> None:
    """Run ``selector``'s check before a bench (``PREFLIGHTS``); nothing for a selector without one."""
    if selector in PREFLIGHTS:
        load_named(PREFLIGHTS, selector, "preflight check", UnknownName)(cfg)
