"""Output folders, checked before anything runs: the one rule behind every command's ``--out``.

:func:`check_out_dir` is called by ``explore``, ``bench``, ``report`` (and the ROS nodes) before
the first file is written, so that a folder that cannot be used is one line and exit code 2, not
a traceback half-way through, and so that no command overwrites files it did not write:

- the path must be a folder, or not exist yet (then its nearest existing parent must be a folder);
  a file, a device or a pipe is refused;
- the folder (or that parent) must be writable: a probe file is created there and removed;
- an existing folder that is not empty is used only when it already holds this kind of output
  (``kind``, below) or with ``force``. For ``"episode"`` a folder holding ``result.json`` is an
  earlier episode, and any other non-empty folder holds someone else's files: both need
  ``force``. For ``"bench"`` and ``"report"`` a folder holding episode folders or an earlier report
  is reused as it is (a bench resumes there, a report is written again); any other non-empty folder
  needs ``force``.

Nothing is created: the folder itself is made by whoever writes the first file. With ``force``,
``explore`` then calls :func:`clear_episode`, which removes what an earlier episode wrote there
(:data:`EPISODE_FILES` and the ``vlm/`` record, :data:`EPISODE_RECORD`) and nothing else, so the new
episode's folder never mixes with the old one's. Wrap the run in
:func:`removed_on_user_error` so that a bad input found after the folder was made (a provider
that cannot be built, a start in a wall) leaves no folder behind.
"""

from __future__ import annotations

import fnmatch
import os
import shutil
import stat
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Literal

from vlmexplore.core.errors import UserError
from vlmexplore.util.text import clip

OutKind = Literal["episode", "bench", "report"]

# files an earlier report leaves in its folder (a bench folder holds them too)
REPORT_FILES = ("results.csv", "table.md", "report.html")
_SHOW = 3  # names listed in a message

# what an episode writes at the top of its folder (runner/writer.py, runner/record.py, the bench's
# labels and error, the ROS node's markers) ...
EPISODE_FILES = ("config.yaml", "trajectory.csv", "coverage.csv", "episode.npz", "map.png", "result.json",
                 "decisions.jsonl", "decisions.jsonl.partial", "bench.json", "error.txt", "markers.jsonl")
# ... and below it: the VLM's record (vlm/record.py, selectors/vlm.py, draw/strip.py)
EPISODE_RECORD = ("vlm/exchanges.jsonl", "vlm/summary.json", "vlm/[0-9][0-9][0-9][0-9]_request.json",
                  "vlm/images/[0-9][0-9][0-9][0-9]_*.png", "vlm/images/decision_[0-9][0-9][0-9][0-9]_strip.jpg")


class OutDirError(UserError):
    """An output folder that cannot be used (one line for the user)."""


def _shown(path: Path) -> str:
    return clip(str(path), 100).strip("'\"")


def _nearest_existing(path: Path) -> Path:
    for parent in (path, *path.parents):
        try:
            os.stat(parent)
            return parent
        except (FileNotFoundError, NotADirectoryError):  # missing, or below a file: look higher
            continue
        except OSError:
            return parent  # a loop, a name too long, no permission: reported by the caller's stat
    return Path(".")


def _probe(folder: Path, flag: str, target: Path) -> None:
    """Create and remove a file in ``folder``; a failure is an OutDirError naming ``target``."""
    try:
        fd, name = tempfile.mkstemp(prefix=".vlmexplore-probe-", dir=folder)
    except OSError as exc:
        where = "" if folder == target else f" (in {_shown(folder)})"
        raise OutDirError(
            f"{flag} {_shown(target)}: cannot write there{where}: {exc.strerror or exc.__class__.__name__}"
        ) from None
    os.close(fd)
    try:
        os.unlink(name)
    except OSError:
        pass


def _holds_episodes(folder: Path, max_entries: int = 20_000) -> bool:
    """Whether an episode folder (one holding result.json) lies anywhere under ``folder``; the walk
    stops after ``max_entries`` entries (a huge folder is then taken as not holding any)."""
    seen = 0
    for here, dirs, files in os.walk(folder):
        if "result.json" in files and Path(here) != folder:
            return True
        seen += len(dirs) + len(files)
        if seen > max_entries:
            return False
    return False


def check_out_dir(
    path: str | Path, *, flag: str = "--out", force: bool = False, kind: OutKind = "episode"
) -> Path:
    """``path`` as an output folder that may be written (see the module docstring); raises
    :class:`OutDirError` with a one-line reason otherwise. Returns the path, unchanged."""
    out = Path(path).expanduser()
    shown = _shown(out)
    if not str(path).strip():
        raise OutDirError(f"{flag} is empty; give a folder")
    try:
        st = os.stat(out)
    except (FileNotFoundError, NotADirectoryError):
        st = None
    except (OSError, ValueError) as exc:  # a name too long, a NUL byte, a loop of symlinks, no permission
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else "not a usable path"
        raise OutDirError(f"{flag} {shown}: {reason}") from None

    if st is None:
        parent = _nearest_existing(out)
        try:
            pst = os.stat(parent)
        except (OSError, ValueError) as exc:
            reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else "not a usable path"
            raise OutDirError(f"{flag} {shown}: {reason}") from None
        if not stat.S_ISDIR(pst.st_mode):
            raise OutDirError(f"{flag} {shown}: {_shown(parent)} is a file, not a folder")
        _probe(parent, flag, out)
        return out

    if stat.S_ISREG(st.st_mode):
        raise OutDirError(f"{flag} {shown} is a file; give a folder (new or empty)")
    if not stat.S_ISDIR(st.st_mode):
        raise OutDirError(f"{flag} {shown} is a device or a pipe, not a folder")
    try:
        names = sorted(p.name for p in out.iterdir())
    except OSError as exc:
        raise OutDirError(f"{flag} {shown}: cannot list the folder: {exc.strerror or exc}") from None
    if names and not force:
        listed = ", ".join(names[:_SHOW]) + (f" and {len(names) - _SHOW} more" if len(names) > _SHOW else "")
        if kind == "episode":
            if "result.json" in names:
                raise OutDirError(
                    f"{flag} {shown} already holds an episode (result.json); choose another folder or pass --force"
                )
            raise OutDirError(
                f"{flag} {shown} is not empty (it holds {listed}); choose a new or empty folder, or pass "
                "--force to write the episode's files there"
            )
        if not (set(REPORT_FILES) & set(names)) and not _holds_episodes(out):
            what = "bench" if kind == "bench" else "report"
            raise OutDirError(
                f"{flag} {shown} is not empty and holds no episodes or report (it holds {listed}); choose a new "
                f"folder, or pass --force to write the {what} there"
            )
    _probe(out, flag, out)
    return out


def _ours(rel: str) -> bool:
    """Whether ``rel`` (a path inside an episode folder, with /) is a file an episode writes, or the
    temp file of one (``.map.png.k3j2``, left by a killed write)."""
    folder, _, name = rel.rpartition("/")
    if not folder and name in EPISODE_FILES:
        return True
    if not folder and name.startswith(".") and any(name.startswith(f".{f}.") for f in EPISODE_FILES):
        return True
    return any(fnmatch.fnmatchcase(rel, pattern) for pattern in EPISODE_RECORD)


def clear_episode(path: str | Path) -> int:
    """Remove from folder ``path`` the files an episode writes (see the module docstring) and the
    folders of the VLM record they leave empty; a user's other files stay. Returns how many files
    were removed; a file that cannot be removed is an :class:`OutDirError`."""
    out = Path(path).expanduser()
    if not out.is_dir():
        return 0
    removed = 0
    for here, _dirs, files in os.walk(out, topdown=False):
        rel_dir = Path(here).relative_to(out).as_posix()
        for name in files:
            rel = name if rel_dir == "." else f"{rel_dir}/{name}"
            if not _ours(rel):
                continue
            try:
                os.unlink(os.path.join(here, name))
            except FileNotFoundError:
                continue
            except OSError as exc:
                raise OutDirError(f"--force: cannot remove {_shown(out / rel)} of the earlier episode: "
                                  f"{exc.strerror or exc}") from None
            removed += 1
        if rel_dir in ("vlm", "vlm/images"):
            try:
                os.rmdir(here)  # only when empty: a user's file in it keeps it
            except OSError:
                pass
    return removed


@contextmanager
def removed_on_user_error(path: str | Path, begun: str = "config.yaml") -> Iterator[None]:
    """Run the block; if it raises a :class:`UserError`, or is interrupted (Ctrl-C, SIGTERM) before
    ``path`` holds ``begun`` (the first file of an episode), remove the folders it made for ``path``.

    Only folders that did not exist when the block began are removed (``path`` and any parents
    made with it), so nothing a user had before is touched."""
    out = Path(path).expanduser().absolute()
    existing = _nearest_existing(out)
    made = (
        None if existing == out else out.relative_to(existing).parts[0] if _is_inside(out, existing) else None
    )
    try:
        yield
    except UserError:
        if made is not None:
            shutil.rmtree(existing / made, ignore_errors=True)
        raise
    except KeyboardInterrupt:
        if made is not None and not (out / begun).exists():
            shutil.rmtree(existing / made, ignore_errors=True)
        raise


def _is_inside(path: Path, folder: Path) -> bool:
    try:
        path.relative_to(folder)
    except ValueError:
        return False
    return True
