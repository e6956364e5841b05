"""Pictures of a world's ground truth (for people: free white, wall black, out of bounds grey)."""

from __future__ import annotations

import io
import math
from pathlib import Path

import cv2
import numpy as np
from PIL import Image

from vlmexplore.util.atomic import atomic_write
from vlmexplore.worlds.world import FREE, OUT_OF_BOUNDS, WALL, World

COLOURS = {FREE: (255, 255, 255), WALL: (0, 0, 0), OUT_OF_BOUNDS: (160, 160, 160)}
START_COLOUR = (220, 30, 30)


def world_image(
    world: World,
    start: tuple[float, float, float] | None = None,
    labels: bool = False,
    scale: int = 1,
    robot_radius_m: float = 0.18,
) -> np.ndarray:
    """RGB uint8 image (rows top = highest y) of the ground truth, with the start pose marked."""
    img = np.zeros((world.height, world.width, 3), dtype=np.uint8)
    for cls, colour in COLOURS.items():
        img[world.cells == cls] = colour
    if labels and world.labels is not None:
        ids = world.labels
        free = (ids > 0) & (world.cells == FREE)
        if np.any(free):
            # a pale colour per room id (fixed hash, the same on every machine)
            k = ids[free].astype(np.int64)
            tint = np.stack([(k * 97) % 200, (k * 57 + 80) % 200, (k * 31 + 160) % 200], axis=1)
            img[free] = (255 - (tint * 0.35)).astype(np.uint8)
    if scale > 1:
        img = np.repeat(np.repeat(img, scale, axis=0), scale, axis=1)
    if start is not None:
        x, y, yaw = start
        cx = (x - world.origin[0]) / world.resolution * scale
        cy = (y - world.origin[1]) / world.resolution * scale
        r = max(3.0, robot_radius_m / world.resolution * scale)
        centre = (int(round(cx)), int(round(cy)))
        tip = (int(round(cx + 2.2 * r * math.cos(yaw))), int(round(cy + 2.2 * r * math.sin(yaw))))
        canvas = np.ascontiguousarray(img)
        cv2.circle(canvas, centre, int(round(r)), START_COLOUR, -1, lineType=cv2.LINE_AA)
        cv2.line(canvas, centre, tip, START_COLOUR, max(1, int(round(r / 3))), lineType=cv2.LINE_AA)
        img = canvas
    return np.ascontiguousarray(img[::-1])  # +y up on the page


def save_png(path: str | Path, image: np.ndarray) -> None:
    """Write an RGB image atomically (temp file in the same folder, then rename)."""
    buf = io.BytesIO()
    Image.fromarray(image).save(buf, format="PNG")
    atomic_write(path, buf.getvalue(), make_parents=False)
