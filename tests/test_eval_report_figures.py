"""report.html's figures: the paper's numbering, the frontier strips (Figure 4(e)), the path legend."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from test_eval_synth import write_episode
from vlmexplore.draw import colours
from vlmexplore.draw.strip import save_strip
from vlmexplore.eval.report import build_report


@pytest.fixture(scope="module")
def report_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("episodes")
    vlm = root / "alpha__vlm__seed0"
    write_episode(vlm, world="alpha", method="frontier", selector="vlm", seed=0)
    shots = [np.full((48, 64, 3), 50 * (i + 1), dtype=np.uint8) for i in range(2)]
    for n in (1, 2):  # the decisions of write_episode both chose frontier 0
        save_strip(vlm / "vlm" / "images", n, shots, 0)
    write_episode(root / "alpha__nearest__seed0", world="alpha", method="frontier", selector="nearest", seed=0)
    build_report(root, animate=False)
    return root


def test_figures_follow_the_papers_numbering(report_dir: Path) -> None:
    html = (report_dir / "report.html").read_text()
    assert "(Figure 5)" in html and "(Figure 6)" in html
    assert "Figures 7 and 9" in html and "Figures 8 and 10" in html
    assert "Figure 4(e)" in html
    assert "(Figure 4)" not in html
    for name in ("fig5_scatter.png", "fig6_coverage.png"):
        assert (report_dir / "figures" / name).exists()
        assert f'src="figures/{name}"' in html


def test_strips_are_copied_and_shown_with_the_choice(report_dir: Path) -> None:
    html = (report_dir / "report.html").read_text()
    srcs = re.findall(r'<img src="(figures/strips/[^"]+)"', html)
    assert [Path(s).name for s in srcs] == ["decision_0001_strip.jpg", "decision_0002_strip.jpg"]
    assert all((report_dir / s).exists() for s in srcs)
    assert "decision 1: frontier 0 chosen (nearest)" in html
    # only the episode that has strips: the nearest run gets none
    assert "nearest seed 0, decision" not in html
    capped = build_report(report_dir, report_dir / "capped", animate=False, max_strips=1)
    assert len(capped["strips"]["alpha"]) == 1 and "the first 1 of 2" in capped["strips"]["alpha"][0][1]
    embedded = build_report(report_dir, report_dir / "embedded", animate=False, embed=True)
    assert "data:image/jpeg;base64," in Path(embedded["html"]).read_text()


def test_paths_figure_has_the_shared_colours_and_a_legend(report_dir: Path) -> None:
    with Image.open(report_dir / "figures" / "paths_alpha.png") as im:
        px = np.asarray(im.convert("RGB")).astype(int)

    def rows_with(rgb: tuple[int, int, int], tol: int = 30) -> np.ndarray:
        return np.flatnonzero((np.abs(px - np.array(rgb)).max(axis=2) <= tol).any(axis=1))

    path = rows_with(colours.TRAJECTORY)
    assert path.size
    end = rows_with(colours.ROBOT)  # the last position, and its legend entry
    assert end.size
    # The legend sits under the panels: swatches of the three coverage shades below the lowest path pixel.
    below = px[path.max() + 1:]
    for rgb in (colours.EXPLORED, colours.UNEXPLORED, colours.SCAN_POINT):
        assert (np.abs(below - np.array(rgb)).max(axis=2) <= 12).sum() > 10, rgb
