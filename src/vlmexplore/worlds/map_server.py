"""ROS map_server maps (a YAML file and an image) as worlds.

The rules are those of ROS 1 ``map_server`` (``image_loader.cpp``), applied with NumPy:

- ``image`` is relative to the YAML file's folder unless it is absolute.
- For each pixel, the mean of its channels is taken (in ``trinary`` mode an alpha channel is
  averaged in too; in ``scale`` and ``raw`` mode it is not). With ``negate`` the mean ``m`` becomes
  ``255 - m``. Then ``p = (255 - m) / 255``: ``p > occupied_thresh`` is occupied (100),
  ``p < free_thresh`` is free (0), and anything else unknown (-1) in ``trinary`` mode, or in
  ``scale`` mode ``1 + 98 * (p - free) / (occ - free)`` (unknown where the alpha byte is 0).
  ``raw`` mode publishes the mean itself.
- Image row 0 is the top of the map (the highest y): the grid is flipped so that row 0 is the lowest y.

Where ROS 1 reads palette indices instead of colours (palette PNGs, 1-bit images, because SDL_image
returns them as 8-bit palette surfaces), we use the colour the pixel shows, as Nav2's map_io does;
16-bit images are cut to their high byte, as SDL_image does (``png_set_strip_16``).

Ground truth: occupied -> WALL; free -> FREE; unknown -> OUT_OF_BOUNDS. In ``scale`` mode the graded
values 1..99 lie between the thresholds and are OUT_OF_BOUNDS as well (the classes are those of
``trinary``). In ``raw`` mode a value ``v`` <= 100 is an occupancy in percent: ``v / 100 >
occupied_thresh`` is WALL, ``v / 100 < free_thresh`` FREE, the rest (and every v > 100, including
255 = -1 = unknown) OUT_OF_BOUNDS.
"""

from __future__ import annotations

import io
import math
import re
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image, UnidentifiedImageError

from vlmexplore.util.files import read_bytes_capped, read_text_capped, safe_yaml_load
from vlmexplore.util.text import clip
from vlmexplore.worlds.world import FREE, OUT_OF_BOUNDS, WALL, World, WorldError

MODES = ("trinary", "scale", "raw")
# ROS 1 map_saver's thresholds; used when a YAML leaves them out (ROS 1 itself requires them).
DEFAULT_OCCUPIED_THRESH = 0.65
DEFAULT_FREE_THRESH = 0.196

# Bounds on what a map may ask for, so that a hostile or broken file costs bounded time and memory.
MAX_YAML_BYTES = 1 << 20  # a map YAML is a few hundred bytes
MAX_IMAGE_BYTES = 256 << 20
MAX_MAP_PIXELS = 25_000_000  # 5000 x 5000: 250 m square at 5 cm (the bundled warehouse is 1.7 M)
RESOLUTION_RANGE_M = (1e-3, 10.0)  # metres per pixel
MAX_COORD_M = 1e6  # |origin| and the far corner of the map, in metres

# A decimal number as yaml-cpp (ROS map_server's parser) reads one: YAML 1.1 (PyYAML) reads ``5e-2``
# or ``1e3`` as text, since its floats need a dot and a signed exponent; map_server reads them as numbers.
_DECIMAL = re.compile(r"[-+]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][-+]?[0-9]+)?")


@dataclass(frozen=True)
class MapYaml:
    """The parsed fields of a map_server YAML file."""

    path: Path
    image: Path
    resolution: float
    origin: tuple[float, float, float]
    negate: bool
    occupied_thresh: float
    free_thresh: float
    mode: str


def _as_float(value: Any) -> float | None:
    """``value`` as a finite float the way map_server reads a number (also from text), else None."""
    if isinstance(value, bool):
        return None
    if isinstance(value, str):
        text = value.strip()
        if len(text) > 400 or not _DECIMAL.fullmatch(text):
            return None
        value = text
    elif not isinstance(value, int | float):
        return None
    try:
        out = float(value)
    except (OverflowError, ValueError):  # an integer beyond a float, or beyond 4300 digits
        return None
    return out if math.isfinite(out) else None


def _number(doc: dict[str, Any], key: str, where: Path, default: float | None = None) -> float:
    if key not in doc or doc[key] is None:
        if default is None:
            raise WorldError(f"{where}: the map YAML has no '{key}'")
        return default
    value = _as_float(doc[key])
    if value is None:
        raise WorldError(f"{where}: '{key}' must be a finite number, not {clip(doc[key], 40)}")
    return value


def read_map_yaml(path: str | Path) -> MapYaml:
    """Parse and check a map_server YAML file (the image is not read).

    The file must be a regular file of at most ``MAX_YAML_BYTES``; numbers are read as map_server
    reads them (``5e-2`` too); the resolution must lie in ``RESOLUTION_RANGE_M`` and the origin
    within ``MAX_COORD_M`` of zero. Every problem is a one-line ``WorldError``.
    """
    path = Path(path)
    what = f"map YAML {clip(str(path), 100)}"
    text = read_text_capped(path, MAX_YAML_BYTES, "map YAML", error=WorldError)
    doc = safe_yaml_load(text, what, error=WorldError)
    if not isinstance(doc, dict):
        raise WorldError(f"{path}: not a map_server YAML (expected keys image, resolution, origin, ...)")

    image = doc.get("image")
    if not isinstance(image, str) or not image.strip():
        raise WorldError(f"{path}: the map YAML has no 'image' (the file name of the map image)")
    if len(image) > 4096 or "\0" in image:
        raise WorldError(f"{path}: 'image' is not a usable file name: {clip(image, 60)}")
    image_path = Path(image.strip())
    if not image_path.is_absolute():
        image_path = path.parent / image_path

    resolution = _number(doc, "resolution", path)
    lo, hi = RESOLUTION_RANGE_M
    if resolution <= 0:
        raise WorldError(f"{path}: 'resolution' must be > 0 metres per pixel, not {resolution:g}")
    if not lo <= resolution <= hi:
        raise WorldError(
            f"{path}: 'resolution' must be between {lo:g} and {hi:g} metres per pixel, not {resolution:g}"
        )

    origin = doc.get("origin")
    if origin is None:
        raise WorldError(f"{path}: the map YAML has no 'origin' ([x, y, yaw] of the lower-left pixel)")
    values = [_as_float(v) for v in origin] if isinstance(origin, list | tuple) and len(origin) == 3 else []
    if len(values) != 3 or any(v is None for v in values):
        raise WorldError(f"{path}: 'origin' must be three finite numbers [x, y, yaw], not {clip(origin, 60)}")
    ox, oy, oyaw = (float(v) for v in values)  # type: ignore[arg-type]
    if max(abs(ox), abs(oy)) > MAX_COORD_M or abs(oyaw) > 1e3:
        raise WorldError(
            f"{path}: 'origin' ({ox:.4g}, {oy:.4g}, {oyaw:.4g}) is too far out: x and y must lie within "
            f"{MAX_COORD_M:g} m of 0 (and yaw within 1000 rad)"
        )

    negate = doc.get("negate", 0)
    if isinstance(negate, str) and negate.strip() in ("0", "1"):  # yaml-cpp reads a quoted 0 / 1 too
        negate = int(negate.strip())
    if negate in (0, 1) and not isinstance(negate, float):  # also True / False
        negate_flag = bool(negate)
    else:
        raise WorldError(f"{path}: 'negate' must be 0 or 1, not {clip(negate, 40)}")

    occ = _number(doc, "occupied_thresh", path, DEFAULT_OCCUPIED_THRESH)
    free = _number(doc, "free_thresh", path, DEFAULT_FREE_THRESH)
    for key, value in (("occupied_thresh", occ), ("free_thresh", free)):
        if not 0.0 <= value <= 1.0:
            raise WorldError(f"{path}: '{key}' must be between 0 and 1, not {value:g}")
    if free > occ:
        raise WorldError(f"{path}: 'free_thresh' ({free:g}) is above 'occupied_thresh' ({occ:g})")

    mode = doc.get("mode", "trinary")
    if not isinstance(mode, str) or mode.strip().lower() not in MODES:
        raise WorldError(f"{path}: 'mode' must be trinary, scale or raw, not {clip(mode, 40)}")

    return MapYaml(
        path=path,
        image=image_path,
        resolution=resolution,
        origin=(ox, oy, oyaw),
        negate=negate_flag,
        occupied_thresh=occ,
        free_thresh=free,
        mode=mode.strip().lower(),
    )


def _open_image(image: Path, yaml_path: Path) -> Image.Image:
    """The map image, opened (its header read, no pixels decoded) and checked against the caps."""
    shown = clip(str(image), 100)
    data = read_bytes_capped(image, MAX_IMAGE_BYTES, f"{yaml_path}: the map image", error=WorldError)
    try:
        with warnings.catch_warnings():
            # PIL warns above 89 M pixels and refuses above 179 M; our own, lower cap is checked below
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            im = Image.open(io.BytesIO(data))
    except Image.DecompressionBombError:
        raise WorldError(
            f"{yaml_path}: the map image {shown} has more than {MAX_MAP_PIXELS / 1e6:g} M pixels, "
            "the limit (crop the map or save it at a coarser resolution)"
        ) from None
    except UnidentifiedImageError:
        raise WorldError(f"{yaml_path}: {shown} is not an image that can be read") from None
    except (OSError, ValueError, SyntaxError, EOFError) as exc:
        raise WorldError(f"{yaml_path}: cannot read the image {shown} ({clip(str(exc), 80)})") from None
    w, h = im.size
    if w * h > MAX_MAP_PIXELS:
        im.close()
        raise WorldError(
            f"{yaml_path}: the map image {shown} is {w} x {h} pixels ({w * h / 1e6:.1f} M), above the "
            f"limit of {MAX_MAP_PIXELS / 1e6:g} M pixels (crop the map or save it at a coarser resolution)"
        )
    return im


def image_size(spec: MapYaml) -> tuple[int, int]:
    """(width, height) in pixels of the map image, from its header, after the checks of ``_open_image``."""
    with _open_image(spec.image, spec.path) as im:
        return int(im.size[0]), int(im.size[1])


def _check_extent(spec: MapYaml, width: int, height: int) -> None:
    far_x = spec.origin[0] + width * spec.resolution
    far_y = spec.origin[1] + height * spec.resolution
    if max(abs(far_x), abs(far_y)) > MAX_COORD_M:
        raise WorldError(
            f"{spec.path}: the map reaches ({far_x:.4g}, {far_y:.4g}) m; x and y must lie within "
            f"{MAX_COORD_M:g} m of 0 (check 'resolution' and 'origin')"
        )


def _read_pixels(image: Path, yaml_path: Path) -> tuple[np.ndarray, int, np.ndarray | None, bool]:
    """The image as map_server sees it: (channel sum, channel count, last byte or None, has alpha).

    Arrays are in image order (row 0 at the top). The channel count is the number of channels
    map_server would sum in trinary mode; the caller drops alpha for scale / raw.
    """
    shown = clip(str(image), 100)
    try:
        with _open_image(image, yaml_path) as im:
            im.load()
            img = im.copy() if getattr(im, "n_frames", 1) == 1 else im.convert(im.mode)
    except (OSError, ValueError, SyntaxError, EOFError) as exc:
        raise WorldError(f"{yaml_path}: cannot read the image {shown} ({clip(str(exc), 80)})") from None

    mode = img.mode
    if mode == "1":
        img = img.convert("L")
    elif mode == "P":
        img = img.convert("RGBA" if "transparency" in img.info else "RGB")
    elif mode in ("LA", "La"):
        img = img.convert("LA")
    elif mode in ("PA", "RGBa"):
        img = img.convert("RGBA")
    elif mode in ("CMYK", "YCbCr", "LAB", "HSV", "RGBX"):
        img = img.convert("RGB")
    elif mode == "L" and "transparency" in img.info:
        img = img.convert("LA")

    arr = np.asarray(img)
    if arr.size == 0:
        raise WorldError(f"{yaml_path}: the map image {shown} has no pixels")
    if img.mode.startswith("I") or img.mode == "F":
        # 16-bit (or 32-bit) grey: keep the high byte of a 16-bit value, like SDL_image.
        if img.mode == "F":
            grey = np.clip(np.floor(np.nan_to_num(arr.astype(np.float64))), 0, 255).astype(np.uint8)
        else:
            grey = (np.clip(arr.astype(np.int64), 0, 65535) >> 8).astype(np.uint8)
        arr = grey
    if arr.ndim == 2:
        return arr.astype(np.int32), 1, None, False
    if arr.ndim != 3:
        raise WorldError(f"{yaml_path}: the map image {shown} has an unsupported layout {arr.shape}")
    if img.mode == "LA":  # SDL_image expands grey + alpha to RGBA
        grey = arr[..., 0].astype(np.int32)
        alpha = arr[..., 1].astype(np.int32)
        return 3 * grey + alpha, 4, alpha, True
    channels = arr.shape[2]
    total = arr.sum(axis=2, dtype=np.int32)
    return total, channels, arr[..., -1].astype(np.int32), img.mode == "RGBA"


def _published_lut(n: int, spec: MapYaml) -> np.ndarray:
    """int16 map value (-1, 0..100, or 0..255 in raw) for every channel sum 0..255*n."""
    sums = np.arange(255 * n + 1, dtype=np.float64)
    avg = sums / float(n)
    if spec.negate:
        avg = 255.0 - avg
    if spec.mode == "raw":
        return avg.astype(np.uint8).astype(np.int16)  # C: unsigned char value = color_avg (truncates)
    occ = (255.0 - avg) / 255.0
    out = np.full(sums.shape, -1, dtype=np.int16)
    if spec.mode == "scale" and spec.occupied_thresh > spec.free_thresh:
        ratio = (occ - spec.free_thresh) / (spec.occupied_thresh - spec.free_thresh)
        out = (1.0 + 98.0 * ratio).astype(np.int16)  # value = 1 + 98 * ratio (truncates)
    out[occ < spec.free_thresh] = 0
    out[occ > spec.occupied_thresh] = 100
    return out


def map_server_values(path: str | Path) -> tuple[np.ndarray, MapYaml]:
    """The nav_msgs/OccupancyGrid data that map_server would publish for this YAML.

    Returns (data, spec): data is int16 (height, width), row 0 at the lowest y, with -1 / 0..100
    (trinary / scale) or the raw channel mean 0..255 (raw mode; map_server's int8 wraps above 127).
    """
    spec = read_map_yaml(path)
    total, n, last, has_alpha = _read_pixels(spec.image, spec.path)
    _check_extent(spec, int(total.shape[1]), int(total.shape[0]))
    if spec.mode != "trinary" and has_alpha:
        # scale / raw: alpha is not averaged in
        total = total - last  # type: ignore[operator]
        n -= 1
    lut = _published_lut(n, spec)
    values = lut[total]
    if spec.mode == "scale" and last is not None:
        # map_server reads the last byte as alpha whenever there is more than one channel
        between = (values != 0) & (values != 100)
        values = np.where(between & (last < 1), np.int16(-1), values)
    return np.ascontiguousarray(values[::-1]), spec


def classes_from_values(values: np.ndarray, spec: MapYaml) -> np.ndarray:
    """Ground-truth classes (FREE / WALL / OUT_OF_BOUNDS) from published map values."""
    cells = np.full(values.shape, OUT_OF_BOUNDS, dtype=np.uint8)
    if spec.mode == "raw":
        known = values <= 100
        p = values.astype(np.float64) / 100.0
        cells[known & (p > spec.occupied_thresh)] = WALL
        cells[known & (p < spec.free_thresh)] = FREE
    else:
        cells[values == 100] = WALL
        cells[values == 0] = FREE
    return cells


def load_map_server(path: str | Path, name: str | None = None) -> World:
    """Load a ROS map_server YAML + image as a World (see the module docstring for the rules)."""
    values, spec = map_server_values(path)
    cells = classes_from_values(values, spec)
    if not np.any(cells == FREE):
        raise WorldError(f"{spec.path}: the map has no free cell (check negate and the thresholds)")
    return World(
        name=name or spec.path.stem,
        cells=cells,
        resolution=spec.resolution,
        origin=spec.origin,
        source=str(spec.path),
    )
