"""Signals and full disks, on the real CLI in a subprocess.

SIGTERM and SIGHUP (a supervisor, a scheduler, ``timeout``, a closed terminal) end ``explore`` and
``bench`` as Ctrl-C does: every file written, the termination and the signal recorded, the exit
status 128 + the signal's number. A write that fails (the file-size limit stands in for a full
disk: writes then fail with EFBIG, as they fail with ENOSPC on a full one) is one line naming the
file, exit 1, and leaves no file that a later run would take for a whole one.
"""

from __future__ import annotations

import json
import os
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from vlmexplore.runner.outdir import EPISODE_FILES

ROOT = Path(__file__).resolve().parents[1]
WRITTEN = ("config.yaml", "trajectory.csv", "coverage.csv", "episode.npz", "map.png", "result.json",
           "decisions.jsonl")


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "src"), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return env


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "vlmexplore.commands.main", *args]


def _wait_for(pred: object, proc: subprocess.Popen[str], timeout_s: float = 120.0) -> None:
    t0 = time.monotonic()
    while not pred():  # type: ignore[operator]
        assert proc.poll() is None, "the command ended before the signal was sent"
        assert time.monotonic() - t0 < timeout_s, "the command never got there"
        time.sleep(0.05)


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP])
def test_a_stop_signal_ends_explore_as_ctrl_c_does(tmp_path: Path, sig: signal.Signals) -> None:
    out = tmp_path / "ep"
    proc = subprocess.Popen(_cli("explore", "--world", "large_building", "--out", str(out)), env=_env(),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stderr is not None
    first = proc.stderr.readline()  # the first progress line: the episode runs
    assert first.startswith("progress:"), first
    _wait_for(lambda: (out / "decisions.jsonl.partial").stat().st_size > 0
              if (out / "decisions.jsonl.partial").exists() else False, proc)
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 128 + sig, (proc.returncode, stderr[-2000:])
    assert "Traceback" not in stderr
    assert stdout.startswith("interrupted: coverage"), stdout
    for name in WRITTEN:
        assert (out / name).is_file(), name
    assert not (out / "decisions.jsonl.partial").exists()
    result = json.loads((out / "result.json").read_text())
    assert result["termination"] == "interrupted" and result["interrupted_by"] == sig.name
    lines = (out / "decisions.jsonl").read_text().splitlines()
    decided = [line for line in lines if line.startswith('{"decision": ')]  # the rest: events, outcomes
    assert lines and len(decided) == result["decisions"]  # every decision's line kept
    assert [p.name for p in out.iterdir() if p.name.startswith(".")] == []  # no temp file left


def test_sigterm_stops_a_bench_and_says_what_was_kept(tmp_path: Path) -> None:
    out = tmp_path / "bench"
    args = _cli("bench", "--worlds", "tb3_sandbox,large_building", "--seeds", "1", "--workers", "1",
                "--out", str(out), "-q", "--no-report")
    proc = subprocess.Popen(args, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _wait_for(lambda: (out / "tb3_sandbox__nearest__seed0" / "result.json").exists(), proc)
    time.sleep(0.5)  # the second episode is running
    proc.send_signal(signal.SIGTERM)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 143, stderr[-2000:]
    assert "Traceback" not in stderr
    line = stderr.strip().splitlines()[-1]
    assert "SIGTERM" in line and "1 of 2 episodes finished and kept" in line and "same command again" in line
    assert sorted(p.name for p in out.iterdir()) == ["tb3_sandbox__nearest__seed0"]  # no partial folder, no lock


def _limited(limit: int) -> object:
    def pre() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    return pre


@pytest.mark.parametrize(
    ("limit", "failing"),
    [(1_000, "config.yaml"), (12_000, "decisions.jsonl"), (60_000, "trajectory.csv"), (142_500, "map.png")],
)
def test_a_full_disk_is_one_line_naming_the_file(tmp_path: Path, limit: int, failing: str) -> None:
    """Each limit lets the files before ``failing`` through (office: config.yaml 5 kB, decisions 22 kB,
    trajectory 140 kB, map.png 145 kB)."""
    out = tmp_path / "ep"
    proc = subprocess.run(_cli("explore", "--world", "office", "--out", str(out), "-q"), env=_env(),
                          capture_output=True, text=True, timeout=300, preexec_fn=_limited(limit))  # noqa: PLW1509
    assert proc.returncode == 1, proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("vlmexplore: error: cannot write "), lines[:5]
    assert lines[0].split(": ")[2].endswith(f"{out / failing}") or f"{out / failing}" in lines[0], lines[0]
    names = {p.name for p in out.iterdir()} if out.exists() else set()
    assert "result.json" not in names  # nothing says the episode is whole
    assert not {n for n in names if n.startswith(".")}  # no temp file left
    assert names <= set(EPISODE_FILES)
    if failing == "decisions.jsonl":
        assert "decisions.jsonl" not in names and "decisions.jsonl.partial" in names  # the torn file keeps its name


def test_force_removes_the_earlier_episode_and_keeps_the_users_files(tmp_path: Path) -> None:
    out = tmp_path / "ep"
    run = _cli("explore", "--world", "tb3_sandbox", "--out", str(out), "-q")
    assert subprocess.run(run, env=_env(), capture_output=True, timeout=300).returncode == 0
    # what an earlier VLM run leaves beside its result, and files of the user's
    (out / "vlm" / "images").mkdir(parents=True)
    for rel in ("vlm/exchanges.jsonl", "vlm/0001_request.json", "vlm/images/0000_map.png",
                "vlm/images/decision_0001_strip.jpg", "vlm/summary.json", ".map.png.x1y2z3"):
        (out / rel).write_text("old")
    (out / "notes.txt").write_text("mine")
    (out / "vlm" / "mine.txt").write_text("mine too")
    old = (out / "result.json").read_text()
    proc = subprocess.run(_cli("explore", "--world", "tb3_sandbox", "--method", "nbv", "--out", str(out), "-q",
                               "--force"), env=_env(), capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert json.loads((out / "result.json").read_text())["method"] == "nbv" and (out / "result.json").read_text() != old
    left = sorted(p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file())
    assert left == sorted([*WRITTEN, "notes.txt", "vlm/mine.txt"])


def test_a_full_disk_in_a_bench_fails_the_episode_in_one_line(tmp_path: Path) -> None:
    """map.png (145 kB for office) does not fit: the episode is recorded failed with the file named,
    never published as whole; the bench goes on and says so."""
    out = tmp_path / "bench"
    proc = subprocess.run(_cli("bench", "--worlds", "office", "--seeds", "1", "--workers", "1", "--out", str(out),
                               "-q", "--no-report"), env=_env(), capture_output=True, text=True, timeout=300,
                          preexec_fn=_limited(142_500))  # noqa: PLW1509
    assert proc.returncode == 1, proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr
    failed = [line for line in proc.stderr.splitlines() if line.startswith("failed: ")]
    assert len(failed) == 1 and "cannot write" in failed[0] and "map.png: File too large" in failed[0]
    result = json.loads((out / "office__nearest__seed0" / "result.json").read_text())
    assert result["status"] == "failed" and "map.png" in result["error"]
    assert not (out / "office__nearest__seed0" / "map.png").exists()


@pytest.mark.parametrize("delay_s", [0.3, 0.8, 1.5])
def test_a_sigterm_at_any_moment_leaves_no_folder_or_a_whole_one(tmp_path: Path, delay_s: float) -> None:
    out = tmp_path / "ep"
    proc = subprocess.Popen(_cli("explore", "--world", "office", "--out", str(out), "-q"), env=_env(),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(delay_s)
    proc.send_signal(signal.SIGTERM)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode in (143, -signal.SIGTERM), stderr[-2000:]  # -15: before Python set its handler
    assert "Traceback" not in stderr
    names = {p.name for p in out.iterdir()} if out.exists() else set()
    assert names in (set(), set(WRITTEN)), names
    if names:
        assert json.loads((out / "result.json").read_text())["interrupted_by"] == "SIGTERM"


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="no /dev/full here")
def test_a_full_standard_output_is_one_line(tmp_path: Path) -> None:
    with open("/dev/full", "w") as full:
        proc = subprocess.run(_cli("worlds", "list"), env=_env(), stdout=full, stderr=subprocess.PIPE, text=True,
                              timeout=120)
    assert proc.returncode == 1
    assert proc.stderr.strip() == "vlmexplore: error: cannot write the output: No space left on device"


def test_sigterm_while_the_vlm_thinks_ends_the_episode_with_its_record(tmp_path: Path) -> None:
    """The signal reaches the episode inside a request that would take a minute: the episode ends
    at once, interrupted, with its folder and the VLM's record."""
    from fakes.servers import FakeVlmServer, slow
    from fakes.vlmctx import FAKE_KEY

    out = tmp_path / "ep"
    with FakeVlmServer(default=slow(60)) as srv:
        env = {**_env(), "OPENAI_API_KEY": FAKE_KEY}
        proc = subprocess.Popen(_cli("explore", "--world", "office", "--selector", "vlm", "--vlm-provider", "openai",
                                     "--vlm-base-url", srv.url("openai"), "--vlm-model", srv.model_id, "--out", str(out),
                                     "-q"),
                                env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        _wait_for(lambda: bool(srv.posts()), proc)  # the first decision is being asked
        t0 = time.monotonic()
        proc.send_signal(signal.SIGTERM)
        stdout, stderr = proc.communicate(timeout=60)
        waited = time.monotonic() - t0
    assert proc.returncode == 143, stderr[-2000:]
    assert "Traceback" not in stderr and waited < 30  # not the minute the request would take
    result = json.loads((out / "result.json").read_text())
    assert result["termination"] == "interrupted" and result["interrupted_by"] == "SIGTERM"
    assert (out / "vlm").is_dir() and (out / "decisions.jsonl").is_file()
    assert stdout.startswith("interrupted: ")
