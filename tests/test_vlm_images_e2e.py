"""End-to-end: every frontier image a VLM was sent during an episode on a furnished building with
unlit rooms (`explore --selector vlm` against a fake server): none is mostly black, and the unlit
rooms were among them, dim."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from fakes.servers import FakeVlmServer, text
from fakes.vlmctx import FAKE_KEY
from vlmexplore.commands.main import main

WORLD = "generated:office:5:30x20"  # unlit rooms among furnished offices


def test_no_frontier_image_sent_is_black(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("OPENAI_API_KEY", FAKE_KEY)
    out = tmp_path / "run"
    with FakeVlmServer(lambda req: text("0\nThe first one.")) as srv:
        rc = main(["explore", "--world", WORLD, "--selector", "vlm", "--vlm-provider", "openai",
                   "--vlm-base-url", srv.url("openai"), "--set", "limits.max_distance_m=150", "--out", str(out),
                   "--quiet"])
    assert rc == 0
    images = sorted((out / "vlm" / "images").glob("*_frontier_*.png"))
    assert len(images) >= 40
    pixels = [np.asarray(Image.open(p).convert("RGB")) for p in images]
    black = [p.name for p, a in zip(images, pixels, strict=True) if np.mean(a.max(axis=2) < 20) > 0.9]
    assert not black  # every goal was reachable: nothing it showed is black
    assert sum(a.mean() < 60 for a in pixels) >= 3  # some looked into unlit rooms: dim, not black
