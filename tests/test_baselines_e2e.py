"""Every baseline ends a small real world through the real command, without a crash or an endless loop."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from external import external_world


@pytest.mark.slow
@pytest.mark.parametrize(
    ("method", "extra", "min_coverage"),
    [
        ("explore_lite", [], 0.85),
        ("tour", [], 0.85),
        ("nbv", [], 0.85),
        # the OpenCV detector alone may stop at once on this map: the moment centroids of curved
        # frontiers fall in known free space and the filter drops them (docs/baselines.md)
        ("nbv", ["--set", "nbv.rrt_detectors=false"], 0.0),
    ],
)
def test_method_ends_a_real_world(method: str, extra: list[str], min_coverage: float, tmp_path: Path) -> None:
    world = external_world("explore_bench/room.yaml")
    out = tmp_path / method
    proc = subprocess.run(
        [sys.executable, "-m", "vlmexplore.commands.main", "explore", "--method", method, "--world", str(world),
         "--out", str(out), "--max-distance", "400", "--quiet", *extra],
        capture_output=True, text=True, timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    result = json.loads((out / "result.json").read_text())
    assert result["termination"] == "no_frontiers"  # the baseline's own stop rule
    assert result["coverage"] >= min_coverage
    assert 0 <= result["distance_m"] < 400
    lines = [json.loads(x) for x in (out / "decisions.jsonl").read_text().splitlines()]
    decisions = [x for x in lines if "decision" in x]
    assert len(decisions) == result["decisions"]
    assert all(d["method"] == method for d in decisions)
    if min_coverage > 0:
        assert decisions
    assert any(x.get("event") == "stop" for x in lines)  # the method's own stopping rule fired
    assert (out / "map.png").stat().st_size > 1000


@pytest.mark.slow
@pytest.mark.parametrize(
    ("method", "world", "seed"),
    [
        # on the SLAM map its doorway frontiers pass the size filter: 87 % ("no frontier left") before
        ("explore_lite", "generated:office:2030:20x13", 6),
        # the RRT detectors beside the OpenCV one: 75 % after 35 m ("no frontier point left") before
        ("nbv", "generated:large:2022:15x10", 1),
    ],
)
def test_baseline_explores_a_generated_building(method: str, world: str, seed: int, tmp_path: Path) -> None:
    from vlmexplore.runner.episode import EpisodeSpec, run_episode

    result = run_episode(EpisodeSpec(world=world, method=method, seed=seed), tmp_path)
    assert result["termination"] == "no_frontiers", result["termination"]
    assert result["coverage"] >= 0.9
    lines = [json.loads(x) for x in (tmp_path / "decisions.jsonl").read_text().splitlines()]
    assert any(x.get("event") == "stop" and x.get("method") == method for x in lines)
