"""``--executor ray`` on a local Ray: the same folders, failures recorded, resumable."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from vlmexplore.eval.bench import plan_bench, run_bench
from vlmexplore.eval.executors import CRASH_MESSAGE

pytest.importorskip("ray")

FAKE = "test_eval_synth:fake_runner"


@pytest.mark.ray
@pytest.mark.slow
@pytest.mark.filterwarnings("ignore")  # Ray's own deprecation and resource warnings
def test_ray_executor_runs_resumes_and_records_crashes(tmp_path: Path) -> None:
    out = tmp_path / "out"
    plan = plan_bench("good,bad,crash", "nearest", 2, out, runner=FAKE)
    stats = run_bench(plan, workers=2, executor="ray", progress=False)
    assert (stats["ok"], stats["failed"]) == (2, 4)
    results = {p.name: json.loads((p / "result.json").read_text()) for p in out.iterdir() if "__" in p.name}
    assert len(results) == 6 and not [p for p in out.iterdir() if p.name.startswith(".partial-")]
    assert results["good__nearest__seed1"]["status"] == "ok"
    assert (out / "good__nearest__seed1" / "episode.npz").exists()
    assert "cannot load world" in results["bad__nearest__seed0"]["error"]
    assert results["crash__nearest__seed0"]["error"].startswith(CRASH_MESSAGE)
    again = plan_bench("good,bad,crash,good2", "nearest", 2, out, runner=FAKE)
    assert len(again.skipped) == 6 and [t.key for t in again.tasks] == ["good2__nearest__seed0", "good2__nearest__seed1"]
    stats2 = run_bench(again, workers=2, executor="ray", progress=False)
    assert stats2["ok"] == 2 and stats2["skipped"] == 6
