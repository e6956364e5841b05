"""Paired comparisons of whole episodes (``bench/report --paired-to``): pairing by world, start and
seed, the failure rule, and a real bench whose paired rows are recomputed from its results.csv."""

from __future__ import annotations

import csv
import inspect
import itertools
import math
from pathlib import Path

import numpy as np
import pytest
from scipy import stats as sps

from vlmexplore.commands.main import main
from vlmexplore.core.errors import UserError
from vlmexplore.eval.paired import paired_comparison
from vlmexplore.util.stats import FAILURE_FACTOR


def seeded(seed: int) -> dict:
    """SciPy >= 1.15 takes ``rng``, older versions the same Generator as ``random_state``."""
    name = "rng" if "rng" in inspect.signature(sps.bootstrap).parameters else "random_state"
    return {name: np.random.default_rng(seed)}


def row(world: str, method: str, seed: int, d95: float, d99: float, distance: float, status: str = "ok") -> dict:
    return {"world": world, "method": method, "preset": "default", "seed": seed, "status": status,
            "distance_m": distance, "d95_m": d95, "d99_m": d99, "folder": f"{world}__{method}__seed{seed}"}


def context(rows: list[dict], start=(0.0, 0.0, 0.0), **per_folder) -> dict:
    return {r["folder"]: {"start": per_folder.get(r["folder"], list(start))} for r in rows}


def test_pairs_need_the_same_world_seed_and_start() -> None:
    rows = [row("a", "nearest", 0, 10, 12, 13), row("a", "gain", 0, 9, 11, 12),
            row("a", "nearest", 1, 10, 12, 13), row("a", "gain", 1, 11, 13, 14),
            row("b", "gain", 0, 5, 6, 7)]  # no nearest on b
    ctx = context(rows, **{"a__gain__seed1": [1.0, 0.0, 0.0]})  # another start than nearest's seed 1
    table = paired_comparison(rows, ctx, "nearest", n_resamples=99)
    pairs95 = [p for p in table.pairs if p["level"] == 95]
    assert [(p["world"], p["seed"]) for p in pairs95] == [("a", 0)]
    assert sorted(table.unpaired) == ["a__gain__seed1", "b__gain__seed0"]
    (s95,) = [s for s in table.summary if s["level"] == 95 and s["scope"] == "all"]
    assert (s95["pairs"], s95["diff_mean_m"], s95["method_lower"]) == (1, -1.0, 1)
    assert math.isnan(s95["diff_low_m"])  # one pair: no interval


def test_failures_are_penalized_within_their_group_and_counted() -> None:
    nan = math.nan
    rows = [row("a", "nearest", 0, 10, 20, 21), row("a", "random", 0, 15, nan, 40),
            row("a", "gain", 0, 12, nan, 30, status="failed"),
            row("a", "nearest", 1, 10, nan, 25), row("a", "random", 1, 11, 18, 19)]
    table = paired_comparison(rows, context(rows), "nearest", n_resamples=99)
    got = {(p["method"], p["seed"]): (p["method_m"], p["baseline_m"], p["method_reached"])
           for p in table.pairs if p["level"] == 99}
    # seed 0: the group's largest distance is random's 40 m driven without reaching 99 %
    assert got[("random", 0)] == (FAILURE_FACTOR * 40, 20, False)
    assert got[("gain", 0)] == (FAILURE_FACTOR * 40, 20, False)  # an error counts as not reached
    # seed 1: nearest failed (25 m driven), random reached at 18 m
    assert got[("random", 1)] == (18, FAILURE_FACTOR * 25, True)
    (s,) = [s for s in table.summary if s["level"] == 99 and s["scope"] == "all" and s["method"] == "random"]
    assert (s["pairs"], s["method_failed"], s["baseline_failed"]) == (2, 1, 1)


def test_unknown_baseline_and_duplicates_are_one_line_errors() -> None:
    rows = [row("a", "nearest", 0, 10, 12, 13), row("a", "gain", 0, 9, 11, 12)]
    with pytest.raises(UserError, match="no rollout episodes"):
        paired_comparison(rows, context(rows), "rollout")
    twice = rows + [dict(rows[1], folder="other/a__gain__seed0")]
    with pytest.raises(UserError, match="two gain episodes of a seed 0"):
        paired_comparison(twice, context(twice), "nearest")


def read_csv(path: Path) -> list[dict[str, str]]:
    with path.open(newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def exact_sign_flip_p(d: np.ndarray) -> float:
    nz = d[d != 0]
    if nz.size == 0:
        return 1.0
    null = np.array([np.mean(np.array(s) * nz) for s in itertools.product([-1, 1], repeat=nz.size)])
    obs = nz.mean()
    return min(1.0, 2 * min(np.mean(null >= obs - 1e-9), np.mean(null <= obs + 1e-9)))


@pytest.mark.slow
def test_bench_paired_to_nearest_matches_its_results_csv(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "bench"
    # a baseline that is not among the methods: refused before anything runs or any folder is made
    assert main(["bench", "--worlds", "tb3_sandbox", "--methods", "random", "--seeds", "2", "--out", str(out),
                 "--paired-to", "nearest"]) == 2
    assert "--paired-to nearest is not one of --methods" in capsys.readouterr().err
    assert main(["bench", "--worlds", "tb3_sandbox", "--methods", "nearest", "--seeds", "2", "--out", str(out),
                 "--paired-to", "nearest", "--no-report"]) == 2
    assert "drop --no-report" in capsys.readouterr().err
    assert not out.exists()

    args = ["bench", "--worlds", "tb3_sandbox", "--methods", "nearest,random,rollout", "--seeds", "2",
            "--random-start", "--workers", "2", "--out", str(out), "--paired-to", "nearest", "--no-animation", "-q"]
    assert main(args) == 0
    results = read_csv(out / "results.csv")
    summary = read_csv(out / "paired.csv")
    pairs = read_csv(out / "pairs.csv")
    md = (out / "paired.md").read_text(encoding="utf-8")
    assert "vlmexplore bench --worlds tb3_sandbox --methods nearest,random,rollout --seeds 2 --random-start" in md
    assert "seeds: 0, 1; starts: random, chosen by the seed" in md and "vlmexplore 0.1.0" in md
    assert "tb3_sandbox" in md and "scipy.stats.bootstrap" in md
    assert "Paired differences to" in (out / "report.html").read_text(encoding="utf-8")

    by = {(r["method"], int(r["seed"])): r for r in results}
    assert len(by) == 6
    for level in (95, 99):
        for method in ("random", "rollout"):
            # the values recomputed from results.csv with the stated rule
            a, b = [], []
            for seed in (0, 1):
                group = [r for r in results if int(r["seed"]) == seed]
                raw = {r["method"]: (r[f"d{level}_m"], float(r["distance_m"])) for r in group}
                worst = max(float(d) if d else total for d, total in raw.values())
                value = {m: float(d) if d else FAILURE_FACTOR * worst for m, (d, _) in raw.items()}
                a.append(value[method])
                b.append(value["nearest"])
            d = np.array(a) - np.array(b)
            (s,) = [s for s in summary if s["scope"] == "all" and s["method"] == method and s["level"] == str(level)]
            assert int(s["pairs"]) == 2
            assert int(s["method_failed"]) == sum(not by[(method, k)][f"d{level}_m"] for k in (0, 1))
            assert float(s["method_mean_m"]) == pytest.approx(np.mean(a), rel=1e-4)
            assert float(s["baseline_mean_m"]) == pytest.approx(np.mean(b), rel=1e-4)
            assert float(s["diff_mean_m"]) == pytest.approx(d.mean(), rel=1e-4, abs=1e-5)
            assert float(s["p_value"]) == pytest.approx(exact_sign_flip_p(d))
            assert int(s["method_lower"]) == int(np.sum(d < 0)) and int(s["baseline_lower"]) == int(np.sum(d > 0))
            if np.all(d == d[0]):
                assert float(s["diff_low_m"]) == float(s["diff_high_m"]) == pytest.approx(d[0])
            else:
                # the interval is SciPy's bootstrap of those differences, reproduced from the stated seed
                ci = sps.bootstrap((d,), np.mean, n_resamples=9999, vectorized=True, method=s["diff_ci"],
                                   **seeded(0)).confidence_interval
                assert float(s["diff_low_m"]) == pytest.approx(ci.low, rel=1e-3, abs=1e-5)
                assert float(s["diff_high_m"]) == pytest.approx(ci.high, rel=1e-3, abs=1e-5)
            mine = [p for p in pairs if p["method"] == method and p["level"] == str(level)]
            assert sorted(int(p["seed"]) for p in mine) == [0, 1]
            for p in mine:
                assert p["method_folder"] == by[(method, int(p["seed"]))]["folder"]
                assert p["baseline_folder"] == by[("nearest", int(p["seed"]))]["folder"]

    # the report alone gives the same numbers; an unknown baseline writes nothing
    before = (out / "paired.csv").read_bytes()
    (out / "paired.csv").unlink()
    assert main(["report", str(out), "--paired-to", "nearest", "--no-animation", "-q"]) == 0
    assert (out / "paired.csv").read_bytes() == before
    stamp = (out / "results.csv").stat().st_mtime_ns
    assert main(["report", str(out), "--paired-to", "gain", "--no-animation", "-q"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("vlmexplore: error: --paired-to gain: no gain episodes")
    assert (out / "results.csv").stat().st_mtime_ns == stamp
