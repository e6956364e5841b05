"""The prompt of one decision, in the paper's order.

Parts (in the order the paper's code sends them): the text prompt, the annotated map, "Current
occupancy map.", then for each frontier i its image and "Image for Frontier i.". The text is
``vlm.prompt``: a prompt shipped in ``prompts/`` by name, or a file path, which replaces it whole:

- ``paper_code`` (both presets): a paraphrase of the prompt of the authors' code (which produced
  the paper's results; its exact text is not shipped here) with the same rules: the printed prompt
  plus finish the current area first ("similar to depth-first search"), avoid frontiers near
  pitch-black areas (they cannot be traversed), the robot cannot climb stairs, and the number alone
  on the first line. Its wording differs from the code's; docs/PARAMETERS.md lists how;
- ``paper_text``: the prompt printed in the paper (Section III-C), word for word.

For another wording (the code's own, a translation, a rule more or less), put the text in a file and
set ``vlm.prompt`` to its path.

Images go as PNG, their longest side bounded by ``vlm.map_image_px`` / ``vlm.frontier_image_px``
(0: as captured).
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import cv2
import numpy as np

from vlmexplore.core.config import VlmConfig
from vlmexplore.core.errors import UserError
from vlmexplore.core.ports import DecisionContext
from vlmexplore.draw.annotate import encode_png, prompt_map
from vlmexplore.util.files import read_text_capped
from vlmexplore.vlm.chat import ImagePart, Part, TextPart

MAP_CAPTION = "Current occupancy map."


class PromptError(UserError):
    pass


PROMPTS = ("paper_code", "paper_text")
PROMPT_MAX_BYTES = 1_000_000


def builtin_prompt(name: str) -> str:
    """The text of a prompt shipped with the package (one of :data:`PROMPTS`)."""
    if name not in PROMPTS:
        raise PromptError(f"unknown prompt {name!r}; choose from {', '.join(PROMPTS)} or give a file path")
    return resources.files("vlmexplore.vlm").joinpath(f"prompts/{name}.txt").read_text(encoding="utf-8").strip()


def load_prompt(spec: str = "paper_code") -> str:
    """The prompt text: a shipped prompt by name, else the file ``spec``."""
    if spec in PROMPTS:
        return builtin_prompt(spec)
    if not spec.strip():
        raise PromptError(f"vlm.prompt is empty; choose from {', '.join(PROMPTS)} or give a file path")
    path = Path(spec).expanduser()
    if not path.exists() and not path.is_symlink() and not path.suffix and "/" not in spec:
        raise PromptError(f"unknown prompt {spec!r}; choose from {', '.join(PROMPTS)} or give a file path")
    text = read_text_capped(path, PROMPT_MAX_BYTES, "prompt file", PromptError).strip()
    if not text:
        raise PromptError(f"prompt file {path} is empty")
    return text


def frontier_caption(i: int) -> str:
    return f"Image for Frontier {i}."


def to_png(rgb: np.ndarray, max_side: int | None) -> bytes:
    """PNG bytes of an RGB image, shrunk (never enlarged) so its longest side is at most ``max_side``
    (``0`` or ``None``: as it is)."""
    img: np.ndarray = np.ascontiguousarray(rgb, dtype=np.uint8)
    if img.ndim == 2:
        img = np.repeat(img[:, :, None], 3, axis=2)
    h, w = img.shape[:2]
    if max_side and max(h, w) > max_side:
        s = max_side / max(h, w)
        img = cv2.resize(img, (max(1, round(w * s)), max(1, round(h * s))), interpolation=cv2.INTER_AREA)
    return encode_png(img)


def prompt_pngs(ctx: DecisionContext, vcfg: VlmConfig, images: list[np.ndarray]) -> tuple[bytes, list[bytes]]:
    """The annotated map and the frontier ``images`` encoded as a request sends them (the ``vlm``
    selector, and the offline decision sets that must hold exactly what a model is sent)."""
    map_png = to_png(prompt_map(ctx, vcfg), vcfg.map_image_px if vcfg.map_scale == "fit" else None)
    return map_png, [to_png(img, vcfg.frontier_image_px) for img in images]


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
