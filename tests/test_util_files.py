"""Bounded file reading and YAML loading for files users name, and values clipped in messages."""

from __future__ import annotations

import os

import pytest

from vlmexplore.util.files import check_regular_file, read_bytes_capped, read_text_capped, safe_yaml_load
from vlmexplore.util.text import clip, shorten


def test_reads_a_small_utf8_file_and_drops_a_bom(tmp_path):
    p = tmp_path / "a.yaml"
    p.write_bytes("\ufeffname: caf\u00e9\n".encode())
    assert read_text_capped(p, 1000, "map file") == "name: caf\u00e9\n"
    assert read_bytes_capped(p, 1000, "map file").startswith(b"\xef\xbb\xbf")
    assert check_regular_file(p, 1000, "map file").st_size == p.stat().st_size


@pytest.mark.parametrize("kind,needle", [
    ("missing", "not found"), ("folder", "is a folder"), ("fifo", "not a regular file"),
    ("dev_zero", "not a regular file"), ("too_big", "the limit is 1.0 kB"), ("latin1", "not UTF-8 text (byte 0xe9"),
])
def test_refuses_what_it_cannot_read_safely(tmp_path, kind, needle):
    p = tmp_path / "x.yaml"
    if kind == "folder":
        p.mkdir()
    elif kind == "fifo":
        os.mkfifo(p)
    elif kind == "dev_zero":
        os.symlink("/dev/zero", p)
    elif kind == "too_big":
        p.write_bytes(b"a" * 1001)
    elif kind == "latin1":
        p.write_bytes(b"caf\xe9")
    with pytest.raises(ValueError, match="^map file") as info:
        read_text_capped(p, 1000, "map file")
    assert needle in str(info.value) and "\n" not in str(info.value)


def test_the_caller_names_its_own_error(tmp_path):
    class MapError(ValueError):
        pass

    with pytest.raises(MapError):
        read_text_capped(tmp_path / "none.yaml", 10, "map file", error=MapError)
    with pytest.raises(MapError):
        safe_yaml_load("a: [1", "map file", error=MapError)


def test_yaml_values_and_empty_documents():
    assert safe_yaml_load("a: 1\nb: [x, y]\n", "f") == {"a": 1, "b": ["x", "y"]}
    assert safe_yaml_load("", "f") is None and safe_yaml_load("# only a comment\n", "f") is None
    shared = safe_yaml_load("x: &x [1, 2]\ny: *x\n", "f")  # a few aliases are fine
    assert shared == {"x": [1, 2], "y": [1, 2]}


@pytest.mark.parametrize("text,needle", [
    ("a: &a [1,1,1,1,1,1,1,1,1,1]\nb: &b [*a,*a,*a,*a,*a,*a,*a,*a,*a,*a]\nc: &c [*b,*b,*b,*b,*b,*b,*b,*b,*b,*b]\n"
     "d: &d [*c,*c,*c,*c,*c,*c,*c,*c,*c,*c]\ne: &e [*d,*d,*d,*d,*d,*d,*d,*d,*d,*d]\n", "aliases are expanded"),
    ("a: &a [*a]\n", "recursive"),
    ("a: " + "[" * 3000 + "]" * 3000, "nest"),
    ("a: [1, 2\n", "line 2"),
    ("a: !!python/object/apply:os.system ['true']\n", "not valid YAML"),
    ("a: " + "9" * 5000 + "\n", "too long"),
])
def test_yaml_refuses_bombs_and_names_syntax_errors(text, needle):
    with pytest.raises(ValueError) as info:
        safe_yaml_load(text, "map file 'm.yaml'")
    msg = str(info.value)
    assert msg.startswith("map file 'm.yaml'") and needle in msg and "\n" not in msg and len(msg) < 200


def test_clip_is_short_whatever_the_value():
    assert clip("abc") == "'abc'" and clip(1.5) == "1.5"
    assert len(clip("x" * 1_000_000)) <= 60
    assert len(clip(list(range(10**6)))) <= 60
    bomb: list[object] = ["lol"] * 9
    for _ in range(9):
        bomb = [bomb] * 9  # shares itself: 9**10 items if walked in full
    assert len(clip(bomb)) <= 60
    assert "\n" not in clip("a\nb")
    assert clip(int("7" * 4000) * 10**400).startswith("<an integer of")
    assert shorten("one\n two   three") == "one two three" and len(shorten("w " * 10_000)) <= 60
