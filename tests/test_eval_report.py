"""``vlmexplore report`` on a folder of episodes, and report.html in a real headless browser."""

from __future__ import annotations

import csv
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from test_eval_synth import hand_path, write_episode
from vlmexplore.commands.main import main
from vlmexplore.eval.report import build_report

CHROMIUM = Path("/usr/bin/chromium")


@pytest.fixture(scope="module")
def bench_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("episodes")
    rng = np.random.default_rng(7)
    for w in ("alpha", "beta"):
        for m, sel in (("frontier", "vlm"), ("frontier", "nearest"), ("nbv", "")):
            for seed in range(2):
                path = hand_path() + rng.normal(0, 0.01, size=(len(hand_path()), 2))
                path = path[: len(path) * (3 + seed) // 4]  # seed 0 stops short: a different coverage
                label = sel or m
                write_episode(root / "nested" / f"{w}__{label}__seed{seed}", world=w, method=m, selector=sel,
                              seed=seed, path=path, radius=1.5)
    write_episode(root / "alpha__nbv__seed2", world="alpha", method="nbv", selector="", seed=2, status="failed")
    (root / ".partial-alpha__nbv__seed3-1-aa").mkdir()
    (root / ".partial-alpha__nbv__seed3-1-aa" / "result.json").write_text("{}")
    assert main(["report", str(root)]) == 0
    return root


def test_report_files(bench_dir: Path) -> None:
    with (bench_dir / "results.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 13  # the temp folder is not an episode
    for col in ("world", "method", "seed", "coverage", "distance_m", "termination", "status", "d90_m", "t90_s"):
        assert col in rows[0]
    assert {r["method"] for r in rows} == {"vlm", "nearest", "nbv"}
    assert sum(r["status"] == "failed" for r in rows) == 1
    table = (bench_dir / "table.md").read_text()
    # Table I: mean ± std over the two finished seeds of each cell
    ok = [r for r in rows if r["world"] == "alpha" and r["method"] == "vlm"]
    cov = [100 * float(r["coverage"]) for r in ok]
    assert f"{np.mean(cov):.2f} ± {np.std(cov, ddof=1):.2f}" in table
    assert "alpha Dist. (m)" in table and "failed: 1" in table
    figs = bench_dir / "figures"
    for name in ("fig5_scatter.png", "fig6_coverage.png", "paths_alpha.png", "revisits_beta.png"):
        with Image.open(figs / name) as im:
            assert im.width > 300 and im.height > 200
    gifs = sorted(figs.glob("anim_*.gif"))
    assert len(gifs) == 2
    with Image.open(gifs[0]) as im:
        assert im.n_frames > 10
    html = (bench_dir / "report.html").read_text()
    srcs = re.findall(r'<img src="([^"]+)"', html)
    assert len(srcs) >= 8 and all((bench_dir / s).exists() for s in srcs)


def test_paths_figure_colours(bench_dir: Path) -> None:
    """Figures 7/9: light grey explored, dark grey unexplored, white, blue path, red scale bar."""
    with Image.open(bench_dir / "figures" / "paths_alpha.png") as im:
        px = np.asarray(im.convert("RGB")).reshape(-1, 3).astype(int)
    def share(rgb: tuple[int, int, int], tol: int = 12) -> float:
        return float(np.mean(np.abs(px - np.array(rgb)).max(axis=1) <= tol))
    assert share((212, 212, 212)) > 0.05  # explored
    assert share((97, 97, 97)) > 0.01  # unexplored (the 1.5 m radius leaves some)
    assert share((0, 0, 255), 40) > 0.001  # path
    assert share((255, 0, 0), 40) > 0.0002  # scale bar


def test_report_embed_is_self_contained(bench_dir: Path, tmp_path: Path) -> None:
    made = build_report(bench_dir, tmp_path / "out", animate=False, embed=True)
    html = Path(made["html"]).read_text()
    assert 'src="figures/' not in html and html.count('src="data:image/png;base64,') >= 6


def test_report_on_empty_folder(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["report", str(tmp_path)]) == 2
    assert "no episode folders" in capsys.readouterr().err


@pytest.mark.browser
@pytest.mark.skipif(not CHROMIUM.exists(), reason="needs /usr/bin/chromium (apt-get install chromium)")
def test_report_html_in_headless_chromium(bench_dir: Path, tmp_path: Path) -> None:
    # a copy next to the original (same relative links) with a probe that reports the loaded images
    html = (bench_dir / "report.html").read_text()
    probe = ("<script>window.addEventListener('load',function(){var im=[].slice.call(document.images);"
             "var ok=im.filter(function(i){return i.complete&&i.naturalWidth>0;}).length;"
             "document.title='loaded '+ok+' of '+im.length;});</script>")
    page = bench_dir / "report_probe.html"
    page.write_text(html.replace("</body>", probe + "</body>"))
    profile = tmp_path / "profile"
    cmd = [str(CHROMIUM), "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
           "--disable-background-networking", "--disable-component-update", "--disable-sync",
           f"--user-data-dir={profile}", "--virtual-time-budget=10000", "--dump-dom", page.resolve().as_uri()]
    try:
        out = subprocess.run(cmd, capture_output=True, text=True, timeout=90)
    finally:
        page.unlink()
        shutil.rmtree(profile, ignore_errors=True)
    m = re.search(r"<title>loaded (\d+) of (\d+)</title>", out.stdout)
    assert m, f"no probe title in the DOM; stderr: {out.stderr[-500:]}"
    loaded, total = int(m.group(1)), int(m.group(2))
    assert total >= 8 and loaded == total
    assert "Total distance traveled vs. final exploration percentage" in out.stdout
