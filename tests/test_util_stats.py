"""util/stats.py: intervals that cover, paired tests that detect, the sample-size formula, the
failure rule and degenerate inputs (no SciPy warning gets through: pytest runs with -W error)."""

import inspect
import math

import numpy as np
import pytest
from scipy import stats as sps

from vlmexplore.util.stats import (
    FAILURE_FACTOR,
    StatsError,
    decisions_needed,
    mean_ci,
    median_ci,
    paired_difference,
    penalize_failures,
    ratio_ci,
    share_ci,
)


@pytest.mark.parametrize("method", ["BCa", "percentile"])
def test_mean_interval_covers_the_true_mean_about_95_percent_of_the_time(method):
    hits, trials = 0, 200
    for seed in range(trials):
        rng = np.random.default_rng(seed)
        x = rng.normal(3.0, 2.0, size=40)
        ci = mean_ci(x, rng, method=method, n_resamples=999)
        assert ci.low < ci.estimate < ci.high
        assert ci.estimate == pytest.approx(x.mean())
        hits += ci.low <= 3.0 <= ci.high
    # Bootstrap intervals undercover a little at n = 40; 200 trials give a binomial sd of 1.5 %.
    assert 0.88 <= hits / trials <= 0.99


def seeded(seed: int) -> dict:
    """SciPy >= 1.15 takes ``rng``, older versions the same Generator as ``random_state``."""
    name = "rng" if "rng" in inspect.signature(sps.bootstrap).parameters else "random_state"
    return {name: np.random.default_rng(seed)}


def test_interval_width_shrinks_like_one_over_root_n_and_matches_the_normal_interval():
    rng = np.random.default_rng(7)
    x = rng.normal(0.0, 1.0, size=1600)
    ci = mean_ci(x, rng)
    half = 1.96 * x.std(ddof=1) / math.sqrt(x.size)
    assert (ci.high - ci.low) / 2 == pytest.approx(half, rel=0.1)
    small = mean_ci(x[:100], rng)
    assert (small.high - small.low) / (ci.high - ci.low) == pytest.approx(4.0, rel=0.25)


def test_same_seed_same_interval_and_the_level_widens_it():
    x = np.random.default_rng(1).exponential(1.0, size=200)
    a = mean_ci(x, np.random.default_rng(5))
    b = mean_ci(x, np.random.default_rng(5))
    assert (a.low, a.high) == (b.low, b.high)
    wide = mean_ci(x, np.random.default_rng(5), level=0.99)
    assert wide.low < a.low and wide.high > a.high


def test_median_interval_with_many_ties_falls_back_without_a_warning():
    # 11 of 20 exactly 0, as regrets are: jackknife medians tie, BCa's acceleration is 0/0.
    x = np.array([0.0] * 11 + [0.3, 0.5, 0.9, 1.2, 2.0, 3.5, 4.0, 8.0, 12.0])
    ci = median_ci(x, np.random.default_rng(0))
    assert ci.estimate == 0.0
    assert ci.method in ("BCa", "percentile")
    assert ci.low <= ci.estimate <= ci.high
    assert math.isfinite(ci.low) and math.isfinite(ci.high)


def test_degenerate_inputs_are_defined():
    rng = np.random.default_rng(0)
    empty = mean_ci([], rng)
    assert empty.n == 0 and math.isnan(empty.estimate) and math.isnan(empty.low)
    one = mean_ci([2.5], rng)
    assert one.estimate == 2.5 and math.isnan(one.low) and math.isnan(one.high) and one.n == 1
    same = median_ci([4.0] * 30, rng)
    assert (same.estimate, same.low, same.high, same.method) == (4.0, 4.0, 4.0, "point")
    with pytest.raises(StatsError, match="1 of 3 are NaN"):
        mean_ci([1.0, float("nan"), 2.0], rng)
    with pytest.raises(StatsError, match="infinite"):
        paired_difference([1.0, 2.0], [1.0, float("inf")], rng)
    with pytest.raises(StatsError, match="unknown bootstrap method"):
        mean_ci([1.0, 2.0], rng, method="bias")
    with pytest.raises(StatsError, match="equal lengths"):
        paired_difference([1.0, 2.0], [1.0], rng)


def test_paired_difference_detects_a_clear_shift_and_not_noise():
    rng = np.random.default_rng(3)
    base = rng.normal(20.0, 5.0, size=60)  # the worlds' spread dwarfs the shift ...
    shifted = base + 1.0 + rng.normal(0.0, 0.5, size=60)  # ... which pairing still sees
    res = paired_difference(shifted, base, rng)
    assert res.diff.estimate == pytest.approx(np.mean(shifted - base))
    assert res.diff.low > 0.7 and res.diff.high < 1.3
    assert res.p_value < 0.001
    d = shifted - base
    assert (res.n, res.n_differing) == (60, 60)
    assert (res.a_lower, res.b_lower) == (np.sum(d < 0), np.sum(d > 0))
    assert not res.exact
    # The unpaired view cannot tell them apart: that is why the comparison is paired.
    assert sps.ttest_ind(shifted, base).pvalue > 0.2

    noise = base + rng.normal(0.0, 0.5, size=60)
    null = paired_difference(noise, base, rng)
    assert null.p_value > 0.05
    assert null.diff.low < 0 < null.diff.high


def test_paired_p_values_are_uniform_under_no_difference():
    ps = []
    for seed in range(60):
        rng = np.random.default_rng(100 + seed)
        a, b = rng.normal(size=25), rng.normal(size=25)
        ps.append(paired_difference(a, b, rng, n_resamples=999).p_value)
    ps = np.array(ps)
    assert 0.0 <= np.mean(ps < 0.05) <= 0.15
    assert 0.35 <= np.median(ps) <= 0.65


def test_exact_sign_flip_matches_the_enumeration_by_hand():
    # 5 pairs differ (the two zeros do not matter): 32 flips, p by counting.
    d = np.array([1.0, 2.0, 0.5, -0.25, 3.0, 0.0, 0.0])
    b = np.full(d.size, 10.0)
    res = paired_difference(b + d, b, np.random.default_rng(0))
    assert res.exact and res.n_differing == 5 and res.n == 7
    nz = d[d != 0]
    signs = np.array(np.meshgrid(*[[-1, 1]] * nz.size)).reshape(nz.size, -1).T
    null = (signs * nz).mean(axis=1)
    obs = nz.mean()
    by_hand = min(1.0, 2 * min(np.mean(null >= obs - 1e-12), np.mean(null <= obs + 1e-12)))
    assert res.p_value == pytest.approx(by_hand)
    assert res.p_value == pytest.approx(4 / 32)


def test_paired_difference_when_nothing_differs():
    res = paired_difference([1.0, 2.0, 3.0], [1.0, 2.0, 3.0], np.random.default_rng(0))
    assert res.p_value == 1.0 and res.n_differing == 0
    assert (res.diff.estimate, res.diff.low, res.diff.high) == (0.0, 0.0, 0.0)
    one = paired_difference([1.0, 2.0, 5.0], [1.0, 2.0, 3.0], np.random.default_rng(0))
    assert (one.p_value, one.n_differing, one.a_lower, one.b_lower) == (1.0, 1, 0, 1)
    none = paired_difference([], [], np.random.default_rng(0))
    assert none.n == 0 and math.isnan(none.p_value)


def test_share_interval_is_wilson():
    ci = share_ci(7, 20)
    assert ci.estimate == pytest.approx(0.35)
    z = sps.norm.ppf(0.975)
    p, n = 0.35, 20
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    assert (ci.low, ci.high) == (pytest.approx(centre - half), pytest.approx(centre + half))
    assert share_ci(0, 10).low == 0.0 and share_ci(10, 10).high == pytest.approx(1.0)
    assert math.isnan(share_ci(0, 0).estimate)
    with pytest.raises(StatsError):
        share_ci(11, 10)


def test_decisions_needed_is_the_hand_formula():
    d = np.array([0.0, 0.0, 1.5, -0.4, 2.2, 0.0, 0.9, 0.0, 3.1, -1.0])
    z = 1.959963984540054 + 0.8416212335729143
    expected = math.ceil((z * d.std(ddof=1) / abs(d.mean())) ** 2)
    assert decisions_needed(d) == expected
    # Halving the effect (same spread) quadruples the pairs needed, give or take the rounding.
    half = d - d.mean() / 2
    assert decisions_needed(half) == pytest.approx(4 * (z * d.std(ddof=1) / d.mean()) ** 2, abs=1)
    assert decisions_needed([1.0, -1.0]) == math.inf
    assert math.isnan(decisions_needed([2.0]))
    assert decisions_needed([0.5, 0.5, 0.5]) == 2  # no spread: the floor of two pairs
    # A stricter test needs more pairs.
    assert decisions_needed(d, alpha=0.01, power=0.9) > expected


def test_failure_rule_counts_failures_worse_than_every_success_of_their_group():
    values = [10.0, 14.0, 9.0, 30.0, 5.0, 7.0]
    reached = [True, True, False, True, False, False]
    groups = ["a", "a", "a", "b", "b", "b"]
    out = penalize_failures(values, reached, groups)
    assert out.tolist() == [10.0, 14.0, FAILURE_FACTOR * 14.0, 30.0, 45.0, 45.0]
    # A failure that drove further than any success is counted from its own distance.
    assert penalize_failures([10.0, 40.0], [True, False]).tolist() == [10.0, 60.0]
    # Nobody reached it: all tie.
    assert penalize_failures([10.0, 40.0], [False, False]).tolist() == [60.0, 60.0]
    assert penalize_failures([3.0], [True]).tolist() == [3.0]
    with pytest.raises(StatsError, match="one flag per distance"):
        penalize_failures([1.0, 2.0], [True])
    with pytest.raises(StatsError, match="NaN"):
        penalize_failures([float("nan")], [False])


def test_ratio_interval_resamples_pairs_together():
    rng = np.random.default_rng(11)
    b = rng.uniform(20.0, 120.0, size=80)  # distances of very different worlds
    a = 1.1 * b * rng.normal(1.0, 0.03, size=80)
    ci = ratio_ci(a, b, rng)
    assert ci.estimate == pytest.approx(a.mean() / b.mean())
    assert 1.08 < ci.low < ci.estimate < ci.high < 1.12
    # Unpaired, the worlds' spread would swamp the 10 %: pairing is what makes it narrow.
    unpaired = sps.bootstrap((a, b), lambda x, y, axis: x.mean(axis) / y.mean(axis), n_resamples=999,
                             vectorized=True, **seeded(0)).confidence_interval
    assert unpaired.high - unpaired.low > 5 * (ci.high - ci.low)
    zero = ratio_ci([1.0, 2.0], [0.0, 2.0], rng)
    assert math.isnan(zero.estimate) and zero.method == "none"
    same = ratio_ci([2.0, 2.0], [1.0, 1.0], rng)
    assert (same.estimate, same.low, same.high) == (2.0, 2.0, 2.0)
