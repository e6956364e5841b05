"""All-or-nothing file writes: a reader sees the old file or the whole new one, never a torn one.

- :func:`atomic_write`: the data goes to a temporary file in the destination's folder, which is
  then renamed over the destination (``os.replace``, atomic on POSIX and Windows). A failed write
  leaves no temp file and the destination as it was.
- :class:`LineFile`: a file written line by line while a run goes on (``decisions.jsonl``): the
  lines go to ``NAME.partial``, flushed one by one, and :meth:`LineFile.commit` renames it to
  ``NAME`` when the run ends. A run killed on the way leaves only the ``.partial`` file, which no
  reader takes for the finished one.
- A write that fails for want of space or permission raises :class:`WriteError`, an ``OSError``
  whose text is one line naming the file (``cannot write runs/x/map.png: No space left on
  device``); :func:`storage_failure` gives that line for any such ``OSError``, so that the command
  line prints it instead of a traceback.
"""

from __future__ import annotations

import errno
import os
import tempfile
from pathlib import Path
from typing import IO

PARTIAL_SUFFIX = ".partial"
# errors of the storage, not of the program: full, over quota, over the file-size limit, read-only,
# an I/O error, no permission, something else in the way (a file where a folder goes, or the reverse)
STORAGE_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EROFS, errno.EIO, errno.EACCES,
                            errno.EPERM, errno.EEXIST, errno.ENOTDIR, errno.EISDIR})


def shown_path(path: object, limit: int = 120) -> str:
    """A path for a one-line message: control characters replaced, a long one cut at the front
    (the file's own name is what matters)."""
    text = "".join(c if c.isprintable() else "?" for c in str(path))
    return text if len(text) <= limit else "..." + text[-(limit - 3):]


class WriteError(OSError):
    """A file could not be written; ``str()`` is one line naming it."""

    def __str__(self) -> str:
        return f"cannot write {shown_path(self.filename)}: {self.strerror or 'write failed'}"


def write_error(exc: OSError, path: str | Path) -> WriteError:
    """``exc`` as a :class:`WriteError` about ``path`` (itself when it already is one)."""
    if isinstance(exc, WriteError):
        return exc
    return WriteError(exc.errno or errno.EIO, exc.strerror or str(exc), str(path))


def storage_failure(exc: BaseException) -> str | None:
    """The one-line message for a failed write (a :class:`WriteError`, or an ``OSError`` of the
    storage, :data:`STORAGE_ERRNOS`); None for any other error."""
    if isinstance(exc, WriteError):
        return str(exc)
    if isinstance(exc, OSError) and exc.errno in STORAGE_ERRNOS:
        where = shown_path(exc.filename) if exc.filename else "the output"  # no name: a stream (stdout)
        return f"cannot write {where}: {exc.strerror or exc}"
    return None


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def atomic_write(path: str | Path, data: bytes | str, make_parents: bool = True) -> None:
    """Write ``data`` (text is UTF-8 encoded) to ``path`` atomically, creating its parent folders
    unless ``make_parents`` is False; a failure raises :class:`WriteError`."""
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    try:
        if make_parents:
            folder.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=folder)
    except OSError as exc:
        raise write_error(exc, path) from None
    try:
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; a result file gets the usual mode
        with os.fdopen(fd, "wb") as fh:
            fh.write(data.encode("utf-8") if isinstance(data, str) else data)
        os.replace(tmp, path)
    except BaseException as exc:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        if isinstance(exc, OSError):
            raise write_error(exc, path) from None
        raise


class LineFile:
    """Lines appended while a run goes on, the file named ``path`` only once :meth:`commit` is
    called (see the module docstring)."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.partial = self.path.with_name(self.path.name + PARTIAL_SUFFIX)
        self._fh: IO[str] | None = None
        self.failed = False  # a write failed: the partial file may end in a torn line
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._fh = self.partial.open("w", encoding="utf-8")
        except OSError as exc:
            raise write_error(exc, self.partial) from None

    def write_line(self, line: str) -> None:
        """Append ``line`` (a newline is added) and flush it; raises :class:`WriteError`."""
        if self._fh is None:
            return
        try:
            self._fh.write(line + "\n")
            self._fh.flush()
        except OSError as exc:
            self.failed = True
            raise write_error(exc, self.path) from None

    def _close(self) -> None:
        fh, self._fh = self._fh, None
        if fh is not None:
            try:
                fh.close()
            except OSError:  # the flush of a failed write: the file stays partial
                self.failed = True

    def commit(self) -> None:
        """Close the file and give it its name, unless a write failed (then the ``.partial`` file
        stays, and no reader takes it for a whole one)."""
        self._close()
        if self.failed or not self.partial.exists():
            return
        try:
            os.replace(self.partial, self.path)
        except OSError as exc:
            raise write_error(exc, self.path) from None
