"""Intervals, paired tests and the failure rule, on SciPy's implementations.

Every interval here comes from ``scipy.stats.bootstrap`` (BCa by default, the percentile method
on request or where BCa is undefined), every paired p-value from ``scipy.stats.permutation_test``
with ``permutation_type="samples"`` (a sign flip of each pair's difference; exact, over all
``2**k`` flips, when that is no more than ``n_resamples``), and proportions from
``scipy.stats.binomtest(...).proportion_ci`` (Wilson). ``ratio_ci`` bootstraps a ratio of
means over pairs (``paired=True``: both values of a pair are drawn together). Nothing resamples
by hand.

Randomness comes only from the ``numpy.random.Generator`` passed in, so a result is
reproducible from its seed.

Degenerate inputs give defined results, never a SciPy warning (pytest treats warnings as errors):

- no values: estimate, low and high are NaN, ``n`` is 0;
- one value: the estimate is that value, low and high are NaN (no spread to measure);
- all values equal: the interval is that point (``low == high == estimate``, method ``"point"``);
- BCa undefined (e.g. a median whose jackknife values all tie): the percentile interval,
  recorded as method ``"percentile"``;
- NaN or infinite values: a ``StatsError`` (a ``ValueError``) saying how many; the caller
  decides what a missing value means (see ``penalize_failures`` for runs that never reach their
  target) and checks data from users before (util sits below ``core``, so this is not a
  ``UserError``: a command that passes user data on catches it or validates first).

The failure rule (``penalize_failures``), one for episode tables and decision scores alike: within
one group of runs compared with each other (the selectors' episodes on one world, start and seed;
or the candidates' continuations of one decision), a run that never reaches the target counts as
``FAILURE_FACTOR`` (1.5) times the largest distance any run of the group drove towards it: the
distance to the target for runs that reached it, the whole distance driven for runs that did not.
A failure therefore always counts as worse than every success of its group, all failures of a
group tie, and none is dropped.
"""

from __future__ import annotations

import inspect
import math
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import stats

FAILURE_FACTOR = 1.5
FAILURE_RULE = (
    "a run that never reaches the target counts as 1.5 x the largest distance any run of its "
    "group drove towards it (to the target if reached, in total if not)"
)
N_RESAMPLES = 9999
Values = Sequence[float] | np.ndarray
# Resamples are drawn in batches of about this many values, so 2000 values x 9999 resamples
# never hold more than a few MB at once.
_BATCH_VALUES = 2_000_000


class StatsError(ValueError):
    """Input these statistics cannot take (non-finite values, unequal lengths, a bad level)."""


@dataclass(frozen=True)
class Interval:
    """A point estimate with its confidence interval (``low <= high``, NaN when undefined).

    ``method`` says how the interval was made: ``"BCa"``, ``"percentile"``, ``"wilson"``,
    ``"point"`` (all values equal) or ``"none"`` (fewer than two values)."""

    estimate: float
    low: float
    high: float
    n: int
    level: float
    method: str

    def as_dict(self, prefix: str = "") -> dict[str, float | int | str]:
        return {
            f"{prefix}estimate": self.estimate,
            f"{prefix}low": self.low,
            f"{prefix}high": self.high,
            f"{prefix}n": self.n,
        }


@dataclass(frozen=True)
class PairedResult:
    """``a - b`` over pairs: the mean difference with its interval and a paired test.

    ``p_value`` is the two-sided sign-flip permutation p (1.0 when no pair differs, NaN with
    no pairs); ``exact`` says whether every sign flip was enumerated; ``n_differing`` counts the
    pairs whose values differ; ``a_better`` / ``b_better`` count pairs where one is lower."""

    diff: Interval
    p_value: float
    n: int
    n_differing: int
    a_lower: int
    b_lower: int
    exact: bool


def _finite(values: Sequence[float] | np.ndarray, what: str = "values") -> np.ndarray:
    x = np.asarray(values, dtype=float).ravel()
    bad = int(np.count_nonzero(~np.isfinite(x)))
    if bad:
        raise StatsError(f"statistics need finite {what}: {bad} of {x.size} are NaN or infinite")
    return x


def _pairs(a: Values, b: Values) -> tuple[np.ndarray, np.ndarray]:
    x, y = _finite(a, "values of a"), _finite(b, "values of b")
    if x.shape != y.shape:
        raise StatsError(f"paired values need equal lengths, got {x.size} and {y.size}")
    return x, y


def _rng_kw(func: Callable[..., Any], rng: np.random.Generator) -> dict[str, Any]:
    """SciPy >= 1.15 takes ``rng``; older versions take the same Generator as ``random_state``."""
    name = "rng" if "rng" in inspect.signature(func).parameters else "random_state"
    return {name: rng}


def _degenerate(data: tuple[np.ndarray, ...], estimate: float, level: float) -> Interval | None:
    n = int(data[0].size)
    if n == 0:
        return Interval(math.nan, math.nan, math.nan, 0, level, "none")
    if n == 1:
        return Interval(estimate, math.nan, math.nan, 1, level, "none")
    if all(np.all(x == x[0]) for x in data):
        return Interval(estimate, estimate, estimate, n, level, "point")
    return None


def _bootstrap(
    data: tuple[np.ndarray, ...],
    statistic: Callable[..., Any],
    rng: np.random.Generator,
    level: float,
    method: str,
    n_resamples: int,
) -> Interval:
    """``scipy.stats.bootstrap`` of ``statistic`` over one sample, or over pairs (rows resampled
    together) when ``data`` holds two; BCa falls back to percentile where SciPy finds it undefined."""
    if method not in ("BCa", "percentile", "basic"):
        raise StatsError(f"unknown bootstrap method {method!r}: BCa, percentile or basic")
    if not 0 < level < 1:
        raise StatsError(f"the confidence level must be between 0 and 1, got {level}")
    n = int(data[0].size)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # an empty mean is NaN, as documented
        estimate = float(statistic(*data, axis=-1)) if n else math.nan
    degenerate = _degenerate(data, estimate, level)
    if degenerate is not None:
        return degenerate
    batch = max(1, _BATCH_VALUES // n)
    methods = [method] if method == "percentile" else [method, "percentile"]
    for m in methods:
        with warnings.catch_warnings():
            warnings.simplefilter("error", stats.DegenerateDataWarning)
            warnings.simplefilter("error", RuntimeWarning)
            try:
                res = stats.bootstrap(
                    data,
                    statistic,
                    n_resamples=n_resamples,
                    batch=batch,
                    vectorized=True,
                    paired=len(data) > 1,
                    confidence_level=level,
                    method=m,
                    **_rng_kw(stats.bootstrap, rng),
                )
            except (stats.DegenerateDataWarning, RuntimeWarning):
                continue
        low, high = float(res.confidence_interval.low), float(res.confidence_interval.high)
        if math.isfinite(low) and math.isfinite(high):
            return Interval(estimate, low, high, n, level, m)
    # Unreachable for finite data with at least two distinct values; kept defined regardless.
    return Interval(estimate, math.nan, math.nan, n, level, "none")


def mean_ci(
    values: Sequence[float] | np.ndarray,
    rng: np.random.Generator,
    level: float = 0.95,
    method: str = "BCa",
    n_resamples: int = N_RESAMPLES,
) -> Interval:
    """The mean with a bootstrap interval (``scipy.stats.bootstrap``, BCa unless told otherwise)."""
    return _bootstrap((_finite(values),), np.mean, rng, level, method, n_resamples)


def median_ci(
    values: Sequence[float] | np.ndarray,
    rng: np.random.Generator,
    level: float = 0.95,
    method: str = "BCa",
    n_resamples: int = N_RESAMPLES,
) -> Interval:
    """The median with a bootstrap interval (BCa falls back to percentile on tied jackknives)."""
    return _bootstrap((_finite(values),), np.median, rng, level, method, n_resamples)


def share_ci(successes: int, n: int, level: float = 0.95) -> Interval:
    """A proportion ``successes / n`` with its Wilson interval (``scipy.stats.binomtest``)."""
    if isinstance(successes, bool) or isinstance(n, bool):
        raise StatsError("share_ci takes counts, not booleans")
    k, total = int(successes), int(n)
    if total < 0 or not 0 <= k <= max(total, 0):
        raise StatsError(f"share_ci needs 0 <= successes <= n, got {successes} of {n}")
    if total == 0:
        return Interval(math.nan, math.nan, math.nan, 0, level, "none")
    ci = stats.binomtest(k, total).proportion_ci(confidence_level=level, method="wilson")
    return Interval(k / total, float(ci.low), float(ci.high), total, level, "wilson")


def _mean_diff(x: np.ndarray, y: np.ndarray, axis: int = -1) -> Any:
    return np.mean(x - y, axis=axis)


def paired_difference(
    a: Sequence[float] | np.ndarray,
    b: Sequence[float] | np.ndarray,
    rng: np.random.Generator,
    level: float = 0.95,
    method: str = "BCa",
    n_resamples: int = N_RESAMPLES,
) -> PairedResult:
    """Mean of ``a - b`` over pairs, its bootstrap interval and a two-sided paired permutation p.

    The test flips the two values of each pair (``permutation_type="samples"``); pairs that do
    not differ leave the statistic unchanged under a flip, so only the differing pairs are
    permuted (same p, and exact over all ``2**n_differing`` flips when that is at most
    ``n_resamples``)."""
    x, y = _pairs(a, b)
    d = x - y
    diff = mean_ci(d, rng, level=level, method=method, n_resamples=n_resamples)
    differ = d != 0
    k = int(np.count_nonzero(differ))
    lower_a, lower_b = int(np.count_nonzero(d < 0)), int(np.count_nonzero(d > 0))
    if d.size == 0:
        return PairedResult(diff, math.nan, 0, 0, 0, 0, True)
    if k == 0:
        return PairedResult(diff, 1.0, int(d.size), 0, 0, 0, True)
    if k == 1:  # two flips, +d and -d: each one-sided p is 1/2 or 1, so the two-sided p is 1
        return PairedResult(diff, 1.0, int(d.size), 1, lower_a, lower_b, True)
    exact = 2**k <= n_resamples
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        res = stats.permutation_test(
            (x[differ], y[differ]),
            _mean_diff,
            permutation_type="samples",
            vectorized=True,
            n_resamples=n_resamples,
            batch=max(1, _BATCH_VALUES // k),
            alternative="two-sided",
            **_rng_kw(stats.permutation_test, rng),
        )
    p = min(1.0, float(res.pvalue))
    return PairedResult(diff, p, int(d.size), k, lower_a, lower_b, exact)


def _ratio_of_means(x: np.ndarray, y: np.ndarray, axis: int = -1) -> Any:
    return np.mean(x, axis=axis) / np.mean(y, axis=axis)


def ratio_ci(a: Values, b: Values, rng: np.random.Generator, level: float = 0.95, method: str = "BCa",
             n_resamples: int = N_RESAMPLES) -> Interval:
    """``mean(a) / mean(b)`` over pairs, with a paired bootstrap interval (pairs resampled
    together). Needs every ``b`` positive (distances); otherwise NaN, method ``"none"``."""
    x, y = _pairs(a, b)
    if x.size and not np.all(y > 0):
        return Interval(math.nan, math.nan, math.nan, int(x.size), level, "none")
    return _bootstrap((x, y), _ratio_of_means, rng, level, method, n_resamples)


def decisions_needed(
    diffs: Sequence[float] | np.ndarray, alpha: float = 0.05, power: float = 0.8
) -> float:
    """Pairs needed to detect a mean difference of the observed size with a paired test.

    The normal approximation of the paired t-test's sample size,
    ``n = ((z[1 - alpha/2] + z[power]) * sd / |mean|) ** 2``, rounded up, with ``sd`` the
    sample standard deviation (``ddof=1``) of the differences and at least 2. ``inf`` when the
    mean difference is 0 (no number of pairs detects it), NaN with fewer than two pairs (no
    spread to estimate)."""
    d = _finite(diffs, "differences")
    if not (0 < alpha < 1 and 0 < power < 1):
        raise StatsError(f"decisions_needed needs 0 < alpha, power < 1, got {alpha}, {power}")
    if d.size < 2:
        return math.nan
    mean = float(np.mean(d))
    if mean == 0:
        return math.inf
    sd = float(np.std(d, ddof=1))
    z = float(stats.norm.ppf(1 - alpha / 2) + stats.norm.ppf(power))
    return float(max(2, math.ceil((z * sd / abs(mean)) ** 2)))


def penalize_failures(
    values: Sequence[float] | np.ndarray,
    reached: Sequence[bool] | np.ndarray,
    groups: Sequence[Any] | np.ndarray | None = None,
    factor: float = FAILURE_FACTOR,
) -> np.ndarray:
    """Distances with every run that never reached its target counted by the failure rule.

    ``values[i]`` is run i's distance to the target when ``reached[i]``, and its whole distance
    driven when not. Within each group (``groups[i]``; all one group without it) a failed run
    becomes ``factor`` times the group's largest value (see the module's docstring), so it
    counts worse than every success of its group. Returns a new float array; nothing is
    dropped."""
    x = _finite(values, "distances")
    ok = np.asarray(reached, dtype=bool).ravel()
    if ok.shape != x.shape:
        raise StatsError(f"reached needs one flag per distance, got {ok.size} for {x.size}")
    if factor < 1:
        raise StatsError(f"the failure factor must be at least 1, got {factor}")
    if np.any(x < 0):
        raise StatsError("distances must not be negative")
    out = x.copy()
    keys = np.zeros(x.size, dtype=int) if groups is None else np.asarray(list(groups), dtype=object)
    if keys.shape != x.shape:
        raise StatsError(f"groups needs one key per distance, got {keys.size} for {x.size}")
    for key in dict.fromkeys(keys.tolist()):
        member = np.array([k == key for k in keys.tolist()], dtype=bool)
        fail = member & ~ok
        if fail.any():
            out[fail] = factor * float(x[member].max())
    return out
