"""The repo stays ruff- and mypy-clean (both are configured in pyproject.toml)."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("tool,args", [("ruff", ["check", "src", "tests", "benchmarks"]), ("mypy", [])])
def test_tool_is_clean(tool, args):
    if shutil.which(tool) is None and tool != "mypy":
        pytest.skip(f"{tool} is not installed")
    cmd = [sys.executable, "-m", tool, *args]
    p = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)
    if p.returncode != 0 and "No module named" in p.stderr:
        pytest.skip(f"{tool} is not installed")
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-2000:]
