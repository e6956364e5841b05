"""Against a real llama.cpp server (llama-cpp-python) with the small text-only model from PyPI,
default settings: ``vlm check`` reports that the model cannot read images, ``explore`` and
``decisions score`` run end to end with no request at its deadline and no unretried 400, and
every count matches the record.

Skipped, with one line, where llama-cpp-python[server] or the model is not installed (as in CI:
the model generates on the CPU, minutes per episode). ``benchmarks/llamacpp.sh`` sets both up in
a virtual environment of its own and runs this file; ``tests/llamacpp.py`` says how to point it
at a server Python and a model of one's own.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import pytest

from llamacpp import ALIAS, llama_server, model_file, server_python
from vlmexplore.commands.main import main

N_CTX = 2048  # small, so that the episode's chat outgrows it within a few decisions


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    python, why = server_python()
    if python is None:
        pytest.skip(why)
    model, why = model_file(python, tmp_path_factory.mktemp("model"))
    if model is None:
        pytest.skip(why)
    with llama_server(python, model, n_ctx=N_CTX, log=tmp_path_factory.mktemp("log") / "server.log") as url:
        yield url


def _exchanges(folder: Path) -> list[dict]:
    out = []
    for f in sorted(folder.rglob("exchanges.jsonl")):
        out.extend(json.loads(x) for x in f.read_text().splitlines())
    return out


def _check_record(ex: list[dict], timeout_s: float = 60.0) -> None:
    assert ex, "no request was recorded"
    assert all(e["model"] == ALIAS for e in ex)  # the model actually used, failed requests too
    errors = [e["error"]["kind"] for e in ex if e["error"]]
    assert "timeout" not in errors and all(e["latency_s"] < timeout_s for e in ex)  # none at its deadline
    assert set(errors) <= {"context_overflow", "bad_reply"}, errors
    for k, e in enumerate(ex):  # a context overflow is followed by the question alone, sent once more
        if e["error"] and e["error"]["kind"] == "context_overflow":
            assert k + 1 < len(ex) and ex[k + 1]["n_turns"] == 1 and ex[k + 1]["step"] == e["step"]


def test_vlm_check_reports_a_text_only_model(server: str, capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["vlm", "check", "--vlm-provider", "openai", "--vlm-base-url", server])
    printed = capsys.readouterr()
    assert rc == 1 and f"serves model {ALIAS}" in printed.out
    lines = printed.err.strip().splitlines()
    assert len(lines) == 1 and "cannot read images" in lines[0]


def test_explore_refuses_a_text_only_model_before_the_run(server: str, tmp_path: Path,
                                                         capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "ep"
    rc = main(["explore", "--world", "tb3_sandbox", "--selector", "vlm", "--vlm-provider", "openai",
               "--vlm-base-url", server, "--out", str(out), "--quiet"])
    lines = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(lines) == 1 and "cannot read images" in lines[0] and not out.exists()


def test_explore_end_to_end(server: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # The text alone, as a text-only model can take it; streamed (the default), so cancellable.
    out = tmp_path / "ep"
    rc = main(["explore", "--world", "tb3_sandbox", "--selector", "vlm", "--vlm-provider", "openai",
               "--vlm-base-url", server, "--vlm-check", "models", "--set", "vlm.send_images=false",
               "--out", str(out), "--quiet"])
    assert rc == 0
    res = json.loads((out / "result.json").read_text())
    ex = _exchanges(out / "vlm")
    _check_record(ex)
    vlm = res["vlm"]
    assert res["vlm_calls"] == vlm["requests"] == len(ex)
    assert vlm["failed_requests"] == sum(e["error"] is not None for e in ex)
    assert vlm["context_resets"] == sum(bool(e["error"]) and e["error"]["kind"] == "context_overflow" for e in ex)
    assert vlm["answered"] + vlm["fallbacks"] == vlm["decisions"]
    assert vlm["invalid_replies"] == res["vlm_invalid_replies"] >= vlm["corrected"]
    assert vlm["model"] == ALIAS
    decided = [json.loads(x) for x in (out / "decisions.jsonl").read_text().splitlines()]
    assert sum(d.get("calls", 0) for d in decided) == len(ex)
    assert f"{vlm['requests']} request" in capsys.readouterr().out


def test_decisions_score_end_to_end(server: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    the_set, out = tmp_path / "set", tmp_path / "score"
    assert main(["decisions", "make", "--worlds", "tb3_sandbox", "--seeds", "1", "--out", str(the_set),
                 "--image-format", "jpeg"]) == 0
    # Unstreamed here, so that the server reports the prompt's size: the whole prompt reached the model.
    rc = main(["decisions", "score", str(the_set), "--selector", "vlm", "--vlm-provider", "openai",
               "--vlm-base-url", server, "--set", "vlm.stream=false", "--set", "vlm.check=models",
               "--set", "vlm.send_images=false",
               "--out", str(out), "-q"])
    assert rc == 0
    ex = _exchanges(out)
    _check_record(ex)
    # The paper's prompt alone is about 250 tokens: every decision's whole prompt reached the model.
    assert all(e["tokens_in"] >= 200 for e in ex if e["kind"] == "decision" and not e["error"])
    rows = [json.loads(x) for f in out.rglob("scores.jsonl") for x in f.read_text().splitlines()]
    assert rows and sum(r["calls"] for r in rows) == len(ex)
    assert not [r for r in rows if r["reason"] in ("fallback:client_error", "fallback:timeout")]
