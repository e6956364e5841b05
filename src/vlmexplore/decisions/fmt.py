"""The decision-set format (version 1).

A decision set is a folder::

    manifest.jsonl     line 1: the header; then one line per decision, in episode order
    README.md          this format, in words, and how the set was made
    prompt.txt         the prompt text every decision was sent with
    d/<id>/map.png     the annotated map exactly as sent
    d/<id>/f<i>.png    (or .jpg) the image facing frontier i
    d/<id>/grid.npz    the robot's occupancy map, frontier contours (for geometric selectors)

The header: ``{"format": "vlmexplore-decisions", "version": 1, "vlmexplore": ..., "preset": ...,
"config": {...}, "episodes": [{"episode", "world", "seed", "decisions", "coverage", "distance_m"}],
"image_format": "png" | "jpeg", "made_with": {...}}``.

A decision line: ``id``, ``episode`` (decisions of one episode are consecutive and in order, so a
chat can be replayed as in a run), ``order`` (0.. within the episode), ``step`` (the decision
number in the episode), ``kind``, ``pose``, ``candidates`` ([{index, goal, size, distance_m}]),
``path_distances`` (metres on the robot's map), ``cost_m`` (each candidate's continuation distance
to the rollout's coverage level), ``regret_m`` (cost minus the best), ``best`` (index of regret 0),
``level``, ``chosen`` (what the recorded robot did: the rollout's choice) and ``outcome`` (how that
navigation ended, told to the chat before the next decision), ``files`` (relative paths).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from vlmexplore.core.errors import UserError

FORMAT = "vlmexplore-decisions"
VERSION = 1
MANIFEST = "manifest.jsonl"
MAX_MANIFEST_BYTES = 64 * 1024 * 1024
BEST_WITHIN_M = 0.5  # a choice within this of the best counts as a best choice


class DecisionSetError(UserError):
    pass


@dataclass
class DecisionSet:
    root: Path
    header: dict[str, Any]
    decisions: list[dict[str, Any]]

    @property
    def prompt(self) -> str:
        return (self.root / "prompt.txt").read_text(encoding="utf-8")

    def episodes(self) -> list[list[dict[str, Any]]]:
        """Decisions grouped by episode, each group in order."""
        groups: dict[str, list[dict[str, Any]]] = {}
        for d in self.decisions:
            groups.setdefault(d["episode"], []).append(d)
        return [sorted(g, key=lambda d: d["order"]) for g in groups.values()]

    def image(self, d: dict[str, Any], name: str) -> np.ndarray:
        import cv2

        path = self.root / d["files"][name]
        raw = np.fromfile(path, dtype=np.uint8)
        img = cv2.imdecode(raw, cv2.IMREAD_COLOR)
        if img is None:
            raise DecisionSetError(f"decision {d['id']}: cannot decode {path.name}")
        return np.ascontiguousarray(img[:, :, ::-1])

    def grid(self, d: dict[str, Any]) -> dict[str, np.ndarray]:
        with np.load(self.root / d["files"]["grid"]) as z:
            return {k: z[k] for k in z.files}


def builtin_set() -> Path:
    """The small set shipped in the package (catalogue worlds)."""
    return Path(str(resources.files("vlmexplore").joinpath("data/decisions/builtin")))


def read_set(path: str | Path) -> DecisionSet:
    """Read and check a decision set; every problem is one line."""
    root = Path(path)
    if not root.is_dir():
        raise DecisionSetError(f"decision set {root}: not a folder (make one with `vlmexplore decisions make`)")
    man = root / MANIFEST
    if not man.is_file():
        raise DecisionSetError(f"decision set {root}: no {MANIFEST}")
    if man.stat().st_size > MAX_MANIFEST_BYTES:
        raise DecisionSetError(f"decision set {root}: {MANIFEST} is over {MAX_MANIFEST_BYTES >> 20} MB")
    lines = man.read_text(encoding="utf-8", errors="replace").splitlines()
    try:
        rows = [json.loads(line) for line in lines if line.strip()]
    except json.JSONDecodeError as exc:
        raise DecisionSetError(f"decision set {root}: {MANIFEST} is not JSON Lines ({exc.msg}, line {exc.lineno})") from None
    if not rows or not isinstance(rows[0], dict) or rows[0].get("format") != FORMAT:
        raise DecisionSetError(f"decision set {root}: {MANIFEST} does not start with a {FORMAT} header")
    header = rows[0]
    version = header.get("version")
    if version != VERSION:
        raise DecisionSetError(f"decision set {root} has format version {version!r}; this vlmexplore reads "
                               f"version {VERSION}: remake it with `vlmexplore decisions make`")
    decisions = rows[1:]
    need = ("id", "episode", "order", "candidates", "cost_m", "regret_m", "files")
    for i, d in enumerate(decisions):
        missing = [k for k in need if not isinstance(d, dict) or k not in d]
        if missing:
            raise DecisionSetError(f"decision set {root}: line {i + 2} lacks {', '.join(missing)}")
        n = len(d["candidates"])
        if n < 2 or len(d["regret_m"]) != n or len(d["cost_m"]) != n:
            raise DecisionSetError(f"decision set {root}: decision {d['id']} has inconsistent candidates")
    if not (root / "prompt.txt").is_file():
        raise DecisionSetError(f"decision set {root}: no prompt.txt")
    return DecisionSet(root, header, decisions)


README = """# A vlmexplore decision set (format {fmt} version {version})

Every decision point of {n_ep} exploration episodes, as a vision-language model would have been
asked it, with how good each answer would have been, in metres. Made with
`vlmexplore decisions make` (vlmexplore {vv}), preset `{preset}`.

Episodes (world, seed):
{episodes}

## Files
- `manifest.jsonl`: line 1 the header (format, version, config, episodes); then one line per
  decision, in episode order.
- `prompt.txt`: the prompt text of every decision.
- `d/<id>/map.png`: the annotated top-down map exactly as sent; `d/<id>/f<i>.{ext}`: the image
  facing frontier i; `d/<id>/grid.npz`: the robot's occupancy map and frontier contours.

## What a decision line holds
`candidates` (index, goal, size, distance), `path_distances` (metres on the robot's map),
`cost_m` (the distance a copy of the episode drove, after taking that candidate and then always the
nearest frontier, until coverage reached `level`), `regret_m` (cost minus the best cost), `best`,
`chosen` and `outcome` (what the recorded robot did and how it ended: the chat is told this before
the next decision).

## The off-policy limit
The episodes followed the rollout reference's choices. When a model chooses otherwise, the next
decision still comes from the recorded robot's path, and the chat is told what that robot did.
Regret measures one decision at a time against the rollout's continuation, not a whole episode of
the model's own choices.
"""
