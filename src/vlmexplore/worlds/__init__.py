"""Worlds: ground-truth buildings from map files, HouseExpo plans, a generator and a built-in catalogue."""

from .catalogue import default_world_name, list_worlds, load_world
from .start import DEFAULT_ROBOT_RADIUS_M, choose_start, validate_start
from .world import FREE, OUT_OF_BOUNDS, WALL, World, WorldError

__all__ = [
    "DEFAULT_ROBOT_RADIUS_M",
    "FREE",
    "OUT_OF_BOUNDS",
    "WALL",
    "World",
    "WorldError",
    "choose_start",
    "default_world_name",
    "list_worlds",
    "load_world",
    "validate_start",
]
