"""The paper's revisit histogram on hand-made paths."""

from __future__ import annotations

import numpy as np
import pytest

from vlmexplore.eval.revisit import resample_path, revisit_counts, revisit_histogram


def line(a: tuple[float, float], b: tuple[float, float], step: float = 0.013) -> np.ndarray:
    a_, b_ = np.asarray(a, float), np.asarray(b, float)
    n = max(1, int(np.ceil(np.hypot(*(b_ - a_)) / step)))
    return a_ + (b_ - a_) * (np.arange(n + 1) / n)[:, None]


def polyline(*corners: tuple[float, float]) -> np.ndarray:
    parts = [line(a, b) for a, b in zip(corners[:-1], corners[1:], strict=True)]
    return np.vstack([parts[0]] + [p[1:] for p in parts[1:]])


def test_resample_spacing_and_turns_in_place() -> None:
    path = polyline((0, 0), (1, 0), (1, 1))
    path = np.vstack([path[:40], np.repeat(path[40:41], 30, axis=0), path[40:]])  # stand still
    pts = resample_path(path, 0.1)
    assert len(pts) == 21
    gaps = np.hypot(*np.diff(pts, axis=0).T)
    assert gaps.max() <= 0.1 + 1e-9 and gaps.min() > 0.07  # chord at the corner is shorter
    assert resample_path(np.zeros((0, 2))).shape == (0, 2)
    assert len(resample_path(np.array([[1.0, 2.0]]))) == 1


def test_straight_line_all_zero() -> None:
    counts = revisit_counts(line((0, 0), (7.3, 2.1)))
    assert len(counts) > 70 and not counts.any()


def test_out_and_back_return_counted_once() -> None:
    path = polyline((0, 0), (5, 0), (0, 0))
    counts = revisit_counts(path)
    out_n = 51  # 0 .. 5 m
    assert not counts[:out_n].any()
    back = counts[out_n:]
    assert back.max() == 1
    # only the U-turn apex (the points leading into it) may stay at 0
    assert (back == 1).sum() >= len(back) - 2
    assert (back[2:] == 1).all()


def test_out_and_back_with_turn_in_place_at_the_end() -> None:
    out = line((0, 0), (3, 0))
    spin = np.repeat(out[-1:], 50, axis=0) + np.random.default_rng(0).normal(0, 0.002, (50, 2))
    path = np.vstack([out, spin, out[::-1]])
    counts = revisit_counts(path)
    hist = revisit_histogram(counts)
    assert len(hist) == 2  # nothing counted twice
    assert hist[1] >= 28  # the return (3 m) counted once


def test_loop_twice_and_three_times() -> None:
    square = [(0, 0), (2, 0), (2, 2), (0, 2), (0, 0)]
    twice = polyline(*square, *square[1:])
    counts = revisit_counts(twice)
    lap = 80  # 8 m per lap at 0.1 m
    assert not counts[:lap].any()
    assert counts[lap] == 1  # closing the loop revisits the start
    assert (counts[lap + 1 : -1] == 1).all()  # the second lap
    assert counts[-1] == 2  # the start, reached a third time
    thrice = polyline(*square, *square[1:], *square[1:])
    c3 = revisit_counts(thrice)
    assert (c3[2 * lap + 1 : -1] == 2).all()
    assert revisit_histogram(c3).tolist()[:1] == [lap]


def test_spinning_in_place_and_inching_are_not_revisits() -> None:
    rng = np.random.default_rng(1)
    spin = np.array([[2.0, 3.0]]) + rng.normal(0, 0.003, size=(2000, 2))  # pose jitter while turning
    assert not revisit_counts(spin).any()
    inch = line((0, 0), (2, 0), step=0.002) + rng.normal(0, 0.004, size=(1001, 2))
    assert not revisit_counts(inch).any()


def test_crossing_paths_count_only_the_crossing() -> None:
    path = polyline((0, 0), (2, 0), (2, 1), (1, 1), (1, -1))
    counts = revisit_counts(path)
    assert counts.max() == 1 and 1 <= (counts == 1).sum() <= 2


def test_parameters_validated() -> None:
    with pytest.raises(ValueError):
        resample_path(np.zeros((3, 2)), 0.0)
    with pytest.raises(ValueError):
        revisit_counts(line((0, 0), (1, 0)), radius_m=0.2, exclude_radius_m=0.1)
