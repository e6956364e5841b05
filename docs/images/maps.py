"""Make the before-and-after picture of the camera on two real maps (docs/simulator.md).

    python docs/images/maps.py [--out docs/images] [--before-src OLD/src]

Renders three views on each of ``aws_small_house`` and ``depot`` from the world's start (turned
by fixed angles) with this checkout's camera. With ``--before-src`` (the ``src`` folder of an
older checkout) the same views are rendered by that version too, in a subprocess, and each map
gets a "before" row above its "after" row. Writes ``maps_before_after.png`` (views at half size).
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

SHOTS = {"aws_small_house": (math.pi / 2, math.pi, 3 * math.pi / 2), "depot": (0.0, math.pi / 2, 3 * math.pi / 2)}


def render_views(path: str) -> None:
    """Render every shot with the vlmexplore on the path and save them to ``path`` (.npy)."""
    from vlmexplore.core.config import SimConfig
    from vlmexplore.sim.geometry import Geometry
    from vlmexplore.sim.render import Renderer
    from vlmexplore.worlds.catalogue import load_world

    cfg = SimConfig()
    views = []
    for name, turns in SHOTS.items():
        world = load_world(name)
        assert world.start is not None
        r = Renderer(Geometry.build(world, cfg.robot_radius_m), cfg)
        x, y, yaw = world.start
        views += [r.render(x, y, yaw + t) for t in turns]
    np.save(path, np.stack(views))


def half(img: np.ndarray) -> np.ndarray:
    return np.asarray(Image.fromarray(img).resize((img.shape[1] // 2, img.shape[0] // 2), Image.Resampling.LANCZOS))


def caption(img: np.ndarray, text: str) -> np.ndarray:
    im = Image.fromarray(img)
    d = ImageDraw.Draw(im)
    d.rectangle((0, 0, int(d.textlength(text)) + 12, 18), fill=(0, 0, 0))
    d.text((6, 3), text, fill=(255, 255, 255))
    return np.asarray(im)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=str(Path(__file__).resolve().parent))
    ap.add_argument("--before-src", default="", help="the src folder of the version to compare with")
    ap.add_argument("--views-only", default="", help=argparse.SUPPRESS)  # the subprocess's job
    args = ap.parse_args()
    if args.views_only:
        render_views(args.views_only)
        return
    with tempfile.TemporaryDirectory() as tmp:
        sets = []
        if args.before_src:
            env = {**os.environ, "PYTHONPATH": str(Path(args.before_src).resolve())}
            subprocess.run([sys.executable, __file__, "--views-only", f"{tmp}/before.npy"], check=True, env=env)
            sets.append(("before", np.load(f"{tmp}/before.npy")))
        render_views(f"{tmp}/after.npy")
        sets.append(("after", np.load(f"{tmp}/after.npy")))
    rows = []
    k = 0
    for name, turns in SHOTS.items():
        for label, views in sets:
            tiles = [caption(half(views[k + i]), f"{name}, {label}") for i in range(len(turns))]
            rows.append(np.concatenate(tiles, axis=1))
        k += len(turns)
    out = Path(args.out) / "maps_before_after.png"
    Image.fromarray(np.concatenate(rows, axis=0)).save(out, optimize=True)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
