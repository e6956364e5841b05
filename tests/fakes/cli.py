"""Running the real CLI in-process from a test, and checking that a mistake is one clear line."""

from __future__ import annotations

import pytest

from vlmexplore.commands.main import main


def cli(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    """``vlmexplore ARGS``: (exit code, stdout, stderr)."""
    try:
        rc = main(list(args))
    except SystemExit as exc:  # argparse's own exits (usage errors, --help)
        rc = int(exc.code or 0)
    out, err = capsys.readouterr()
    return rc, out, err


def one_line_error(capsys: pytest.CaptureFixture[str], *args: str) -> str:
    """Runs ``vlmexplore ARGS`` and checks it failed with exit 2 and one stderr line, no traceback."""
    rc, _, err = cli(capsys, *args)
    assert "Traceback" not in err, err[-2000:]
    lines = err.strip().splitlines()
    assert rc == 2, (rc, err[-2000:])
    assert len(lines) == 1, lines[:5]
    return lines[0]
