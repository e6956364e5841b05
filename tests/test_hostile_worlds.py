"""Hostile world files (map_server YAML + image, HouseExpo JSON) through the real CLI.

Each one must end with one line on stderr and exit code 2, never a traceback, a hang or a memory
blow-up. Inputs that could hang or exhaust memory if a check regressed run in a child process with
a wall-clock timeout and a cap on its address space, so that a regression fails the test instead
of stalling the suite.
"""

from __future__ import annotations

import json
import os
import struct
import subprocess
import sys
import zlib
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from vlmexplore.commands.main import main

CHILD = "import sys; from vlmexplore.commands.main import main; sys.exit(main(sys.argv[1:]))"
CHILD_TIMEOUT_S = 60
CHILD_MEMORY = 1536 << 20  # bytes of address space: a CLI run needs a few hundred MB


def _limit_memory() -> None:
    import resource

    resource.setrlimit(resource.RLIMIT_AS, (CHILD_MEMORY, CHILD_MEMORY))


def run_child(args: list[str], cwd: Path) -> tuple[int, str, str]:
    """``vlmexplore ARGS`` in a child process; a run past the timeout fails the test."""
    try:
        done = subprocess.run(
            [sys.executable, "-c", CHILD, *args],
            cwd=cwd,
            capture_output=True,
            text=True,
            timeout=CHILD_TIMEOUT_S,
            preexec_fn=_limit_memory if sys.platform != "win32" else None,
            stdin=subprocess.DEVNULL,
        )
    except subprocess.TimeoutExpired:
        pytest.fail(f"vlmexplore {' '.join(args)} did not finish in {CHILD_TIMEOUT_S} s")
    return done.returncode, done.stdout, done.stderr


def one_line_error(rc: int, err: str, *words: str) -> str:
    assert "Traceback" not in err, err[-2000:]
    lines = err.strip().splitlines()
    assert rc == 2, (rc, err[-2000:])
    assert len(lines) == 1, lines[:5]
    assert len(lines[0]) < 400, lines[0][:500]
    for word in words:
        assert word in lines[0], lines[0]
    return lines[0]


def cli(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    rc = main(list(args))
    out, err = capsys.readouterr()
    return rc, out, err


def write_map(folder: Path, image: str = "m.pgm", **fields: str) -> Path:
    """A map YAML with the given fields as raw YAML text (so that numbers keep their spelling)."""
    doc = {"image": image, "resolution": "0.05", "origin": "[0.0, 0.0, 0.0]", "negate": "0"}
    doc.update(fields)
    path = folder / "map.yaml"
    path.write_text("".join(f"{k}: {v}\n" for k, v in doc.items()))
    if not (folder / image).exists():
        Image.fromarray(np.full((20, 20), 254, dtype=np.uint8)).save(folder / image)
    return path


def png_header_only(path: Path, width: int, height: int) -> None:
    """A PNG whose header claims width x height pixels (grey, 8 bit), with almost no pixel data."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    idat = zlib.compress(b"\0" * 1024)
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", idat) + chunk(b"IEND", b""))


def alias_bomb(levels: int) -> str:
    lines = ['l0: &l0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    for i in range(1, levels + 1):
        lines.append(f"l{i}: &l{i} [" + ", ".join([f"*l{i - 1}"] * 9) + "]")
    return "\n".join(lines) + f"\nimage: m.pgm\nresolution: *l{levels}\norigin: [0, 0, 0]\n"


# --- inputs that could exhaust memory or hang -----------------------------------------------------


def test_yaml_alias_bomb_is_refused_without_expanding(tmp_path: Path) -> None:
    write_map(tmp_path)
    (tmp_path / "bomb.yaml").write_text(alias_bomb(9))  # 9**9 * 9 strings once expanded
    rc, _, err = run_child(["worlds", "show", "bomb.yaml"], tmp_path)
    one_line_error(rc, err, "bomb.yaml", "aliases")


@pytest.mark.skipif(not Path("/dev/zero").exists(), reason="no /dev/zero")
def test_yaml_that_is_a_symlink_to_dev_zero(tmp_path: Path) -> None:
    (tmp_path / "zero.yaml").symlink_to("/dev/zero")
    rc, _, err = run_child(["worlds", "show", "zero.yaml"], tmp_path)
    one_line_error(rc, err, "zero.yaml", "not a regular file")


def test_huge_yaml_is_not_read(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = write_map(tmp_path)
    with path.open("r+b") as fh:  # a 50 MB file (sparse: nothing is written)
        fh.truncate(50 << 20)
    one_line_error(*cli(capsys, "worlds", "show", str(path))[::2], "map.yaml", "limit")


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs on this system")
@pytest.mark.parametrize("which", ["yaml", "image", "json"])
def test_fifo_does_not_block(tmp_path: Path, which: str) -> None:
    if which == "yaml":
        os.mkfifo(tmp_path / "pipe.yaml")
        target = "pipe.yaml"
    elif which == "image":
        os.mkfifo(tmp_path / "pipe.pgm")
        target = write_map(tmp_path, image="pipe.pgm").name
    else:
        os.mkfifo(tmp_path / "pipe.json")
        target = "pipe.json"
    rc, _, err = run_child(["worlds", "show", target], tmp_path)
    one_line_error(rc, err, "pipe.", "not a regular file")


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs on this system")
def test_fifo_world_for_explore_does_not_block(tmp_path: Path) -> None:
    os.mkfifo(tmp_path / "pipe.yaml")
    rc, _, err = run_child(["explore", "--world", "pipe.yaml", "--out", "ep", "--quiet"], tmp_path)
    one_line_error(rc, err, "pipe.yaml", "not a regular file")
    assert not (tmp_path / "ep").exists()


@pytest.mark.parametrize("side", [9400, 12000, 20000])
def test_image_over_the_pixel_cap_is_refused_from_its_header(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], side: int
) -> None:
    png_header_only(tmp_path / "big.png", side, side)
    path = write_map(tmp_path, image="big.png")
    line = one_line_error(*cli(capsys, "worlds", "show", str(path))[::2], "big.png", "M pixels", "limit")
    assert "Decompression" not in line


# --- numbers ------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("fields", "word"),
    [
        ({"resolution": "1.0e+9"}, "resolution"),
        ({"resolution": "1.0e+308"}, "resolution"),
        ({"resolution": "1e-9"}, "resolution"),
        ({"resolution": ".inf"}, "resolution"),
        ({"origin": "[1.0e+15, 0.0, 0.0]"}, "origin"),
        ({"origin": "[0.0, -2.0e+6, 0.0]"}, "origin"),
        ({"origin": "[999900.0, 0.0, 0.0]", "resolution": "10"}, "reaches"),  # the far corner
        ({"origin": "[" + "9" * 300 + ", 0.0, 0.0]"}, "origin"),
        ({"origin": "[" + "9" * 5000 + ", 0.0, 0.0]"}, "number"),
        ({"origin": "[0.0, 0.0, .nan]"}, "origin"),
        ({"resolution": '"' + "x" * 5000 + '"'}, "resolution"),
    ],
)
def test_out_of_range_numbers_are_one_short_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], fields: dict[str, str], word: str
) -> None:
    path = write_map(tmp_path, **fields)
    line = one_line_error(*cli(capsys, "worlds", "show", str(path))[::2], word)
    assert len(line) < 250  # a long value is cut, never echoed whole


@pytest.mark.parametrize(
    ("fields", "resolution", "origin"),
    [
        ({"resolution": "5e-2"}, 0.05, [0.0, 0.0, 0.0]),  # yaml-cpp reads YAML 1.1 strings as numbers
        ({"resolution": "5E-2", "origin": "[-1e1, 2e0, 0]"}, 0.05, [-10.0, 2.0, 0.0]),
        ({"resolution": '"0.1"', "origin": "[+1.5, .5, 0.]"}, 0.1, [1.5, 0.5, 0.0]),
    ],
)
def test_numbers_are_read_as_map_server_reads_them(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    fields: dict[str, str],
    resolution: float,
    origin: list[float],
) -> None:
    path = write_map(tmp_path, **fields)
    rc, out, err = cli(capsys, "worlds", "show", str(path), "--json")
    assert rc == 0, err
    facts = json.loads(out)
    assert facts["resolution"] == pytest.approx(resolution)
    assert facts["origin"] == pytest.approx(origin)


# --- HouseExpo JSON -------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "word"),
    [
        ("[" * 100_000 + "]" * 100_000, "nested"),
        ('{"verts": [[' + "9" * 5000 + ", 0], [1, 0], [0, 1]]}", "number"),
        ('{"verts": [[' + "9" * 300 + ", 0], [1, 0], [0, 1]]}", "verts"),
        ('{"verts": [[1e15, 0], [1e15, 1], [1.0001e15, 1]]}', "verts"),
        ('{"verts": [[0, 0], [1, 0], [0, 1]], "room_category": {"k": [[0, 0, 1e300, 1]]}}', "room_category"),
    ],
)
def test_hostile_houseexpo(tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str, word: str) -> None:
    path = tmp_path / "plan.json"
    path.write_text(text)
    line = one_line_error(*cli(capsys, "worlds", "show", str(path))[::2], word)
    assert len(line) < 300


def test_huge_houseexpo_is_not_read(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "plan.json"
    path.write_text('{"verts": [[0, 0], [1, 0], [0, 1]]}')
    with path.open("r+b") as fh:
        fh.truncate(200 << 20)
    one_line_error(*cli(capsys, "worlds", "show", str(path))[::2], "plan.json", "limit")
