"""Camera views of a world without a robot: what the simulated camera would show at a pose.

:func:`world_viewer` builds the world exactly as an episode does (the catalogue, the seed for a
random start, the simulator's grid) and returns a function ``(x, y, yaw) -> RGB`` of the same
renderer the simulated robot uses. Rendering is deterministic, so a decision set can store poses
instead of images and render them again on load; nothing here moves a robot, so taking a view
never changes an episode.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from vlmexplore.core.config import Config

View = Callable[[float, float, float], np.ndarray]


def world_viewer(world: str, seed: int, random_start: bool, cfg: Config) -> View:
    from vlmexplore.sim.geometry import Geometry
    from vlmexplore.sim.render import Renderer
    from vlmexplore.worlds.catalogue import load_world
    from vlmexplore.worlds.resample import resample

    w = resample(load_world(world, seed=seed if random_start else None), cfg.sim.grid_cell_m)
    renderer = Renderer(Geometry.build(w, cfg.sim.robot_radius_m), cfg.sim)
    return renderer.render
