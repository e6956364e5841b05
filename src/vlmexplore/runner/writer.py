"""The files of an episode folder, each written atomically (temp file, then rename).

One writer for the simulator's runner and the ROS node:

- ``config.yaml``: what was run (world, method, selector, seed, start, the whole config);
- ``trajectory.csv``: ``t,x,y,yaw`` (robot time, map frame);
- ``coverage.csv``: ``distance_m,coverage`` (simulator only: coverage needs the ground truth);
- ``episode.npz``: the world, revealed, navigable and mapped grids (simulator only);
- ``map.png``: the final map with the path, scan points, frontiers, decision points and blacklist;
- ``result.json``: the numbers, written last, so that a folder with it holds a whole episode.

``decisions.jsonl`` is streamed by the recorder (:mod:`vlmexplore.runner.record`) while the
episode runs. Floats are rounded to 6 decimals in JSON/YAML and 4 (5 for coverage) in the CSVs,
so that the same episode writes the same bytes. No API key reaches a file: ``config.yaml`` and
``result.json`` go through :func:`vlmexplore.util.redact.redact` (the key variables' values, and
credentials inside any URL such as ``vlm.base_url``).
"""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from vlmexplore.core.grid import OccupancyGrid
from vlmexplore.core.ports import Pose
from vlmexplore.runner.record import EpisodeRecorder
from vlmexplore.util.atomic import atomic_write
from vlmexplore.util.jsonsafe import jsonable
from vlmexplore.util.redact import env_secrets, redact


def csv_text(header: Sequence[str], rows: Sequence[Sequence[float]], digits: int = 4) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for r in rows:
        w.writerow([f"{v:.{digits}f}" for v in r])
    return buf.getvalue()


class EpisodeWriter:
    """Writes the files of one episode folder (see the module docstring)."""

    def __init__(self, out_dir: Path, secrets: Sequence[str] | None = None) -> None:
        self.out_dir = Path(out_dir)
        self.secrets = env_secrets() if secrets is None else list(secrets)

    def _write(self, name: str, data: bytes | str) -> None:
        atomic_write(self.out_dir / name, data)

    def config(self, run_config: dict[str, Any]) -> None:
        self._write("config.yaml", yaml.safe_dump(redact(jsonable(run_config), self.secrets), sort_keys=False))

    def trajectory(self, rows: Sequence[Sequence[float]]) -> None:
        self._write("trajectory.csv", csv_text(["t", "x", "y", "yaw"], rows))

    def coverage(self, rows: Sequence[Sequence[float]]) -> None:
        self._write("coverage.csv", csv_text(["distance_m", "coverage"], rows, 5))

    def arrays(self, **arrays: Any) -> None:
        buf = io.BytesIO()
        np.savez_compressed(buf, **arrays)
        self._write("episode.npz", buf.getvalue())

    def map_png(self, grid: OccupancyGrid, pose: Pose, rows: Sequence[Sequence[float]], rec: EpisodeRecorder) -> None:
        """The annotated final map with its legend: ``rows`` is the trajectory (``t, x, y, yaw``)."""
        from vlmexplore.draw.annotate import encode_png, final_map

        xy = np.asarray([(r[1], r[2]) for r in rows], dtype=float).reshape(-1, 2)
        img = final_map(grid, pose, xy, rec.scan_points, rec.frontiers, rec.decision_points, rec.blacklist,
                        max_px=1024, reached=rec.goals_reached, failed=rec.goals_failed)
        self._write("map.png", encode_png(img))

    def result(self, result: dict[str, Any]) -> None:
        self._write("result.json", json.dumps(redact(jsonable(result), self.secrets), indent=1))
