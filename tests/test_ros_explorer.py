"""The live runner's episode pieces, without ROS: its stall measure and the files it writes
(through the runner's episode writer, as the simulator's episodes)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from vlmexplore.core.grid import FREE, OCCUPIED, UNKNOWN, OccupancyGrid
from vlmexplore.core.ports import Pose
from vlmexplore.ros.recorder import RosRecorder
from vlmexplore.runner.live import KnownArea, LiveRun, RunSpec, write_live_outputs
from vlmexplore.runner.writer import EpisodeWriter


def grid(free_cells: int) -> OccupancyGrid:
    data = np.full((20, 20), UNKNOWN, dtype=np.int8)
    data.ravel()[:free_cells] = FREE
    data[-1, :] = OCCUPIED
    return OccupancyGrid(data, 0.1, (0.0, 0.0))


class FakeRosRobot:
    def __init__(self) -> None:
        self.maps = 0
        self.grid: OccupancyGrid | None = None
        self.goals_sent = 3
        self.goals_rejected = 1
        self.goals_aborted = 0
        self.rows = [(0.0, 1.0, 2.0, 0.0), (1.5, 1.25, 2.0, 0.125)]

    def set_map(self, g: OccupancyGrid) -> None:
        self.grid, self.maps = g, self.maps + 1

    def map_count(self) -> int:
        return self.maps

    def last_map(self) -> OccupancyGrid | None:
        return self.grid

    def trajectory_rows(self) -> list[tuple[float, float, float, float]]:
        return list(self.rows)

    def odometer(self) -> float:
        return 0.25


def test_known_area_is_the_free_area_of_the_latest_map() -> None:
    robot = FakeRosRobot()
    area = KnownArea(robot)
    assert area() == 0.0
    robot.set_map(grid(50))
    assert area() == pytest.approx(0.5)
    robot.grid = grid(80)  # the same map message (count unchanged): the cached value stands
    assert area() == pytest.approx(0.5)
    robot.set_map(grid(80))
    assert area() == pytest.approx(0.8)


def test_a_ros_episode_writes_the_simulators_files(tmp_path: Path) -> None:
    robot = FakeRosRobot()
    robot.set_map(grid(100))
    rec = RosRecorder(out_dir=tmp_path)
    rec.open()
    rec.close()
    spec = RunSpec(selector="nearest", preset="default", seed=4)
    run = LiveRun(spec, spec.config(), tmp_path, node=None, node_name="n", params={})  # type: ignore[arg-type]
    write_live_outputs(EpisodeWriter(tmp_path), robot, rec, Pose(1.0, 2.0, 0.0), "rejected", None, 2.0, None, run)
    assert (tmp_path / "trajectory.csv").read_text() == "t,x,y,yaw\n0.0000,1.0000,2.0000,0.0000\n1.5000,1.2500,2.0000,0.1250\n"
    assert (tmp_path / "map.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    res = json.loads((tmp_path / "result.json").read_text())
    assert res["termination"] == "rejected" and res["status"] == "ok" and res["coverage"] is None
    assert res["known_free_m2"] == pytest.approx(1.0) and res["final_pose"] == [1.25, 2.0, 0.125] and res["seed"] == 4
    assert not list(tmp_path.glob(".*"))  # atomic: no temp file left
