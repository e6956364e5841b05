"""Can the model read an image? One cheap request with a known answer, before a run wastes an episode.

:func:`vision_check` sends one PNG, a white square with one large two-digit number drawn in black
(drawn fresh each time, so that it cannot be guessed from an earlier run), and asks for the number.
The model reads images if its reply holds that number. A text-only model (a server that drops the
image, as llama.cpp's does for a model without a vision projector) answers something else, and is
reported as unable to read images, in one line, instead of being scored as a poor VLM.

Used by ``vlmexplore vlm check`` and by the check before a run with ``vlm.check = vision``.
"""

from __future__ import annotations

import random
import re
from dataclasses import dataclass, replace

import cv2
import numpy as np

from vlmexplore.core.config import VlmConfig
from vlmexplore.draw.annotate import encode_png
from vlmexplore.util.printable import printable
from vlmexplore.util.text import shorten
from vlmexplore.vlm.chat import ImagePart, ProviderError, TextPart, Turn
from vlmexplore.vlm.providers import make_provider

QUESTION = "What number is written in this image? Reply with the number only."
ANSWER_TOKENS = 16  # the reply is a number; a model that rambles is cut here


@dataclass(frozen=True)
class VisionResult:
    ok: bool
    number: int  # the number in the image
    reply: str  # what the model answered ("" when the request failed)
    line: str  # the one line to show


def number_image(number: int, size: int = 256) -> bytes:
    """PNG bytes: ``number`` in large black digits on white, ``size`` pixels square."""
    img = np.full((size, size, 3), 255, dtype=np.uint8)
    text = str(number)
    font, scale, thick = cv2.FONT_HERSHEY_SIMPLEX, size / 64, max(2, size // 24)
    (w, h), _ = cv2.getTextSize(text, font, scale, thick)
    cv2.putText(img, text, ((size - w) // 2, (size + h) // 2), font, scale, (0, 0, 0), thick, cv2.LINE_AA)
    return encode_png(img)


def vision_check(vcfg: VlmConfig, number: int | None = None) -> VisionResult:
    """Ask the model of ``vcfg`` for the number in :func:`number_image`; the result says in one line
    whether it read it. A provider that cannot be built raises its one-line error."""
    number = random.SystemRandom().randint(10, 99) if number is None else number
    cfg = replace(vcfg, max_output_tokens=min(vcfg.max_output_tokens, ANSWER_TOKENS), stream=vcfg.stream)
    provider = make_provider(cfg)
    who = f"model {shorten(printable(provider.model or 'of the server'), 60)!s}"
    try:
        turn = Turn("user", [TextPart(QUESTION), ImagePart(number_image(number), "vision_check")])
        try:
            reply = provider.send([turn], min(vcfg.timeout_s, 60.0))
        except ProviderError as err:
            msg = shorten(printable(str(err)), 120)
            return VisionResult(False, number, "", f"vision check: the request failed ({err.kind}: {msg})")
        who = f"model {shorten(printable(reply.model or provider.model), 60)}"
    finally:
        provider.close()
    shown = shorten(printable(reply.text), 60)
    if str(number) in re.findall(r"\d+", reply.text):
        return VisionResult(True, number, reply.text, f"vision check: {who} read the number {number} in the test "
                                                      f"image: it can read images")
    return VisionResult(False, number, reply.text,
                        f"vision check: {who} did not read the number {number} in the test image (it answered "
                        f"{shown!r}): it cannot read images, or not well enough for --selector vlm (a text-only model "
                        "runs with --set vlm.send_images=false, on the text alone)")
