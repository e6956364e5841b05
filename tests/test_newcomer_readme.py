"""The README's cheap commands run, from any folder, and print what the README says they print.

The quick start's example line is compared with what ``vlmexplore explore --world office`` prints
(all but the wall time, the real-time factor and the folder's time stamp, which vary); the
"selector chose N of M goals" explanation beside it must use the same numbers; every other
``worlds`` / ``explore`` / ``oracle`` command of the README's blocks that needs no network, no key
and no placeholder path runs in an empty folder with exit code 0.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from fakes.cli import cli
from test_newcomer_docs import shown_commands

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")
EXAMPLE = re.compile(r"It prints one line.*?```text\n(.*?)\n```", re.DOTALL)
VARYING = re.compile(r"in [0-9.]+ s \([0-9]+x real time\) -> runs/[0-9]{8}-[0-9]{6}-")
BIG_WORLDS = ("large", "warehouse", "office_large")


def _example_line() -> str:
    m = EXAMPLE.search(README)
    assert m, "the README shows the quick start's output in a ```text block after 'It prints one line'"
    return m.group(1).strip()


def _masked(line: str) -> str:
    return VARYING.sub("in T s (Rx real time) -> runs/STAMP-", line)


def test_the_quick_start_prints_what_the_readme_shows(capsys: pytest.CaptureFixture[str], tmp_path: Path,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    assert ["explore", "--world", "office"] in list(shown_commands(README))
    monkeypatch.chdir(tmp_path)  # any folder: the default world needs no file
    rc, out, err = cli(capsys, "explore", "--world", "office")
    assert rc == 0, err[-2000:]
    printed = out.strip()
    assert _masked(printed) == _masked(_example_line())


def test_the_goal_count_is_explained_with_the_example_s_numbers() -> None:
    chosen, total = map(int, re.search(r"the selector chose (\d+) of (\d+) goals", _example_line()).groups())
    text = " ".join(README.split())
    assert f'"The selector chose {chosen} of {total} goals": {chosen} goals were a choice' in text
    assert f"the other {total - chosen} had a single candidate" in text


def _cheap(argv: list[str]) -> bool:
    if not argv or argv[0] not in ("worlds", "explore", "oracle"):
        return False
    text = " ".join(argv)
    return "vlm" not in text and "path/to" not in text and not any(w in text for w in BIG_WORLDS)


CHEAP = [argv for argv in shown_commands(README) if _cheap(argv)]


def test_the_cheap_commands_are_found() -> None:
    shown = [" ".join(a) for a in CHEAP]
    assert "worlds list" in shown and any(s.startswith("explore --world depot") for s in shown)
    assert len(CHEAP) >= 6


@pytest.mark.parametrize("argv", CHEAP, ids=lambda a: " ".join(a)[:60])
def test_a_readme_command_runs_from_any_folder(argv: list[str], capsys: pytest.CaptureFixture[str],
                                               tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    rc, out, err = cli(capsys, *argv, *(["-q"] if argv[0] == "explore" else []))
    assert rc == 0, f"vlmexplore {' '.join(argv)}: {err[-2000:]}"
    assert out.strip()
    if argv[0] == "explore":
        assert " -> " in out and "Traceback" not in err


def test_the_catalogue_the_readme_lists_is_the_one_worlds_list_prints(capsys: pytest.CaptureFixture[str]) -> None:
    rc, out, _ = cli(capsys, "worlds", "list")
    assert rc == 0
    names = {line.split()[0] for line in out.strip().splitlines()[1:]}
    listed = re.search(r"Worlds: a name from the catalogue \(([^)]*)\)", " ".join(README.split()))
    assert listed, "the README lists the catalogue's names"
    assert set(re.findall(r"`([a-z0-9_]+)`", listed.group(1))) == names
