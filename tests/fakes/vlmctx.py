"""Decision contexts and configs for the VLM tests."""

from __future__ import annotations

from typing import Any

import numpy as np

from fakes.env import clean_env  # noqa: F401  (re-exported: the tests that import it from here)
from fakes.worlds import frontier
from vlmexplore.core.config import Config
from vlmexplore.core.grid import OccupancyGrid
from vlmexplore.core.ports import DecisionContext, Pose

FAKE_KEY = "sk-test-SECRET-123"
KEY_VARS = {"gemini": "GEMINI_API_KEY", "openai": "OPENAI_API_KEY", "anthropic": "ANTHROPIC_API_KEY"}
RES = 0.05


def vlm_config(provider: str, base_url: str = "", preset_paper: bool = False, **vlm: Any) -> Config:
    from vlmexplore.core.config import make_config

    cfg = make_config("paper" if preset_paper else "default")
    cfg.vlm.provider = provider
    cfg.vlm.base_url = base_url
    cfg.vlm.timeout_s = 2.0
    cfg.vlm.max_attempts = 3
    cfg.vlm.retry_delay_s = 0.01
    cfg.vlm.retry_delay_max_s = 1.0
    for k, v in vlm.items():
        setattr(cfg.vlm, k, v)
    return cfg


def frontier_image(i: int) -> np.ndarray:
    img = np.zeros((120, 160, 3), dtype=np.uint8)
    img[:, :] = (40 * i % 256, 255 - 30 * i, 90)
    img[10:20, 10 + 10 * i:20 + 10 * i] = 255
    return img


def make_ctx(step: int = 1, n: int = 3, path_d: list[float] | None = None,
             captured: list[int] | None = None) -> DecisionContext:
    data = np.full((120, 160), -1, dtype=np.int8)
    data[20:100, 20:140] = 0
    data[98:100, 20:140] = 100
    grid = OccupancyGrid(data, RES, (0.0, 0.0, 0.0))
    pose = Pose(4.0, 3.0, 0.3 * step)
    frontiers = []
    for i in range(n):
        x = 1.2 + 1.5 * i
        ys = np.arange(1.2, 2.2, RES)
        pts = np.stack([np.full_like(ys, x), ys], axis=1)
        goal = (x, 1.7)
        frontiers.append(frontier(i, goal, pts, pose=pose))
    dists = path_d if path_d is not None else [5.0 + i for i in range(n)]

    def capture(i: int) -> np.ndarray:
        if captured is not None:
            captured.append(i)
        return frontier_image(i)

    return DecisionContext(
        step=step, pose=pose, grid=grid, frontiers=frontiers,
        trajectory=np.array([[2.0, 2.0], [4.0, 3.0]]), scan_points=[(2.0, 2.0)], decision_points=[(2.0, 2.0)],
        blacklist=[], history=[], rng=np.random.default_rng(0), robot_radius_m=0.18,
        capture=capture, path_distances=lambda: list(dists))
