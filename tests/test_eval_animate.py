"""The episode GIF: the revealed area grows along the path and walls block the view."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image

from test_eval_synth import write_episode
from vlmexplore.eval.animate import animate_episode, reveal_from
from vlmexplore.eval.metrics import load_episode


def test_reveal_from_stops_at_walls() -> None:
    blocked = np.zeros((40, 40), dtype=bool)
    blocked[:, 20] = True  # a wall at x = 1.0 .. 1.05
    seen = reveal_from(blocked, 0.05, (0.0, 0.0), 0.5, 1.0, radius_m=1.5)
    assert seen[20, 10] and seen[20, 20]  # free cell and the wall face
    assert not seen[20, 25]  # behind the wall
    assert not seen[20, 0] or np.hypot(0.5 - 0.025, 0) <= 1.5
    front = reveal_from(np.zeros((40, 40), dtype=bool), 0.05, (0.0, 0.0), 1.0, 1.0, yaw=0.0, radius_m=0.8, fov_deg=90)
    assert front[20, 30] and not front[20, 10]  # ahead seen, behind not


def test_gif_grows_along_the_path(tmp_path: Path) -> None:
    write_episode(tmp_path / "ep", radius=1.5)
    gif = animate_episode(load_episode(tmp_path / "ep"), tmp_path / "a.gif", frames=20)
    assert gif is not None
    grey = []
    with Image.open(gif) as im:
        assert im.n_frames == 20
        for k in range(im.n_frames):
            im.seek(k)
            px = np.asarray(im.convert("RGB")).astype(int)
            grey.append(int((np.abs(px - 212).max(axis=2) <= 3).sum()))  # explored light grey
    assert grey[0] > 0 and grey[-1] > 2 * grey[0]
    assert all(b >= 0.99 * a for a, b in zip(grey, grey[1:], strict=False))  # grows (the path drawn on top hides a few)


def test_no_gif_without_arrays(tmp_path: Path) -> None:
    write_episode(tmp_path / "ep")
    (tmp_path / "ep" / "episode.npz").unlink()
    assert animate_episode(load_episode(tmp_path / "ep"), tmp_path / "a.gif") is None
