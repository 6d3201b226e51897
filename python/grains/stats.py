"""Statistics for the study and the threshold rule: intervals, multiple comparisons, bootstrap.

The helpers the results page needs (issue 14) and that :mod:`grains.threshold` rests on:

* :func:`poisson_rate_interval` — an exact (Garwood) interval for a rate of events per hour,
  e.g. false alarms per hour of probing.
* :func:`clopper_pearson` — an exact interval for a proportion k of n, e.g. the per-run
  false-alarm probability or the collision rate.
* :func:`holm` — Holm's step-down adjustment of p-values for pairwise comparisons.
* :func:`bootstrap_groups` — a percentile bootstrap that resamples whole groups (packings),
  because trials on one packing are not independent of each other.
* :func:`intraclass_correlation` and :func:`effective_trials` — Kish's design effect: how many
  independent trials a clustered sample is worth.

Where scipy has the function it is used rather than re-derived (its implementations are
tested over edge cases this module would otherwise have to test again); where it has not
(Holm, a bootstrap over groups, the design effect) the formula is written out and cited.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats as _st

from grains._errors import InvalidInputError

__all__ = [
    "Interval",
    "BootstrapResult",
    "poisson_rate_interval",
    "clopper_pearson",
    "holm",
    "bootstrap_groups",
    "intraclass_correlation",
    "design_effect",
    "effective_trials",
]


@dataclass(frozen=True)
class Interval:
    """A point estimate with a two-sided confidence interval ``[low, high]``."""

    estimate: float
    low: float
    high: float
    confidence: float


@dataclass(frozen=True)
class BootstrapResult:
    """The statistic on the data as given, its percentile interval, and what it rests on."""

    estimate: float
    low: float
    high: float
    confidence: float
    n_groups: int
    n_resamples: int


def _check_confidence(confidence: float) -> float:
    c = float(confidence)
    if not 0.0 < c < 1.0:
        raise InvalidInputError(f"confidence must be in (0, 1), got {confidence!r}")
    return c


def _check_count(name: str, value: int) -> int:
    if isinstance(value, bool) or int(value) != value or value < 0:
        raise InvalidInputError(f"{name} must be a non-negative integer, got {value!r}")
    return int(value)


def poisson_rate_interval(count: int, exposure_hours: float, confidence: float = 0.95) -> Interval:
    """The rate ``count / exposure_hours`` (events per hour) with Garwood's exact interval.

    Garwood (1936): for k events the central interval on the Poisson mean is
    ``[chi2.ppf(a/2, 2k) / 2, chi2.ppf(1 - a/2, 2k + 2) / 2]`` with ``a = 1 - confidence``
    (the lower end is 0 for k = 0); dividing by the exposure gives the rate's interval. It is
    the interval obtained by inverting two one-sided Poisson tests, so each side misses with
    probability at most a/2. scipy's ``chi2`` quantiles are used (scipy has no Poisson-mean
    interval of its own; the test checks the ends against ``scipy.stats.poisson``).
    """
    k = _check_count("count", count)
    t = float(exposure_hours)
    if not np.isfinite(t) or t <= 0:
        raise InvalidInputError(f"exposure_hours must be positive and finite, got {exposure_hours!r}")
    c = _check_confidence(confidence)
    a = 1.0 - c
    lo = 0.0 if k == 0 else float(_st.chi2.ppf(a / 2, 2 * k)) / 2
    hi = float(_st.chi2.ppf(1 - a / 2, 2 * k + 2)) / 2
    return Interval(k / t, lo / t, hi / t, c)


def clopper_pearson(k: int, n: int, confidence: float = 0.95) -> Interval:
    """The proportion ``k / n`` with the Clopper–Pearson (exact binomial) interval.

    Computed by ``scipy.stats.binomtest(k, n).proportion_ci(confidence, method="exact")``,
    which inverts the binomial test through beta quantiles; e.g. 0 collisions in 20 trials
    gives [0, 0.168] at 95 % (the one-sided 95 % bound is 0.139).
    """
    k = _check_count("k", k)
    n = _check_count("n", n)
    if n == 0 or k > n:
        raise InvalidInputError(f"need 0 <= k <= n and n >= 1, got k={k}, n={n}")
    c = _check_confidence(confidence)
    ci = _st.binomtest(k, n).proportion_ci(confidence_level=c, method="exact")
    return Interval(k / n, float(ci.low), float(ci.high), c)


def holm(pvalues: Sequence[float] | np.ndarray) -> np.ndarray:
    """Holm's (1979) step-down adjusted p-values, in the order given.

    With the m p-values sorted, ``p_(1) <= ... <= p_(m)``, the adjusted values are
    ``q_(i) = max_{j <= i} min(1, (m - j + 1) p_(j))``; rejecting where ``q <= alpha``
    controls the family-wise error rate at alpha under any dependence. scipy has no Holm
    (``scipy.stats.false_discovery_control`` is Benjamini–Hochberg/Yekutieli, which controls
    the false discovery rate, a weaker guarantee), so it is written out here; it matches
    statsmodels' ``multipletests(method="holm")``.
    """
    p = np.asarray(pvalues, dtype=np.float64)
    if p.ndim != 1:
        raise InvalidInputError(f"pvalues must be one-dimensional, got shape {p.shape}")
    if not np.all(np.isfinite(p)) or np.any((p < 0) | (p > 1)):
        raise InvalidInputError("pvalues must be finite and in [0, 1]")
    m = p.size
    if m == 0:
        return p.copy()
    order = np.argsort(p, kind="stable")
    scaled = (m - np.arange(m)) * p[order]
    adjusted_sorted = np.minimum(1.0, np.maximum.accumulate(scaled))
    out = np.empty(m)
    out[order] = adjusted_sorted
    return out


def bootstrap_groups(
    groups: Sequence[Sequence[float] | np.ndarray],
    statistic: Callable[[np.ndarray], float] = np.median,
    *,
    n_resamples: int = 2000,
    confidence: float = 0.95,
    seed: int | np.random.Generator | None = 0,
) -> BootstrapResult:
    """A percentile bootstrap of ``statistic`` that resamples whole groups (packings).

    Each resample draws as many groups as given, with replacement, concatenates their values
    and evaluates ``statistic`` on them; the interval is the ``(1 -/+ confidence) / 2``
    percentiles of the resampled statistics, the estimate is the statistic of all the data.
    Resampling groups rather than observations keeps the within-packing correlation in every
    resample, so the interval is not too narrow when trials on one packing resemble each
    other. (``scipy.stats.bootstrap`` resamples observations, not groups, so it does not
    apply.) ``seed`` seeds a ``numpy.random.Generator``; the same seed gives the same result.
    """
    arrays = [np.asarray(g, dtype=np.float64).ravel() for g in groups]
    if len(arrays) < 2:
        raise InvalidInputError(f"need at least 2 groups to resample, got {len(arrays)}")
    if any(a.size == 0 for a in arrays) or not all(np.all(np.isfinite(a)) for a in arrays):
        raise InvalidInputError("every group must be non-empty and finite")
    n_resamples = int(n_resamples)
    if n_resamples < 1:
        raise InvalidInputError(f"n_resamples must be >= 1, got {n_resamples}")
    c = _check_confidence(confidence)
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    k = len(arrays)
    estimate = float(statistic(np.concatenate(arrays)))
    values = np.empty(n_resamples)
    for b in range(n_resamples):
        pick = rng.integers(0, k, size=k)
        values[b] = float(statistic(np.concatenate([arrays[i] for i in pick])))
    lo, hi = np.percentile(values, [100 * (1 - c) / 2, 100 * (1 + c) / 2])
    return BootstrapResult(estimate, float(lo), float(hi), c, k, n_resamples)


def intraclass_correlation(groups: Sequence[Sequence[float] | np.ndarray]) -> float:
    """The one-way ANOVA estimate of the intraclass correlation ICC(1), clipped below at 0.

    ``rho = (MSB - MSW) / (MSB + (m0 - 1) MSW)`` with the between- and within-group mean
    squares and ``m0 = (N - sum(m_i**2) / N) / (g - 1)`` the size for unequal groups
    (Donner 1986). A negative estimate (groups less alike than chance) is returned as 0,
    the value at which the design effect is 1.
    """
    arrays = [np.asarray(g, dtype=np.float64).ravel() for g in groups]
    g = len(arrays)
    sizes = np.array([a.size for a in arrays], dtype=np.float64)
    if g < 2 or np.any(sizes == 0):
        raise InvalidInputError("need at least 2 non-empty groups")
    if not all(np.all(np.isfinite(a)) for a in arrays):
        raise InvalidInputError("groups must be finite")
    n = sizes.sum()
    if n <= g:
        raise InvalidInputError("need at least one group with more than one value")
    grand = np.concatenate(arrays).mean()
    means = np.array([a.mean() for a in arrays])
    ssb = float(np.sum(sizes * (means - grand) ** 2))
    ssw = float(sum(np.sum((a - m) ** 2) for a, m in zip(arrays, means, strict=True)))
    msb = ssb / (g - 1)
    msw = ssw / (n - g)
    m0 = (n - np.sum(sizes**2) / n) / (g - 1)
    denom = msb + (m0 - 1) * msw
    if denom <= 0:
        return 0.0
    return float(max(0.0, (msb - msw) / denom))


def design_effect(cluster_sizes: Sequence[int] | np.ndarray, icc: float) -> float:
    """Kish's (1965) design effect ``1 + (m - 1) rho`` of a clustered sample.

    ``m`` is the size-weighted mean cluster size ``sum(m_i**2) / sum(m_i)`` (equal to the
    common size when the clusters are equal, and larger — so the result conservative — when
    they are not); ``rho`` is the intraclass correlation (:func:`intraclass_correlation`).
    """
    sizes = np.asarray(cluster_sizes, dtype=np.float64).ravel()
    if sizes.size == 0 or np.any(sizes < 1) or not np.all(np.isfinite(sizes)):
        raise InvalidInputError("cluster_sizes must be a non-empty list of sizes >= 1")
    rho = float(icc)
    if not 0.0 <= rho <= 1.0:
        raise InvalidInputError(f"icc must be in [0, 1], got {icc!r}")
    m = float(np.sum(sizes**2) / np.sum(sizes))
    return 1.0 + (m - 1.0) * rho


def effective_trials(cluster_sizes: Sequence[int] | np.ndarray, icc: float) -> float:
    """The effective number of independent trials ``N / deff`` (Kish's design effect).

    E.g. 20 trials on 10 packings (2 a packing) with an intraclass correlation of 0.4 are
    worth 20 / 1.4 = 14.3 independent trials: a confidence interval computed as though the
    trials were independent should use this N instead of 20.
    """
    deff = design_effect(cluster_sizes, icc)
    return float(np.sum(np.asarray(cluster_sizes, dtype=np.float64)) / deff)
