"""Worlds: ground-truth buildings from map files, HouseExpo plans, a generator and a built-in catalogue."""

from vlmexplore.worlds.catalogue import default_world_name, list_worlds, load_world
from vlmexplore.worlds.start import DEFAULT_ROBOT_RADIUS_M, choose_start, validate_start
from vlmexplore.worlds.world import FREE, OUT_OF_BOUNDS, WALL, World, WorldError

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
