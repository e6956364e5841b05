"""The offline decision benchmark: make a set from rollout episodes, score selectors and a VLM on it."""

from __future__ import annotations

import json
import shutil
import statistics
from pathlib import Path

import pytest

from fakes.servers import Act, FakeVlmServer, Request, text
from fakes.vlmctx import FAKE_KEY
from vlmexplore.commands.main import main
from vlmexplore.decisions.fmt import DecisionSetError, builtin_set, read_set
from vlmexplore.decisions.make import make_set
from vlmexplore.decisions.score import Contender, regret_of, score_set

MORE_DECISIONS = ["loop.sweep_candidates=5"]


@pytest.fixture(scope="module")
def small_set(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("sets") / "office"
    make_set(["office"], [0], out, overrides=MORE_DECISIONS, progress=False)
    return out


def _rows(folder: Path) -> list[dict]:
    return [json.loads(x) for x in (folder / "scores.jsonl").read_text().splitlines()]


def test_a_set_holds_what_a_vlm_is_sent_and_the_cost_of_every_candidate(small_set: Path) -> None:
    ds = read_set(small_set)
    assert len(ds.decisions) >= 3
    assert (small_set / "README.md").read_text().startswith("# A vlmexplore decision set")
    for d in ds.decisions:
        n = len(d["candidates"])
        assert n >= 2 and len(d["files"]["frontiers"]) == n
        assert ds.image(d, "f0").shape == (384, 512, 3)  # vlm.frontier_image_px of the default preset
        assert ds.image(d, "map").ndim == 3
        assert min(d["regret_m"]) == 0.0 and d["regret_m"][d["best"]] == 0.0
        # The recorded robot followed the rollout: its own choices have regret 0.
        assert regret_of(d, d["chosen"]) == (0.0, True)
    orders = [[d["order"] for d in g] for g in ds.episodes()]
    assert all(o == list(range(len(o))) for o in orders)


def test_the_rollouts_own_choices_score_zero_through_a_vlm(small_set: Path, tmp_path: Path,
                                                          monkeypatch: pytest.MonkeyPatch) -> None:
    ds = read_set(small_set)
    answers = [d["best"] for d in ds.decisions]
    monkeypatch.setenv("OPENAI_API_KEY", FAKE_KEY)
    k = [0]

    def act(req: Request) -> Act:
        i = answers[k[0]]
        k[0] += 1
        return text(f"{i}\nThe rollout's choice.")

    with FakeVlmServer(act) as srv:  # type: ignore[arg-type]
        summary = score_set(small_set, [Contender("vlm", "vlm", ["vlm.provider=openai", f"vlm.base_url={srv.url('openai')}"])],
                            tmp_path / "score", progress=False)
    row = summary["contenders"][0]
    assert row["decisions"] == len(ds.decisions) and row["mean_regret_m"] == 0.0 and row["best_share"] == 1.0
    assert row["calls"] == len(ds.decisions) and row["tokens_in"] > 0
    text_out = (tmp_path / "score" / "vlm" / "scores.jsonl").read_text() + (tmp_path / "score" / "summary.json").read_text()
    assert FAKE_KEY not in text_out


def test_scripted_answers_get_exactly_their_regret(small_set: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    ds = read_set(small_set)
    monkeypatch.setenv("OPENAI_API_KEY", FAKE_KEY)

    def act(req: Request) -> Act:
        n = req.n_images_last_turn() - 1  # frontier images (the map is one of them)
        return text(f"{n - 1}\nThe last one.")

    with FakeVlmServer(act) as srv:  # type: ignore[arg-type]
        summary = score_set(small_set, [Contender("vlm", "vlm", ["vlm.provider=openai", f"vlm.base_url={srv.url('openai')}"])],
                            tmp_path / "score", progress=False)
    expected = [d["regret_m"][len(d["candidates"]) - 1] for d in ds.decisions]
    rows = _rows(tmp_path / "score" / "vlm")
    assert [r["regret_m"] for r in rows] == pytest.approx(expected)
    assert summary["contenders"][0]["mean_regret_m"] == pytest.approx(statistics.fmean(expected), abs=1e-3)
    # The chat is one per episode: a later request carries the earlier turns.
    assert max(len(r.messages()) for r in srv.posts()) > 1


def test_random_matches_the_mean_regret_over_candidates(small_set: Path, tmp_path: Path) -> None:
    ds = read_set(small_set)
    means = []
    for seed in range(40):
        s = score_set(small_set, [Contender("random", "random")], tmp_path / f"r{seed}", seed=seed, progress=False)
        means.append(s["contenders"][0]["mean_regret_m"])
    expected = statistics.fmean(statistics.fmean(d["regret_m"]) for d in ds.decisions)
    sem = statistics.stdev(means) / len(means) ** 0.5
    assert abs(statistics.fmean(means) - expected) <= 4 * sem + 1e-6
    assert s["references"][1]["mean_regret_m"] == pytest.approx(expected, abs=1e-3)


def test_an_interrupted_score_resumes_and_scores_each_decision_once(small_set: Path, tmp_path: Path,
                                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    import vlmexplore.decisions.score as score

    real = score._make_selector
    calls = [0]

    def interrupting(*args, **kwargs):  # type: ignore[no-untyped-def]
        sel = real(*args, **kwargs)
        inner = sel.choose

        def choose(ctx):  # type: ignore[no-untyped-def]
            calls[0] += 1
            if calls[0] == 3:
                raise KeyboardInterrupt
            return inner(ctx)

        sel.choose = choose
        return sel

    monkeypatch.setattr(score, "_make_selector", interrupting)
    out = tmp_path / "score"
    with pytest.raises(KeyboardInterrupt):
        score_set(small_set, [Contender("nearest", "nearest")], out, progress=False)
    assert len(_rows(out / "nearest")) == 2
    monkeypatch.setattr(score, "_make_selector", real)
    score_set(small_set, [Contender("nearest", "nearest")], out, progress=False)
    ids = [r["id"] for r in _rows(out / "nearest")]
    assert sorted(ids) == sorted(d["id"] for d in read_set(small_set).decisions)
    assert len(ids) == len(set(ids))


def test_a_set_of_another_version_is_refused_in_one_line(small_set: Path, tmp_path: Path,
                                                         capsys: pytest.CaptureFixture[str]) -> None:
    copy = tmp_path / "old"
    shutil.copytree(small_set, copy)
    lines = (copy / "manifest.jsonl").read_text().splitlines()
    head = json.loads(lines[0])
    head["version"] = 99
    (copy / "manifest.jsonl").write_text("\n".join([json.dumps(head), *lines[1:]]) + "\n")
    with pytest.raises(DecisionSetError, match="version 99"):
        read_set(copy)
    assert main(["decisions", "score", str(copy), "--selector", "nearest", "--out", str(tmp_path / "s"), "-q"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "version" in err[0]


@pytest.mark.slow
def test_make_and_score_end_to_end_with_a_fake_openai_server(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                             capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setenv("OPENAI_API_KEY", FAKE_KEY)
    out = tmp_path / "set"
    assert main(["decisions", "make", "--worlds", "apartment", "--seeds", "1", "--out", str(out),
                 "--set", MORE_DECISIONS[0], "--image-format", "jpeg"]) == 0
    with FakeVlmServer(lambda req: text("0\nThe first."), served=("m1", "m2")) as srv:
        rc = main(["decisions", "score", str(out), "--selector", "nearest,random,vlm", "--vlm-provider", "openai",
                   "--vlm-base-url", srv.url("openai"), "--vlm-model", "m1", "--vlm-model", "m2",
                   "--out", str(tmp_path / "score"), "-q"])
    assert rc == 0
    shown = capsys.readouterr().out
    for label in ("nearest", "random", "vlm:openai:m1", "vlm:openai:m2", "rollout (reference)", "off-policy"):
        assert label in shown
    summary = json.loads((tmp_path / "score" / "summary.json").read_text())
    assert [c["contender"] for c in summary["contenders"]] == ["nearest", "random", "vlm:openai:m1", "vlm:openai:m2"]
    models = {r.body.get("model") for r in srv.posts()}
    assert {"m1", "m2"} <= models


def test_the_builtin_set_is_readable() -> None:
    ds = read_set(builtin_set())
    assert len(ds.decisions) >= 10
    assert len(ds.episodes()) >= 2
