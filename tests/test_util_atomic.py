"""All-or-nothing writes: a failed write leaves the old file, no temp file, and one line naming it."""

from __future__ import annotations

import errno
import os
from pathlib import Path

import pytest

from vlmexplore.util import atomic
from vlmexplore.util.atomic import LineFile, WriteError, atomic_write, storage_failure


def test_a_failed_rename_keeps_the_old_file_and_names_the_new_one(tmp_path: Path,
                                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    target = tmp_path / "result.json"
    target.write_text("old")

    def read_only(src: str, dst: str) -> None:
        raise OSError(errno.EROFS, os.strerror(errno.EROFS))

    monkeypatch.setattr(atomic.os, "replace", read_only)
    with pytest.raises(WriteError) as info:
        atomic_write(target, "new")
    assert str(info.value) == f"cannot write {target}: Read-only file system"
    assert info.value.errno == errno.EROFS and isinstance(info.value, OSError)
    assert target.read_text() == "old" and sorted(p.name for p in tmp_path.iterdir()) == ["result.json"]


def test_a_full_disk_mid_write_leaves_no_temp_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    real_fdopen = os.fdopen

    class Full:
        def __init__(self, fh: object) -> None:
            self.fh = fh

        def __enter__(self) -> Full:
            return self

        def __exit__(self, *exc: object) -> None:
            self.fh.close()  # type: ignore[attr-defined]

        def write(self, data: bytes) -> int:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(atomic.os, "fdopen", lambda fd, mode: Full(real_fdopen(fd, mode)))
    with pytest.raises(WriteError, match=r"cannot write .*map\.png: No space left on device$"):
        atomic_write(tmp_path / "map.png", b"\x89PNG")
    assert list(tmp_path.iterdir()) == []


def test_lines_get_their_name_only_when_whole(tmp_path: Path) -> None:
    lf = LineFile(tmp_path / "decisions.jsonl")
    lf.write_line('{"decision": 1}')
    assert not (tmp_path / "decisions.jsonl").exists()  # a reader never sees a file still being written
    assert (tmp_path / "decisions.jsonl.partial").read_text() == '{"decision": 1}\n'
    lf.commit()
    assert (tmp_path / "decisions.jsonl").read_text() == '{"decision": 1}\n'
    assert not (tmp_path / "decisions.jsonl.partial").exists()


def test_a_failed_line_keeps_the_partial_name(tmp_path: Path) -> None:
    lf = LineFile(tmp_path / "decisions.jsonl")
    lf.write_line("first")

    class Full:
        def write(self, text: str) -> int:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

        def close(self) -> None:
            pass

    lf._fh.close()  # type: ignore[union-attr]
    lf._fh = Full()  # type: ignore[assignment]  # the disk fills up
    with pytest.raises(WriteError, match="decisions.jsonl: No space left on device"):
        lf.write_line("second")
    lf.commit()
    assert not (tmp_path / "decisions.jsonl").exists() and (tmp_path / "decisions.jsonl.partial").exists()


def test_storage_failure_is_one_line_for_storage_errors_only() -> None:
    assert storage_failure(OSError(errno.ENOSPC, "No space left on device", "/x/y.csv")) == (
        "cannot write /x/y.csv: No space left on device")
    assert storage_failure(OSError(errno.EFBIG, "File too large")) == "cannot write the output: File too large"
    assert storage_failure(OSError(errno.ECONNREFUSED, "refused")) is None
    assert storage_failure(ValueError("x")) is None
    shown = str(WriteError(errno.ENOSPC, "No space left on device", "a\nb\x1b[2J" + "/d" * 100 + "/map.png"))
    assert "\n" not in shown and "\x1b" not in shown and shown.endswith("/map.png: No space left on device")
