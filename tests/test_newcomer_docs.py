"""The repository stands on its own: every path the documentation names exists in a clone, and no
file speaks of how the project was built (machine paths, people, a tracker's numbers)."""

from __future__ import annotations

import re
import shlex
from collections.abc import Iterator
from pathlib import Path

import pytest

from vlmexplore.commands.main import build_parser

ROOT = Path(__file__).resolve().parents[1]
DOCS = sorted([ROOT / "README.md", ROOT / "CONTRIBUTING.md", *(ROOT / "docs").glob("*.md")])
BENCHMARKS = sorted((ROOT / "benchmarks").glob("*.py"))

# a repo-relative path: docs/x.md, src/..., benchmarks/x.py, tests/..., .ci/run (not part of a longer path)
REPO_PATH = re.compile(r"(?<![\w/.~-])((?:docs|src|benchmarks|tests|\.ci)/[\w.*/<>-]*[\w/*>])")
# the files a guide tells the reader to create (src/vlmexplore/selectors/myselector.py, tests/test_<area>_...)
NEW_FILE = re.compile(r"(^my|<)")


def named_paths(text: str) -> list[str]:
    return sorted({m.group(1).rstrip(".") for m in REPO_PATH.finditer(text)})


def resolves(path: str) -> bool:
    name = path.rstrip("/").rsplit("/", 1)[-1]
    if NEW_FILE.search(name):  # a file to be made: its folder must exist
        return (ROOT / path.rstrip("/")).parent.is_dir()
    if "*" in path:
        return any(ROOT.glob(path))
    return (ROOT / path).exists()


def test_the_scanner_finds_paths_and_tells_a_missing_one() -> None:
    text = "See docs/worlds.md, `src/vlmexplore/runner/`, run benchmarks/bench_sim.py; not runs/x or a/docs/y.md."
    assert named_paths(text) == ["benchmarks/bench_sim.py", "docs/worlds.md", "src/vlmexplore/runner/"]
    assert resolves("docs/worlds.md") and resolves("src/vlmexplore/selectors/myselector.py")
    assert not resolves("docs/no-such-page.md") and not resolves("src/vlmexplore/nosuch/mything.py")


@pytest.mark.parametrize("doc", [*DOCS, *BENCHMARKS], ids=lambda p: p.relative_to(ROOT).as_posix())
def test_every_path_a_document_names_exists(doc: Path) -> None:
    missing = [p for p in named_paths(doc.read_text(encoding="utf-8")) if not resolves(p)]
    assert not missing, f"{doc.relative_to(ROOT)} names paths a clone does not have: {missing}"


def test_the_documents_are_found() -> None:
    names = {p.relative_to(ROOT).as_posix() for p in DOCS}
    assert {"README.md", "CONTRIBUTING.md", "docs/worlds.md", "docs/evaluation.md"} <= names


# --- every command the documents show is one the command line takes ---------------------------------

CODE_BLOCK = re.compile(r"```[\w-]*\n(.*?)```", re.DOTALL)  # any language: a block never pairs with the wrong fence


def shown_commands(text: str) -> Iterator[list[str]]:
    """The arguments of every ``vlmexplore ...`` command in the text's code blocks (continued lines
    joined, comments, ``VAR=value`` prefixes and ``&``/``&&``/``|`` chains handled); synopsis lines
    (``[--json]``, ``a|b``) are left out."""
    for block in CODE_BLOCK.findall(text):
        for line in re.sub(r"\\\n\s*", " ", block).splitlines():
            for part in re.split(r"\s(?:&&|&|\|\||;|\|)\s", line):
                try:
                    words = shlex.split(part, comments=True)
                except ValueError:
                    continue
                while words and re.match(r"^[A-Z_]+=", words[0]):
                    words.pop(0)
                if words and words[0] == "vlmexplore" and not any("[" in w or "|" in w for w in words):
                    yield words[1:]


def test_the_command_finder_reads_a_block() -> None:
    text = "```bash\nGEMINI_API_KEY=... vlmexplore explore --world office  # run\nvlmexplore report \\\n  out\n```"
    assert list(shown_commands(text)) == [["explore", "--world", "office"], ["report", "out"]]


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_every_command_a_document_shows_parses(doc: Path, capsys: pytest.CaptureFixture[str]) -> None:
    for argv in shown_commands(doc.read_text(encoding="utf-8")):
        try:
            build_parser().parse_args(argv)
        except SystemExit as exc:
            assert not exc.code, f"{doc.relative_to(ROOT)}: `vlmexplore {' '.join(argv)}`: {capsys.readouterr().err}"


def test_readme_says_where_an_episode_starts() -> None:
    text = " ".join((ROOT / "README.md").read_text(encoding="utf-8").split())
    assert "The robot starts at the world's start, the pose `vlmexplore worlds show office` prints" in text
    assert "`--start X,Y[,YAW]` gives another one, and `--random-start` lets `--seed` choose a safe one" in text
    assert "--random-start" in text.split("## Commands", 1)[1]  # the bench example varies the start


# words that would speak of how the work was organised; written in pieces so this file does not match
_FORBIDDEN = [
    ("a machine path", r"/" + r"work/|/" + r"tmp/fresh"),
    ("the lead", r"\bthe " + r"lead\b"),
    ("an issue number", r"\bissues? ?#?" + r"\d+\b|\(#" + r"\d+\)"),
    ("who built it", r"\bengine" + r"ers?\b|\bcoordin" + r"ator\b|\bwork sess" + r"ions?\b"),
]
TEXT_SUFFIXES = {".py", ".md", ".txt", ".toml", ".yaml", ".yml", ".cfg", ".ini", ".sh", ""}
SKIP_DIRS = {".git", ".venv", "venv", "build", "dist", "__pycache__", ".mypy_cache", ".ruff_cache", ".pytest_cache",
             "runs", "node_modules"}


def _project_files() -> list[Path]:
    out = []
    for top in ("README.md", "CONTRIBUTING.md", "NOTICE", "pyproject.toml", "docs", "src", "tests", "benchmarks", ".ci"):
        base = ROOT / top
        items = [base] if base.is_file() else base.rglob("*") if base.is_dir() else []
        for p in items:
            if p.is_file() and p.suffix in TEXT_SUFFIXES and not SKIP_DIRS & set(p.relative_to(ROOT).parts):
                out.append(p)
    return sorted(out)


def test_no_file_speaks_of_how_it_was_built() -> None:
    found = []
    for path in _project_files():
        if path == Path(__file__).resolve():
            continue
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            continue
        for what, pattern in _FORBIDDEN:
            for m in re.finditer(pattern, text, flags=re.IGNORECASE):
                line = text.count("\n", 0, m.start()) + 1
                found.append(f"{path.relative_to(ROOT)}:{line}: {what} ({m.group(0)!r})")
    assert not found, "\n".join(found[:20])
