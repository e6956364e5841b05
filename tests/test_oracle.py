"""The oracle reference tour on small hand-made worlds."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from external import external_world
from fakes.worlds import room
from vlmexplore.eval.oracle import greedy_set_cover, plan_oracle


def test_open_room_needs_one_viewpoint() -> None:
    r = plan_oracle(room(4.0, 4.0), (2.0, 2.0, 0.0))
    assert r.n_viewpoints == 1
    assert r.distance_m == pytest.approx(0.0)
    assert r.coverage >= 0.99


def test_larger_room_small_distance() -> None:
    r = plan_oracle(room(9.0, 6.0), (1.0, 1.0, 0.0))
    assert r.coverage >= 0.99
    assert 0.0 < r.distance_m < 9.0
    assert r.lower_bound_m <= r.distance_m + 1e-6
    assert r.n_viewpoints <= 3


def test_corridor_distance_grows_with_length() -> None:
    res = []
    for length in (12.0, 24.0):
        r = plan_oracle(room(length, 1.2), (0.6, 0.6, 0.0), spacing_m=0.5)
        assert r.coverage >= 0.99
        res.append(r)
    # in a corridor the robot must come within 5 m of the far end
    for r, length in zip(res, (12.0, 24.0), strict=True):
        assert r.distance_m == pytest.approx(length - 0.6 - 5.0, abs=1.0)
        assert r.distance_m <= r.full_tour_m + 1e-9
        assert r.mst_m <= r.full_tour_m + 0.1  # the tour starts at the true start, the MST at its cell centre
    assert res[1].distance_m > res[0].distance_m + 10.0


def test_target_controls_coverage() -> None:
    w = room(20.0, 1.2)
    lo = plan_oracle(w, (0.6, 0.6, 0.0), target=0.5)
    hi = plan_oracle(w, (0.6, 0.6, 0.0), target=0.99)
    assert lo.distance_m < hi.distance_m
    assert lo.coverage >= 0.5


def test_greedy_set_cover_picks_the_big_set_first() -> None:
    sets = [np.array([0, 1]), np.array([0, 1, 2, 3, 4]), np.array([5]), np.array([4, 5])]
    chosen, n = greedy_set_cover(sets, 6, 6)
    assert chosen[0] == 1 and n == 6 and set(chosen) == {1, 3}


def test_oracle_cli_json_and_png(tmp_path: Path) -> None:
    world = external_world("explore_bench/corridor.yaml")
    png = tmp_path / "o.png"
    out = subprocess.run([sys.executable, "-m", "vlmexplore.commands.main", "oracle", "--world", str(world), "--json",
                          "--png", str(png)], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    assert data["distance_m"] > 0 and data["coverage"] >= 0.99 and data["n_viewpoints"] >= 2
    assert png.stat().st_size > 1000
    bad = subprocess.run([sys.executable, "-m", "vlmexplore.commands.main", "oracle", "--world", str(world), "--target", "2"],
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr
