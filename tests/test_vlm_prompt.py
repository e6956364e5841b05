"""The prompt: the paper's and the code's texts by name, the parts in the paper's order, user files, image sizes."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from external import paper_dir
from vlmexplore.core.errors import UserError
from vlmexplore.vlm.chat import ImagePart, TextPart
from vlmexplore.vlm.prompt import MAP_CAPTION, PROMPTS, builtin_prompt, decision_parts, load_prompt, to_png

PAPER = paper_dir()


def test_paper_text_is_the_papers_prompt() -> None:
    text = builtin_prompt("paper_text")
    assert text.startswith("You are an autonomous exploration robot.")
    assert "Your answer must be only the number of the chosen frontier" in text
    src = next(iter(PAPER.glob("*.txt")), None) if PAPER is not None else None
    if src is not None:
        assert text in src.read_text()


def test_paper_code_adds_the_codes_three_rules() -> None:
    text = builtin_prompt("paper_code")
    paper = builtin_prompt("paper_text")
    first = paper.split(" Your answer must be")[0]
    assert text.startswith(first)  # the printed prompt's task, then the code's rules
    low = text.lower()
    assert "similar to depth-first search" in low and "finish exploring the area" in low
    assert "pitch-black" in low and "cannot be traversed" in low
    assert "stairs" in low
    assert "first line" in low and "only the number" in low and "next line" in low
    assert load_prompt("paper_code") == text and load_prompt("paper_text") == paper
    assert PROMPTS == ("paper_code", "paper_text")


def test_unknown_prompt_name_is_one_line() -> None:
    with pytest.raises(UserError, match="unknown prompt 'paper'.*paper_code, paper_text") as ei:
        load_prompt("paper")
    assert "\n" not in str(ei.value)


def test_parts_in_the_papers_order() -> None:
    parts = decision_parts("PROMPT", b"MAP", [b"F0", b"F1", b"F2"])
    kinds = [(type(p).__name__, p.text if isinstance(p, TextPart) else p.png) for p in parts]
    assert kinds == [
        ("TextPart", "PROMPT"), ("ImagePart", b"MAP"), ("TextPart", MAP_CAPTION),
        ("ImagePart", b"F0"), ("TextPart", "Image for Frontier 0."),
        ("ImagePart", b"F1"), ("TextPart", "Image for Frontier 1."),
        ("ImagePart", b"F2"), ("TextPart", "Image for Frontier 2."),
    ]
    assert isinstance(parts[1], ImagePart) and parts[1].name == "map"


def test_prompt_file_replaces_the_template(tmp_path: Path) -> None:
    f = tmp_path / "mine.txt"
    f.write_text("Pick a frontier. Number first.\n")
    assert load_prompt(str(f)) == "Pick a frontier. Number first."
    with pytest.raises(UserError, match="not found"):
        load_prompt(str(tmp_path / "missing.txt"))
    (tmp_path / "empty.txt").write_text("  \n")
    with pytest.raises(UserError, match="empty"):
        load_prompt(str(tmp_path / "empty.txt"))
    with pytest.raises(UserError, match="empty"):
        load_prompt("")
    with pytest.raises(UserError, match="folder"):
        load_prompt(str(tmp_path))


def test_to_png_shrinks_never_enlarges() -> None:
    big = np.zeros((480, 640, 3), dtype=np.uint8)
    big[:, :320] = (255, 0, 0)
    out = cv2.imdecode(np.frombuffer(to_png(big, 320), np.uint8), cv2.IMREAD_COLOR)
    assert out.shape[:2] == (240, 320)
    assert tuple(out[10, 10]) == (0, 0, 255)  # BGR of RGB red: colours kept
    small = np.zeros((50, 60, 3), dtype=np.uint8)
    out = cv2.imdecode(np.frombuffer(to_png(small, 320), np.uint8), cv2.IMREAD_COLOR)
    assert out.shape[:2] == (50, 60)
    out = cv2.imdecode(np.frombuffer(to_png(big, 0), np.uint8), cv2.IMREAD_COLOR)
    assert out.shape[:2] == (480, 640)  # 0: as captured (the paper preset)
