"""Worlds: ground-truth buildings from map files, HouseExpo plans, a generator and a built-in catalogue.

- :mod:`.world`: :class:`World`, a grid of ``FREE`` / ``WALL`` / ``OUT_OF_BOUNDS`` cells (row 0 at
  the lowest y) with a resolution, an origin, a start pose and room labels.
- :mod:`.catalogue`: ``load_world`` (names, ``generated:`` specs, files), the built-in worlds
  (``list_worlds``), the world sets for ``bench --worlds`` (``real``, ``generated``,
  ``catalogue``) and the registry of world formats.
- :mod:`.map_server`, :mod:`.houseexpo`, :mod:`.generator`: the three formats registered today.
- :mod:`.start`, :mod:`.resample`, :mod:`.render`: start poses, resampling to the simulator's
  cell, the picture of a world.
- :mod:`.scene`: what a map's occupied cells are for the camera (clutter, walls, doors, corridors).

Adding a world format
---------------------
1. Create ``worlds/myformat.py`` with ``load_myformat(text: str, resolution: float | None) -> World``:
   ``text`` is the path or spec as the user typed it, ``resolution`` the requested metres per cell
   (None: the format's own). Raise :class:`WorldError` with a one-line message for bad input;
   leave ``start`` as None unless the source gives one (``load_world`` then picks a safe start).
2. Register it with one line next to the others in ``worlds/catalogue.py``::

       register_world_format("myformat", load_myformat, suffixes=(".myf",), description="my lab's maps")

   (or ``prefix="mysim:"`` for a spec instead of a file). ``--world``/``--worlds`` then accept it
   in every command. Code outside the package can call :func:`register_world_format` the same way.
3. Test it on a tiny file written by the test (``tests/test_worlds_catalogue.py`` registers a toy
   format). docs/worlds.md lists the formats and the catalogue.

Adding a world to the catalogue: an ``Entry`` in ``CATALOGUE`` (``worlds/catalogue.py``); a map
file goes under ``data/worlds/`` only if its licence allows redistribution, with its source,
commit and licence in NOTICE.
"""

from vlmexplore.worlds.catalogue import (
    WORLD_SETS,
    default_world_name,
    expand_world_set,
    list_worlds,
    load_world,
    register_world_format,
    world_formats,
)
from vlmexplore.worlds.start import DEFAULT_ROBOT_RADIUS_M, choose_start, validate_start
from vlmexplore.worlds.world import FREE, OUT_OF_BOUNDS, WALL, World, WorldError

__all__ = [
    "DEFAULT_ROBOT_RADIUS_M",
    "FREE",
    "OUT_OF_BOUNDS",
    "WALL",
    "WORLD_SETS",
    "World",
    "WorldError",
    "choose_start",
    "default_world_name",
    "expand_world_set",
    "list_worlds",
    "load_world",
    "register_world_format",
    "validate_start",
    "world_formats",
]
