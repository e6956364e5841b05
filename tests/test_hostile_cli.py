"""Mistakes and hostile input on the command line: one line on stderr, exit code 2, no traceback.

Usage errors, unknown names (with the nearest one suggested), starts that do not fit the map,
output folders that cannot or must not be written, and the checks bench makes before its first
episode.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from fakes.cli import cli, one_line_error
from vlmexplore.commands.main import build_parser
from vlmexplore.core.errors import UserError
from vlmexplore.eval.bench import bench_lock

# --- names: the nearest one is suggested ----------------------------------------------------------


@pytest.mark.parametrize(
    ("args", "near"),
    [
        (["explor"], "explore"),
        (["explore", "--method", "nbvv"], "nbv"),
        (["explore", "--method", "Explore_Lite"], "explore_lite"),
        (["explore", "--selector", "neerest"], "nearest"),
        (["explore", "--preset", "papr"], "paper"),
        (["worlds", "shwo"], "show"),
    ],
)
def test_unknown_choice_suggests_the_nearest(
    capsys: pytest.CaptureFixture[str], args: list[str], near: str
) -> None:
    line = one_line_error(capsys, *args)
    assert f"did you mean {near!r}?" in line
    assert "--help" in line  # and where to look for the rest


def test_unknown_world_suggests_and_lists_the_forms(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    line = one_line_error(capsys, "explore", "--world", "ofice", "--out", str(tmp_path / "ep"), "--quiet")
    assert "did you mean 'office'?" in line and "generated:STYLE" in line and "WxH" in line
    assert not (tmp_path / "ep").exists()


def test_usage_error_is_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    line = one_line_error(capsys, "explore", "--seed", "abc")
    assert "--seed" in line and "usage:" not in line


# --- --help ---------------------------------------------------------------------------------------


def _parsers(
    parser: argparse.ArgumentParser, prog: str = "vlmexplore"
) -> list[tuple[str, argparse.ArgumentParser]]:
    out = [(prog, parser)]
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                out.extend(_parsers(sub, f"{prog} {name}"))
    return out


@pytest.mark.parametrize("prog", [name for name, _ in _parsers(build_parser())])
def test_every_flag_has_help_and_shows_its_default(prog: str) -> None:
    parser = dict(_parsers(build_parser()))[prog]
    text = parser.format_help()
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction) or action.help == argparse.SUPPRESS:
            continue
        name = "/".join(action.option_strings) or action.dest
        assert action.help, f"{prog} {name} has no help"
        default = action.default
        if action.option_strings and default not in (None, False, [], "", argparse.SUPPRESS):
            assert f"default: {default}" in " ".join(text.split()) or "default" in action.help, (
                f"{prog} --help does not show the default of {name}"
            )
    assert "``" not in text, f"{prog} --help shows docstring markup"


# --- bench's lock -----------------------------------------------------------------------------------


def test_bench_lock_is_removed_and_refuses_a_second_bench(tmp_path: Path) -> None:
    with bench_lock(tmp_path):
        assert (tmp_path / ".bench.lock").exists()
        with pytest.raises(UserError, match="another bench"):
            with bench_lock(tmp_path):
                pass
        assert (tmp_path / ".bench.lock").exists()
    assert not (tmp_path / ".bench.lock").exists()
    (tmp_path / ".bench.lock").write_text("12345")  # left by a bench that was killed
    with bench_lock(tmp_path):
        pass
    assert not (tmp_path / ".bench.lock").exists()


# --- starts ---------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "form", [["--start", "-1,2"], ["--start=-1,2"], ["--start", "-1e308,1e308"], ["--start", "999,999"]]
)
def test_start_outside_the_map_gives_its_extent(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, form: list[str]
) -> None:
    line = one_line_error(
        capsys, "explore", "--world", "office", *form, "--out", str(tmp_path / "ep"), "--quiet"
    )
    assert "outside the map of office: x in [" in line and "], y in [" in line
    assert "expected one argument" not in line
    assert not (tmp_path / "ep").exists()


def test_negative_start_inside_the_map_is_accepted(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    image = np.full((200, 200), 254, dtype=np.uint8)  # 10 x 10 m of free floor from (-5, -5)
    image[[0, -1], :] = 0
    image[:, [0, -1]] = 0
    Image.fromarray(image).save(tmp_path / "floor.pgm")
    (tmp_path / "floor.yaml").write_text("image: floor.pgm\nresolution: 0.05\norigin: [-5.0, -5.0, 0.0]\n")
    rc, out, err = cli(
        capsys, "worlds", "show", str(tmp_path / "floor.yaml"), "--start", "-1,-2.5,-0.5", "--json"
    )
    assert rc == 0, err
    assert json.loads(out)["start"] == pytest.approx([-1.0, -2.5, -0.5])


def _start_of(folder: Path) -> list[float]:
    return [float(v) for v in json.loads((folder / "result.json").read_text())["start"]]


def test_explore_starts_where_worlds_show_says(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    rc, out, _ = cli(capsys, "worlds", "show", "office", "--json")
    shown = json.loads(out)["start"]
    for seed in ("0", "5"):
        folder = tmp_path / f"s{seed}"
        rc, _, err = cli(
            capsys,
            "explore",
            "--world",
            "office",
            "--seed",
            seed,
            "--max-distance",
            "0.2",
            "--out",
            str(folder),
            "--quiet",
        )
        assert rc == 0, err
        assert _start_of(folder) == pytest.approx(shown, abs=1e-6)
    rc, out, _ = cli(capsys, "worlds", "show", "office", "--seed", "5", "--json")
    seeded = json.loads(out)["start"]
    assert seeded != pytest.approx(shown, abs=1e-3)
    folder = tmp_path / "random"
    rc, _, err = cli(
        capsys,
        "explore",
        "--world",
        "office",
        "--seed",
        "5",
        "--random-start",
        "--max-distance",
        "0.2",
        "--out",
        str(folder),
        "--quiet",
    )
    assert rc == 0, err
    assert _start_of(folder) == pytest.approx(seeded, abs=1e-6)


# --- output folders -------------------------------------------------------------------------------


def _bad_out(tmp_path: Path, kind: str) -> tuple[str, str]:
    """(the --out argument, a word the message must hold)."""
    if kind == "file":
        (tmp_path / "afile").write_text("mine")
        return str(tmp_path / "afile"), "is a file"
    if kind == "under a file":
        (tmp_path / "afile").write_text("mine")
        return str(tmp_path / "afile" / "sub"), "is a file"
    if kind == "device":
        return os.devnull, "device"
    if kind == "unwritable":
        if Path("/proc/self").is_dir():  # a folder no one may write in, even root
            return "/proc/vlmexplore-out", "cannot write"
        if os.geteuid() == 0:
            pytest.skip("no folder is unwritable for root here")
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o500)
        return str(ro / "out"), "cannot write"
    raise AssertionError(kind)


BAD_OUTS = ["file", "under a file", "device", "unwritable"]


@pytest.mark.parametrize("kind", BAD_OUTS)
def test_explore_bad_out(capsys: pytest.CaptureFixture[str], tmp_path: Path, kind: str) -> None:
    out, word = _bad_out(tmp_path, kind)
    assert word in one_line_error(capsys, "explore", "--world", "office", "--out", out, "--quiet")


@pytest.mark.parametrize("kind", BAD_OUTS)
def test_bench_bad_out(capsys: pytest.CaptureFixture[str], tmp_path: Path, kind: str) -> None:
    out, word = _bad_out(tmp_path, kind)
    assert word in one_line_error(capsys, "bench", "--worlds", "office", "--seeds", "1", "--out", out, "-q")


@pytest.mark.parametrize("kind", BAD_OUTS)
def test_report_bad_out(capsys: pytest.CaptureFixture[str], tmp_path: Path, kind: str) -> None:
    out, word = _bad_out(tmp_path, kind)
    (tmp_path / "eps").mkdir()
    assert word in one_line_error(capsys, "report", str(tmp_path / "eps"), "--out", out)


def test_explore_keeps_a_users_files_without_force(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    folder = tmp_path / "mine"
    folder.mkdir()
    (folder / "map.png").write_bytes(b"my picture")
    args = ["explore", "--world", "office", "--max-distance", "0.2", "--out", str(folder), "--quiet"]
    line = one_line_error(capsys, *args)
    assert "not empty" in line and "--force" in line
    assert (folder / "map.png").read_bytes() == b"my picture"
    rc, _, err = cli(capsys, *args, "--force")
    assert rc == 0, err
    line = one_line_error(capsys, *args)  # now an episode: still --force to write over it
    assert "already holds an episode" in line
    rc, _, err = cli(capsys, *args, "--force")
    assert rc == 0, err


def test_report_into_a_users_folder_needs_force(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    (tmp_path / "eps").mkdir()
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "table.txt").write_text("mine")
    assert "--force" in one_line_error(capsys, "report", str(tmp_path / "eps"), "--out", str(mine))


# --- bench checks everything before its first episode ---------------------------------------------


@pytest.mark.parametrize(
    ("args", "word"),
    [
        (["--worlds", "office,ofice"], "did you mean 'office'?"),
        (["--worlds", "../no/such/worlds"], "no such world file or folder"),
        (["--methods", "nearest,nbvv"], "did you mean 'nbv'?"),
        (["--methods", "vlm", "--vlm-provider", "opneai"], "did you mean 'openai'?"),
        (["--set", "sim.robot_radius_m=3"], "robot_radius_m"),
        (["--seeds", "x"], "--seeds"),
    ],
)
def test_bench_mistakes_are_found_before_any_episode(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, args: list[str], word: str
) -> None:
    out = tmp_path / "bench"
    full = ["bench", "--worlds", "office", "--seeds", "1", "--no-report", "-q", "--out", str(out), *args]
    assert word in one_line_error(capsys, *full)
    assert not out.exists()


def test_bench_into_a_users_folder_needs_force(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    (tmp_path / "notes.txt").write_text("mine")
    line = one_line_error(capsys, "bench", "--worlds", "nowhere", "--out", str(tmp_path), "-q")
    assert "--force" in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]


def test_a_folder_of_earlier_runs_is_reused_without_force(tmp_path: Path) -> None:
    from vlmexplore.runner.outdir import check_out_dir

    episode = tmp_path / "bench1" / "office__nearest__seed0"
    episode.mkdir(parents=True)
    (episode / "result.json").write_text("{}")
    (tmp_path / "notes.txt").write_text("mine")
    assert check_out_dir(tmp_path, kind="bench") == tmp_path  # episodes below: a bench resumes there
    assert check_out_dir(tmp_path, kind="report") == tmp_path
    with pytest.raises(UserError, match="already holds an episode"):
        check_out_dir(episode, kind="episode")
    assert check_out_dir(episode, kind="episode", force=True) == episode


def test_a_long_start_is_cut_in_the_message(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    line = one_line_error(capsys, "explore", "--start", "9" * 400 + ",1", "--out", str(tmp_path / "ep"))
    assert "--start" in line and len(line) < 200
