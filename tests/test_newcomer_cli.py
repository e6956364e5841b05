"""A newcomer's mistakes on the real command line: each one is a single line and exit code 2 before
anything runs, never a run that quietly is another one than asked for; progress shows as log lines
when stderr is not a terminal; ``--help`` says where an episode starts."""

from __future__ import annotations

import io
import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from fakes.cli import cli, one_line_error
from fakes.servers import FakeVlmServer
from fakes.vlmctx import FAKE_KEY
from vlmexplore.commands.main import build_parser
from vlmexplore.runner.progress import LogTicker

QUICK = ["--world", "tb3_sandbox", "--max-distance", "1", "--quiet"]


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])  # nothing listens there once the socket is closed


def run_cli(*args: str, cwd: Path, timeout: float = 240) -> subprocess.CompletedProcess[str]:
    """The command in its own process, stdout and stderr pipes (not terminals), as in a log or CI."""
    env = {k: v for k, v in os.environ.items() if not k.startswith(("GOOGLE_", "GEMINI_", "OPENAI_", "ANTHROPIC_"))}
    return subprocess.run([sys.executable, "-m", "vlmexplore.commands.main", *args], cwd=cwd, capture_output=True,
                          text=True, timeout=timeout, env=env, check=False)


# --- a selector, or VLM flags, where the run has no use for them ------------------------------------


@pytest.mark.parametrize("method", ["explore_lite", "nbv", "tour"])
@pytest.mark.parametrize("selector", ["vlm", "nearest"])
def test_a_selector_with_a_method_that_has_none_is_refused(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, method: str, selector: str
) -> None:
    out = tmp_path / "run"
    line = one_line_error(capsys, "explore", "--method", method, "--selector", selector, *QUICK, "--out", str(out))
    assert f"--selector {selector}" in line and f"--method {method}" in line and "drop --selector" in line
    assert not out.exists()


def test_a_baseline_without_selector_runs_and_records_none(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    out = tmp_path / "run"
    rc, printed, _ = cli(capsys, "explore", "--method", "explore_lite", *QUICK, "--out", str(out))
    assert rc == 0 and str(out) in printed
    assert json.loads((out / "result.json").read_text())["selector"] == ""


@pytest.mark.parametrize(
    ("flags", "shown"),
    [
        (["--vlm-replay", "runs/earlier"], "--vlm-replay only applies with --selector vlm"),
        (["--vlm-model", "m1", "--vlm-base-url", "http://127.0.0.1:9/v1"], "--vlm-model, --vlm-base-url only apply"),
        (["--selector", "gain", "--vlm-on-error", "stop"], "--selector gain"),
        (["--method", "nbv", "--vlm-provider", "openai"], "--method nbv asks no VLM"),
    ],
)
def test_vlm_flags_without_the_vlm_selector_are_refused(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, flags: list[str], shown: str
) -> None:
    out = tmp_path / "run"
    assert shown in one_line_error(capsys, "explore", *QUICK, *flags, "--out", str(out))
    assert not out.exists()


def test_bench_refuses_vlm_flags_without_the_vlm_method(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    out = tmp_path / "bench"
    line = one_line_error(capsys, "bench", "--worlds", "tb3_sandbox", "--methods", "nearest,nbv",
                          "--vlm-model", "m1", "--out", str(out))
    assert "--vlm-model only applies with --methods vlm" in line and "nearest,nbv" in line
    assert not out.exists()


# --- the provider is checked once, before the first episode or decision -----------------------------


@pytest.mark.parametrize("case", ["unreachable", "model"])
def test_bench_checks_the_vlm_provider_before_any_episode(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch, case: str
) -> None:
    monkeypatch.setenv("OPENAI_API_KEY", FAKE_KEY)
    out = tmp_path / "bench"
    with FakeVlmServer(served=("m1",)) as srv:
        url = f"http://127.0.0.1:{_closed_port()}/v1" if case == "unreachable" else srv.url("openai")
        line = one_line_error(capsys, "bench", "--worlds", "tb3_sandbox,apartment", "--methods", "nearest,vlm",
                              "--seeds", "2", "--vlm-provider", "openai", "--vlm-base-url", url,
                              "--vlm-model", "m2", "-q", "--out", str(out))
        assert not srv.posts()  # no episode asked the model anything
    assert ("--vlm-base-url" if case == "unreachable" else "--vlm-model") in line
    assert FAKE_KEY not in line
    assert not out.exists()  # no folder of failed episodes


@pytest.fixture(scope="module")
def tiny_set(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from vlmexplore.decisions.make import make_set

    out = tmp_path_factory.mktemp("sets") / "tiny"
    make_set(["tb3_sandbox"], [0], out, overrides=["limits.max_distance_m=3"], progress=False)
    return out


@pytest.mark.parametrize("case", ["unreachable", "model"])
def test_decisions_score_checks_every_model_before_scoring(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch, tiny_set: Path, case: str
) -> None:
    monkeypatch.setenv("OPENAI_API_KEY", FAKE_KEY)
    out = tmp_path / "score"
    with FakeVlmServer(served=("m1",)) as srv:
        url = f"http://127.0.0.1:{_closed_port()}/v1" if case == "unreachable" else srv.url("openai")
        # the second model is the wrong one: found before the first model or nearest scores anything
        line = one_line_error(capsys, "decisions", "score", str(tiny_set), "--selector", "nearest,vlm",
                              "--vlm-provider", "openai", "--vlm-base-url", url, "--vlm-model", "m1",
                              "--vlm-model", "m2", "-q", "--out", str(out))
        assert not srv.posts()
    assert ("--vlm-base-url" if case == "unreachable" else "'m2'") in line
    assert not out.exists()


def test_decisions_score_refuses_vlm_flags_without_a_vlm(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    line = one_line_error(capsys, "decisions", "score", "--selector", "nearest", "--vlm-model", "m1",
                          "--out", str(tmp_path / "score"))
    assert "--vlm-model only applies with --selector vlm" in line


# --- progress when stderr is not a terminal ---------------------------------------------------------


@pytest.mark.slow
def test_bench_and_report_print_progress_lines_not_a_bar(tmp_path: Path) -> None:
    out = tmp_path / "bench"
    done = run_cli("bench", "--worlds", "tb3_sandbox", "--methods", "nearest,explore_lite", "--seeds", "1",
                   "--max-distance", "2", "--no-animation", "--out", str(out), cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-2000:]
    err = done.stderr
    assert "\r" not in err and "|" not in err, err[-1000:]  # no tqdm bar redrawn in a log
    lines = err.strip().splitlines()
    assert lines[0].startswith("bench: 0/2 episodes (0 already done), 0 ok, 0 failed on ")
    assert any(x.startswith("report: ") for x in lines), lines
    assert all(x.startswith(("bench: ", "report: ")) for x in lines), lines
    assert done.stdout.startswith("bench: 2 episodes (0 already done, 2 ok, 0 failed)")

    again = run_cli("report", str(out), "--no-animation", cwd=tmp_path)
    assert again.returncode == 0, again.stderr[-2000:]
    assert "report: reading episodes" in again.stderr and "\r" not in again.stderr
    assert again.stdout.startswith("report: ") and again.stdout.strip().endswith("report.html")
    quiet = run_cli("report", str(out), "--no-animation", "-q", cwd=tmp_path)
    assert quiet.returncode == 0 and not quiet.stderr


def test_explore_prints_progress_lines_not_a_bar(tmp_path: Path) -> None:
    done = run_cli("explore", "--world", "tb3_sandbox", "--max-distance", "2", "--out", str(tmp_path / "run"),
                   cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-2000:]
    lines = done.stderr.strip().splitlines()
    assert lines[0].startswith("progress: starting tb3_sandbox with nearest, seed 0, into ")
    assert lines[1:] and all(x.startswith("progress: coverage ") for x in lines[1:]), lines
    assert "\r" not in done.stderr


def test_a_log_ticker_repeats_its_line_while_a_step_takes_long() -> None:
    buf = io.StringIO()
    ticker = LogTicker("job", buf, period_s=0.05)
    ticker.set("step 1 of 2")
    time.sleep(0.6)  # one long step: the line comes again, with the time so far
    ticker.set("step 2 of 2")
    ticker.close()
    n = len(buf.getvalue().splitlines())
    time.sleep(0.2)
    lines = buf.getvalue().splitlines()
    assert len(lines) == n  # nothing after close()
    assert len(lines) >= 3 and lines[0] == "job: step 1 of 2 (0 s)"
    assert all(x.startswith("job: step ") and x.endswith(" s)") for x in lines)


# --- --help says where an episode starts, and shows real defaults only ------------------------------


def _help(*prog: str) -> str:
    parser = build_parser()
    for name in prog:
        parser = next(a for a in parser._actions if a.choices and name in a.choices).choices[name]  # type: ignore[union-attr,index]
    return " ".join(parser.format_help().split())


def test_explore_help_says_where_the_episode_starts() -> None:
    text = _help("explore")
    assert "The robot starts at the world's start, the pose 'vlmexplore worlds show WORLD' prints" in text
    assert "unless --start gives one or --random-start lets --seed choose one" in text
    assert "--method frontier only; default: nearest" in text


@pytest.mark.parametrize("prog", [("decisions", "score"), ("decisions", "make"), ("bench",), ("explore",)])
def test_help_shows_no_empty_defaults(prog: tuple[str, ...]) -> None:
    text = _help(*prog)
    for empty in ("(default: None)", "(default: [])", "(default: False)", "(default: )"):
        assert empty not in text, f"{' '.join(prog)} --help shows {empty}"


def test_bench_help_says_its_vlm_flags_go_with_the_vlm_method() -> None:
    assert "VLM (only with --methods vlm; docs/vlm.md)" in _help("bench")
    assert "VLM (only with --selector vlm; docs/vlm.md)" in _help("explore")


# --- explore's flags: -q as the other commands take it, its help names every world form ---------------


def test_explore_takes_dash_q_and_prints_only_the_summary(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    rc, out, err = cli(capsys, "explore", "--world", "tb3_sandbox", "--max-distance", "1", "-q",
                       "--out", str(tmp_path / "ep"))
    assert rc == 0 and err == "" and out.count("\n") == 1 and " -> " in out


def test_an_unknown_flag_points_to_the_sub_command_s_help(capsys: pytest.CaptureFixture[str]) -> None:
    line = one_line_error(capsys, "explore", "--quite")
    assert line.startswith("vlmexplore explore: error:") and line.endswith("(see vlmexplore explore --help)")
    line = one_line_error(capsys, "worlds", "show", "office", "--pgn", "x.png")
    assert line.endswith("(see vlmexplore worlds show --help)")


def test_explore_help_names_the_generated_form(capsys: pytest.CaptureFixture[str]) -> None:
    rc, out, _ = cli(capsys, "explore", "--help")
    text = " ".join(out.split())
    assert rc == 0 and "generated:STYLE[:SEED[:WxH]]" in text and "generated:office:7:25x18" in text


def test_the_first_progress_line_comes_before_the_simulator_loads(capsys: pytest.CaptureFixture[str],
                                                                   tmp_path: Path) -> None:
    rc, _, err = cli(capsys, "explore", "--world", "tb3_sandbox", "--max-distance", "1", "--out", str(tmp_path / "e"))
    assert rc == 0
    assert err.splitlines()[0] == f"progress: starting tb3_sandbox with nearest, seed 0, into {tmp_path / 'e'}"


def test_worlds_show_names_a_map_as_the_report_does(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    """``.../aws_bookstore/map.yaml`` is ``aws_bookstore`` in ``worlds show`` as in episode folders."""
    from vlmexplore.worlds.label import world_label

    folder = tmp_path / "aws_bookstore"
    folder.mkdir()
    (folder / "map.pgm").write_bytes(b"P5\n4 4\n255\n" + bytes([254] * 16))
    (folder / "map.yaml").write_text("image: map.pgm\nresolution: 0.5\norigin: [0, 0, 0]\n")
    rc, out, _ = cli(capsys, "worlds", "show", str(folder / "map.yaml"), "--json")
    assert rc == 0 and json.loads(out)["name"] == "aws_bookstore" == world_label(str(folder / "map.yaml"))
    rc, out, _ = cli(capsys, "worlds", "show", str(folder / "map.yaml"))
    assert out.splitlines()[0].split() == ["world", "aws_bookstore"]


def test_building_the_parser_loads_no_heavy_library() -> None:
    """Every ``vlmexplore`` call builds the parser of every command: none of them may pull in the
    numeric or imaging libraries (seconds of start-up on a busy machine) before a command runs."""
    code = ("import sys; from vlmexplore.commands.main import build_parser; build_parser(); "
            "print(' '.join(m for m in ('numpy', 'scipy', 'PIL', 'cv2', 'numba', 'matplotlib', 'skimage', 'tcod', "
            "'tqdm', 'ray', 'openai', 'anthropic', 'google.genai') if m in sys.modules))")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(Path(__file__).resolve().parents[1] / "src"),
                                                        os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.split() == []
