"""Reading a folder that came from someone else (a decision set, a VLM record), as data only.

:class:`UntrustedFolder` is the one reader for such folders. Every name it is given comes from
the folder's own files, so it is checked before anything opens it:

- relative, with no ``..`` part, no backslash, no NUL, and no symlink on the way that leaves the
  folder (the resolved path must lie inside the resolved root);
- a regular file (``os.stat`` before the open: a FIFO never blocks, a device is never read), of at
  most a stated size, read with that cap even when it grows meanwhile;
- JSON Lines read with a cap on bytes, on line length and on nesting depth, each problem naming
  the file and the line;
- images decoded only after their header says they have at most a stated number of pixels;
- LZMA blobs decompressed to exactly the length the manifest promised, never more.

Every problem raises the caller's error class (a :class:`~vlmexplore.core.errors.UserError`: one
line, exit 2) with a message that names the file and, where there is one, the line and the field,
and never echoes the file's contents.
"""

from __future__ import annotations

import io
import json
import lzma
import math
import os
from pathlib import Path, PurePosixPath
from typing import Any

import numpy as np

from vlmexplore.util.files import check_regular_file, read_bytes_capped
from vlmexplore.util.text import clip

MAX_JSON_DEPTH = 64
MAX_LINE_BYTES = 4 * 1024 * 1024
MAX_IMAGE_PIXELS = 4096 * 4096


def json_depth(value: Any, limit: int = MAX_JSON_DEPTH) -> int:
    """Nesting depth of a parsed JSON value, counting up to ``limit + 1`` (iterative: no recursion)."""
    deepest = 0
    stack: list[tuple[Any, int]] = [(value, 1)]
    while stack:
        v, d = stack.pop()
        if isinstance(v, dict | list):
            deepest = max(deepest, d)
            if deepest > limit:
                return deepest
            stack.extend((x, d + 1) for x in (v.values() if isinstance(v, dict) else v))
    return deepest


class UntrustedFolder:
    """Files of ``root`` named by the folder's own data (see the module docstring)."""

    def __init__(self, root: str | os.PathLike[str], what: str, error: type[Exception]) -> None:
        self.root = Path(root)
        self.what = what  # e.g. "decision set my_set"
        self.error = error
        try:
            self._real = self.root.resolve(strict=True)
        except (OSError, RuntimeError):
            raise error(f"{what}: not found") from None
        if not self._real.is_dir():
            raise error(f"{what}: not a folder")

    def fail(self, message: str) -> Exception:
        return self.error(f"{self.what}: {message}")

    def path(self, rel: Any, field: str = "path") -> Path:
        """The checked path of ``rel``, a name taken from the folder's data (``field`` names it in errors)."""
        if not isinstance(rel, str) or not rel or len(rel) > 512:
            raise self.fail(f"{field} must be a relative path (a non-empty string), got {type(rel).__name__}")
        if "\\" in rel or "\x00" in rel or any(ord(c) < 32 for c in rel):
            raise self.fail(f"{field} {clip(repr(rel), 80)} holds characters a path in a set may not hold")
        pure = PurePosixPath(rel)
        if pure.is_absolute() or rel.startswith("~"):
            raise self.fail(f"{field} {clip(repr(rel), 80)} is absolute; paths in a set are relative to it")
        if any(part in ("..", "") for part in rel.split("/")) or ".." in pure.parts:
            raise self.fail(f"{field} {clip(repr(rel), 80)} leaves the folder")
        full = self.root / pure
        try:
            real = full.resolve(strict=False)
        except (OSError, RuntimeError):
            raise self.fail(f"{field} {clip(repr(rel), 80)}: not a usable path") from None
        if real != self._real and self._real not in real.parents:
            raise self.fail(f"{field} {clip(repr(rel), 80)} leads out of the folder (a symlink)")
        return full

    def exists(self, rel: str) -> bool:
        return self.path(rel).exists()

    def read_bytes(self, rel: Any, max_bytes: int, field: str = "path") -> bytes:
        full = self.path(rel, field)
        return read_bytes_capped(full, max_bytes, f"{self.what}: {rel}", self.error)

    def read_text(self, rel: Any, max_bytes: int, field: str = "path") -> str:
        data = self.read_bytes(rel, max_bytes, field)
        try:
            return data.decode("utf-8")
        except UnicodeDecodeError:
            raise self.fail(f"{rel} is not UTF-8 text") from None

    def check_file(self, rel: Any, max_bytes: int, field: str = "path") -> None:
        check_regular_file(self.path(rel, field), max_bytes, f"{self.what}: {rel}", self.error)

    def read_jsonl(self, rel: str, max_bytes: int) -> list[tuple[int, Any]]:
        """(line number, value) of each non-empty line of a JSON Lines file."""
        text = self.read_text(rel, max_bytes)
        rows: list[tuple[int, Any]] = []
        for no, line in enumerate(text.splitlines(), start=1):
            if not line.strip():
                continue
            if len(line) > MAX_LINE_BYTES:
                raise self.fail(f"{rel} line {no} is longer than {MAX_LINE_BYTES >> 20} MB")
            try:
                value = json.loads(line, parse_constant=_no_constant)
            except RecursionError:
                raise self.fail(f"{rel} line {no}: JSON nested too deep") from None
            except ValueError as exc:
                msg = exc.msg if isinstance(exc, json.JSONDecodeError) else str(exc)
                raise self.fail(f"{rel} line {no}: not JSON ({clip(msg, 80)})") from None
            if json_depth(value) > MAX_JSON_DEPTH:
                raise self.fail(f"{rel} line {no}: JSON nested deeper than {MAX_JSON_DEPTH} levels")
            rows.append((no, value))
        return rows

    def read_image(self, rel: Any, max_bytes: int, field: str = "path",
                   max_pixels: int = MAX_IMAGE_PIXELS) -> np.ndarray:
        """An RGB image (H, W, 3) uint8 of a PNG or JPEG file, its size checked before decoding."""
        from PIL import Image, UnidentifiedImageError

        data = self.read_bytes(rel, max_bytes, field)
        try:
            with Image.open(io.BytesIO(data)) as im:
                if im.format not in ("PNG", "JPEG"):
                    raise self.fail(f"{rel} is not a PNG or JPEG image")
                w, h = im.size
                if w * h > max_pixels or w < 1 or h < 1:
                    raise self.fail(f"{rel} is {w}x{h} pixels; the limit is {max_pixels} pixels")
                rgb = np.asarray(im.convert("RGB"), dtype=np.uint8)
        except (UnidentifiedImageError, OSError, ValueError, Image.DecompressionBombError):
            raise self.fail(f"{rel} cannot be decoded as an image") from None
        return np.ascontiguousarray(rgb)

    def read_lzma(self, rel: Any, max_bytes: int, expect_bytes: int, field: str = "path") -> bytes:
        """The LZMA (xz) file ``rel`` decompressed to exactly ``expect_bytes`` bytes."""
        return self.unxz(rel, self.read_bytes(rel, max_bytes, field), expect_bytes)

    def unxz(self, rel: Any, data: bytes, expect_bytes: int) -> bytes:
        """``data`` (the bytes of ``rel``) decompressed to exactly ``expect_bytes`` bytes, never more."""
        dec = lzma.LZMADecompressor()
        try:
            out = dec.decompress(data, max_length=expect_bytes + 1)
            if len(out) == expect_bytes and not dec.eof and not dec.needs_input:
                out += dec.decompress(b"", max_length=1)
        except lzma.LZMAError:
            raise self.fail(f"{rel} is not an xz stream") from None
        if len(out) != expect_bytes or not dec.eof:
            raise self.fail(f"{rel} holds {'more' if len(out) > expect_bytes else 'less'} data than its index says")
        return out


def _no_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a JSON number")


def finite(x: Any) -> bool:
    """``x`` is an int or float (not a bool) and finite."""
    return isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(float(x))
