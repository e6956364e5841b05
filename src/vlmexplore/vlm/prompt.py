"""The prompt of one decision, in the paper's order.

Parts (in the order the paper's code sends them): the text prompt, the annotated map, "Current
occupancy map.", then for each frontier i its image and "Image for Frontier i.". The text is the
paper's prompt (``prompts/paper.txt``, verbatim from Section III-C) unless the user gives a file
(``vlm.prompt_file``), which replaces it whole. Images go as PNG, their longest side bounded by
``vlm.map_image_px`` / ``vlm.frontier_image_px``.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import cv2
import numpy as np

from vlmexplore.core.errors import UserError
from vlmexplore.draw.annotate import encode_png
from vlmexplore.vlm.chat import ImagePart, Part, TextPart

MAP_CAPTION = "Current occupancy map."


class PromptError(UserError):
    pass


def paper_prompt() -> str:
    return resources.files("vlmexplore.vlm").joinpath("prompts/paper.txt").read_text(encoding="utf-8").strip()


def load_prompt(prompt_file: str = "") -> str:
    """The prompt text: the user's file if given, else the paper's."""
    if not prompt_file:
        return paper_prompt()
    path = Path(prompt_file).expanduser()
    try:
        text = path.read_text(encoding="utf-8").strip()
    except FileNotFoundError:
        raise PromptError(f"prompt file not found: {path}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise PromptError(f"cannot read prompt file {path}: {exc.__class__.__name__}") from None
    if not text:
        raise PromptError(f"prompt file {path} is empty")
    return text


def frontier_caption(i: int) -> str:
    return f"Image for Frontier {i}."


def to_png(rgb: np.ndarray, max_side: int | None) -> bytes:
    """PNG bytes of an RGB image, shrunk (never enlarged) so its longest side is at most ``max_side``."""
    img: np.ndarray = np.ascontiguousarray(rgb, dtype=np.uint8)
    if img.ndim == 2:
        img = np.repeat(img[:, :, None], 3, axis=2)
    h, w = img.shape[:2]
    if max_side and max(h, w) > max_side:
        s = max_side / max(h, w)
        img = cv2.resize(img, (max(1, round(w * s)), max(1, round(h * s))), interpolation=cv2.INTER_AREA)
    return encode_png(img)


def decision_parts(prompt: str, map_png: bytes, frontier_pngs: list[bytes]) -> list[Part]:
    """The parts of one decision's user turn, in the paper's order."""
    parts: list[Part] = [TextPart(prompt), ImagePart(map_png, "map"), TextPart(MAP_CAPTION)]
    for i, png in enumerate(frontier_pngs):
        parts.append(ImagePart(png, f"frontier_{i}"))
        parts.append(TextPart(frontier_caption(i)))
    return parts


def corrective_text(reason: str, n: int) -> str:
    """The one corrective turn sent after an unreadable or out-of-range reply."""
    return (
        f"Your previous reply could not be used ({reason}). Reply again: the first line must be only "
        f"the number of the chosen frontier, one of {', '.join(str(i) for i in range(n))}, with nothing "
        "else on that line. Starting on the next line, explain your reasoning."
    )
