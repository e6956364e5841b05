"""Third-party data that some tests read when it is there, and skip cleanly without.

- ``VLMEXPLORE_WORLDS_DIR``: a folder of map files that the package does not bundle (their licences
  do not allow it, or they are large), one sub-folder per source: ``explore_bench/`` (the
  efc-robot/Explore-Bench blueprints, ``corridor.yaml``, ``room.yaml``, ... each beside its
  ``.pgm``), ``stage/``, ``houseexpo/*.json``, ``nav2/``, ... Every map_server YAML under it is
  checked against map_server's rules.
- ``VLMEXPLORE_PAPER_DIR``: a folder holding the paper's text (``*.txt``).

Example: ``VLMEXPLORE_WORLDS_DIR=~/maps python -m pytest tests/test_worlds_map_server.py``.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

WORLDS_ENV = "VLMEXPLORE_WORLDS_DIR"
PAPER_ENV = "VLMEXPLORE_PAPER_DIR"


def _folder(env: str) -> Path | None:
    value = os.environ.get(env, "").strip()
    if not value:
        return None
    path = Path(value).expanduser()
    return path if path.is_dir() else None


def external_worlds() -> Path | None:
    """The folder named by VLMEXPLORE_WORLDS_DIR, or None when it is unset or missing."""
    return _folder(WORLDS_ENV)


def external_world(relative: str) -> Path:
    """``relative`` under VLMEXPLORE_WORLDS_DIR; skips the calling test when it is not there."""
    root = external_worlds()
    if root is None or not (root / relative).exists():
        pytest.skip(f"needs {relative} under ${WORLDS_ENV} (third-party maps, not bundled)")
    return root / relative


def paper_dir() -> Path | None:
    """The folder named by VLMEXPLORE_PAPER_DIR, or None."""
    return _folder(PAPER_ENV)
