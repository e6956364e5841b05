"""The report keeps apart what behaves differently: presets, config values, replays; damaged
episodes are left out of the figures with a note; one group is not bold; Figure 5's axis span."""

from __future__ import annotations

import csv
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from vlmexplore.commands.main import main
from vlmexplore.eval.groups import group_label, variant
from vlmexplore.eval.plots import _span

WORLD = "tb3_sandbox"


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One world explored with `nearest` under each preset, and once with a config value changed."""
    root = tmp_path_factory.mktemp("presets")
    for name, extra in (("default", []), ("paper", ["--preset", "paper"]),
                        ("nosweep", ["--set", "loop.final_sweep=false"])):
        assert main(["explore", "--world", WORLD, "--selector", "nearest", "--out", str(root / name), *extra]) == 0
    return root


def rows_of(folder: Path) -> list[dict[str, str]]:
    with (folder / "results.csv").open() as fh:
        return list(csv.DictReader(fh))


def table_rows(folder: Path) -> list[str]:
    table = (folder / "table.md").read_text()
    first = table.split("## Other metrics")[0]
    return [line for line in first.splitlines() if line.startswith("| ") and not line.startswith("| Method")]


def test_a_default_and_a_paper_run_of_one_world_are_two_rows(runs: Path, tmp_path: Path) -> None:
    two = tmp_path / "two"
    for name in ("default", "paper"):
        shutil.copytree(runs / name, two / name)
    assert main(["report", "--no-animation", str(two), "--quiet"]) == 0
    lines = table_rows(two)
    assert len(lines) == 2
    assert lines[0].startswith("| nearest (default) |") and lines[1].startswith("| nearest (paper) |")
    covs = {r["preset"]: float(r["coverage"]) for r in rows_of(two)}
    for line, preset in zip(lines, ("default", "paper"), strict=True):
        assert f"{100 * covs[preset]:.2f}" in line  # each row is its own run, not a mean of both
    assert "Seeds per cell: 1." in (two / "table.md").read_text()
    html = (two / "report.html").read_text()
    assert html.count("presets: default, paper") >= 3  # Figures 5, 6 and the paths name the presets
    assert {r["group"] for r in rows_of(two)} == {"nearest (default)", "nearest (paper)"}


def test_a_changed_config_value_is_its_own_row(runs: Path, tmp_path: Path) -> None:
    both = tmp_path / "both"
    for name in ("default", "nosweep"):
        shutil.copytree(runs / name, both / name)
    assert main(["report", "--no-animation", str(both), "--quiet"]) == 0
    groups = sorted(r["group"] for r in rows_of(both))
    assert groups == ["nearest (default)", "nearest (default, loop.final_sweep=False)"]
    assert len(table_rows(both)) == 2


def test_a_replay_is_marked_and_not_another_seed(runs: Path, tmp_path: Path) -> None:
    root = tmp_path / "replayed"
    shutil.copytree(runs / "default", root / "live")
    shutil.copytree(runs / "default", root / "again")
    for name, replay_of in (("live", ""), ("again", str(root / "live"))):
        res = json.loads((root / name / "result.json").read_text())
        res["selector"] = "vlm"
        res["config"]["vlm"]["provider"] = "replay" if replay_of else "openai"
        res["vlm"] = {"answered": 3, "replay_of": replay_of}
        (root / name / "result.json").write_text(json.dumps(res))
    assert main(["report", "--no-animation", str(root), "--quiet"]) == 0
    groups = {r["folder"]: r["group"] for r in rows_of(root)}
    assert groups["again"] == "vlm (default, replay)"
    assert groups["live"] == "vlm (default, vlm.provider=openai)"
    assert {r["replay"] for r in rows_of(root)} == {"True", "False"}
    assert "Seeds per cell: 1." in (root / "table.md").read_text()


def test_one_group_is_not_bold_and_two_have_one_best(runs: Path, tmp_path: Path) -> None:
    one = tmp_path / "one"
    shutil.copytree(runs / "default", one / "default")
    assert main(["report", "--no-animation", str(one), "--quiet"]) == 0
    assert "**" not in "\n".join(table_rows(one))
    shutil.copytree(runs / "paper", one / "paper")
    assert main(["report", "--no-animation", str(one), "--quiet"]) == 0
    assert sum("**" in line for line in table_rows(one)) == 1


def test_a_damaged_episode_is_left_out_of_the_figures_with_a_note(runs: Path, tmp_path: Path) -> None:
    root = tmp_path / "damaged"
    shutil.copytree(runs / "default", root / "good")
    shutil.copytree(runs / "paper", root / "cut")
    (root / "cut" / "episode.npz").write_bytes((root / "cut" / "episode.npz").read_bytes()[:100])  # disk full
    assert main(["report", "--no-animation", str(root), "--quiet"]) == 0
    table = (root / "table.md").read_text()
    assert "## Episodes not drawn" in table and "cut: left out of the figures (episode.npz unreadable" in table
    assert len(rows_of(root)) == 2  # its numbers are still in the table
    assert (root / "figures" / f"paths_{WORLD}.png").exists()


def test_groups_from_result_json() -> None:
    base = {"preset": "default", "selector": "nearest", "method": "frontier",
            "config": {"preset": "default", "loop": {"final_sweep": True}, "vlm": {"record": False, "model": "x"}}}
    assert variant(base) == ""  # vlm.* is not read by `nearest`, recording changes no decision
    assert group_label("nearest", base) == "nearest (default)"
    assert group_label("nearest", {}) == "nearest"


@pytest.mark.parametrize("values", [[99.86, 100.0], [50.0, 50.1], [0.0, 0.5], [20.0, 90.0]])
def test_figure_5_spans_at_least_ten_points(values: list[float]) -> None:
    lo, hi = _span(values, 10.0)
    assert hi - lo >= 10.0 - 1e-9 and 0.0 <= lo and hi <= 102.0
    assert lo <= min(values) and max(values) <= hi
    assert np.isclose(hi - lo, 10.0) or values == [20.0, 90.0]


def test_a_contender_label_does_not_repeat_its_model() -> None:
    res = {"preset": "default", "selector": "vlm", "method": "frontier",
           "config": {"preset": "default", "vlm": {"provider": "openai", "model": "gpt-4o", "temperature": 0.5}}}
    assert group_label("vlm:openai:gpt-4o", res) == "vlm:openai:gpt-4o (default, vlm.temperature=0.5)"
    assert group_label("vlm", res) == "vlm (default, vlm.model=gpt-4o vlm.provider=openai vlm.temperature=0.5)"
