"""Same seed and config, same episode: byte for byte, on an idle machine and on a loaded one.

Every limit but the wall-time one is checked on robot time at every ``stop()`` call; the progress
display is throttled on wall time but only reads the robot. A "loaded" machine is simulated by a
``time.perf_counter`` that runs fast (each call looks like 50 ms more went by), so the display
fires at other robot times than on an idle machine. The wall-time limit is the one rule that
depends on the machine; it is set out of reach here.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import pytest

from vlmexplore.runner.episode import EpisodeSpec, run_episode

WALL_FIELDS = ("wall_time_s", "realtime_factor", "cpu_time_s")  # machine-dependent by definition
FILES = ("trajectory.csv", "coverage.csv", "decisions.jsonl")


class Recorder:
    """A progress display that remembers the robot times it was shown."""

    def __init__(self) -> None:
        self.times: list[float] = []

    def update(self, coverage: float | None, distance_m: float, sim_time_s: float) -> None:
        self.times.append(sim_time_s)

    def close(self) -> None:
        pass


def run(spec: EpisodeSpec, out: Path) -> tuple[dict[str, Any], dict[str, bytes], list[float]]:
    shown = Recorder()
    run_episode(spec, out, progress=shown)
    result = json.loads((out / "result.json").read_text())
    for k in WALL_FIELDS:
        result.pop(k, None)
    return result, {name: (out / name).read_bytes() for name in FILES}, shown.times


@pytest.mark.parametrize("world,overrides,termination", [
    ("office", ["limits.stall_s=30"], "stuck"),  # coverage stalls for 30 s of robot time
    ("tb3_sandbox", [], "complete"),
])
def test_same_seed_same_episode_idle_or_loaded(world: str, overrides: list[str], termination: str,
                                               tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    spec = EpisodeSpec(world=world, seed=0, overrides=[*overrides, "limits.max_wall_time_s=1e6"])
    idle = run(spec, tmp_path / "idle")
    again = run(spec, tmp_path / "again")

    real = time.perf_counter
    calls = [0]

    def loaded() -> float:
        calls[0] += 1
        return real() + 0.05 * calls[0]

    monkeypatch.setattr(time, "perf_counter", loaded)
    busy = run(spec, tmp_path / "loaded")
    monkeypatch.undo()

    assert idle[0]["termination"] == termination
    for other in (again, busy):
        assert other[0] == idle[0]
        for name in FILES:
            assert other[1][name] == idle[1][name], name
    assert (tmp_path / "idle" / "trajectory.csv").read_bytes() == (tmp_path / "loaded" / "trajectory.csv").read_bytes()
    # the display did fire at other robot times on the loaded machine: it has no say in the episode
    assert busy[2] != idle[2] and len(busy[2]) > len(idle[2])
