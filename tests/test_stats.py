"""grains.stats against scipy's own functions and hand-computed values, on fixed inputs."""

from __future__ import annotations

import inspect

import numpy as np
import pytest
from scipy import stats as st

from grains._errors import InvalidInputError
from grains.stats import (
    bootstrap_groups,
    clopper_pearson,
    design_effect,
    effective_trials,
    holm,
    intraclass_correlation,
    poisson_rate_interval,
)


@pytest.mark.parametrize("k", [0, 1, 5, 11, 40])
def test_poisson_interval_inverts_scipy_poisson(k):
    # Garwood's ends are the means at which the observed count is just at the a/2 tail.
    exposure = 376 / 3600
    iv = poisson_rate_interval(k, exposure)
    lo, hi = iv.low * exposure, iv.high * exposure
    assert iv.estimate == pytest.approx(k / exposure)
    assert st.poisson.cdf(k, hi) == pytest.approx(0.025, rel=1e-9)
    if k == 0:
        assert lo == 0.0
    else:
        assert st.poisson.sf(k - 1, lo) == pytest.approx(0.025, rel=1e-9)


def test_poisson_interval_issue_figure():
    # 5 alarms in 376 s of probing: about 48 per hour, 95 % interval 16-112 (issue 14).
    iv = poisson_rate_interval(5, 376 / 3600)
    assert iv.estimate == pytest.approx(47.87, abs=0.01)
    assert iv.low == pytest.approx(15.5, abs=0.1)
    assert iv.high == pytest.approx(111.7, abs=0.1)


@pytest.mark.parametrize(("k", "n"), [(0, 20), (3, 20), (7, 11), (20, 20), (1, 1000)])
def test_clopper_pearson_matches_scipy(k, n):
    ref = st.binomtest(k, n).proportion_ci(confidence_level=0.95, method="exact")
    iv = clopper_pearson(k, n)
    assert iv.estimate == k / n
    assert iv.low == pytest.approx(ref.low, rel=1e-12, abs=1e-15)
    assert iv.high == pytest.approx(ref.high, rel=1e-12)
    # and the beta-quantile definition written out
    lo = 0.0 if k == 0 else st.beta.ppf(0.025, k, n - k + 1)
    hi = 1.0 if k == n else st.beta.ppf(0.975, k + 1, n - k)
    assert iv.low == pytest.approx(lo, abs=1e-12)
    assert iv.high == pytest.approx(hi, abs=1e-12)


def _holm_statsmodels(p):
    """statsmodels.stats.multitest.multipletests(method="holm") written out:
    pvals_corrected = min(1, cummax(sorted_p * (m - arange(m)))), put back in order."""
    p = np.asarray(p, float)
    m = len(p)
    idx = np.argsort(p)
    sp = p[idx]
    corr = np.minimum(1.0, np.maximum.accumulate(sp * np.arange(m, 0, -1)))
    out = np.empty(m)
    out[idx] = corr
    return out


def test_holm_hand_computed():
    p = [0.01, 0.04, 0.03, 0.005]
    # sorted 0.005, 0.01, 0.03, 0.04 -> x4, x3, x2, x1 = 0.02, 0.03, 0.06, 0.04 -> cummax
    # 0.02, 0.03, 0.06, 0.06; back in the order given:
    expected = [0.03, 0.06, 0.06, 0.02]
    np.testing.assert_allclose(holm(p), expected, rtol=1e-12)
    np.testing.assert_allclose(holm(p), _holm_statsmodels(p), rtol=1e-12)


def test_holm_caps_at_one_and_matches_definition():
    p = np.array([0.2, 0.9, 0.001, 0.5, 0.04, 0.04, 0.3])
    q = holm(p)
    np.testing.assert_allclose(q, _holm_statsmodels(p), rtol=1e-12)
    assert q.max() == 1.0 and np.all(q >= p)
    # Holm is not Benjamini-Hochberg: scipy's false_discovery_control gives smaller values
    assert np.all(st.false_discovery_control(p) <= q + 1e-15)
    assert holm([]).size == 0
    with pytest.raises(InvalidInputError):
        holm([0.1, 1.2])


def test_bootstrap_groups_resamples_whole_groups_and_is_seeded():
    groups = [np.full(3, float(i)) for i in range(6)]
    r1 = bootstrap_groups(groups, np.mean, n_resamples=500, seed=7)
    r2 = bootstrap_groups(groups, np.mean, n_resamples=500, seed=7)
    assert r1 == r2
    assert r1.estimate == pytest.approx(2.5)
    assert r1.n_groups == 6 and r1.n_resamples == 500
    assert r1.low < 2.5 < r1.high
    # With every group constant inside, a resample's mean is the mean of 6 drawn group values:
    # its spread is that of a 6-draw mean, wider than an observation-level bootstrap's.
    rng = np.random.default_rng(7)
    ref = np.percentile([rng.choice(6, 6).mean() for _ in range(500)], [2.5, 97.5])
    assert (r1.low, r1.high) == pytest.approx(tuple(ref))
    assert r1.high - r1.low > 1.5


def test_bootstrap_groups_one_group_per_value_matches_scipy_percentile():
    # With one observation per group the group bootstrap is the ordinary percentile bootstrap.
    x = np.array([1.2, 0.4, 3.3, 2.2, 5.1, 0.9, 1.8, 2.7, 4.0, 0.1])
    r = bootstrap_groups([[v] for v in x], np.median, n_resamples=4000, seed=1)
    # scipy >= 1.15 names the seed ``rng``; older versions ``random_state``
    seed_kw = "rng" if "rng" in inspect.signature(st.bootstrap).parameters else "random_state"
    kw = {seed_kw: np.random.default_rng(3)}
    ref = st.bootstrap((x,), np.median, n_resamples=4000, method="percentile", **kw)
    assert r.estimate == np.median(x)
    assert r.low == pytest.approx(ref.confidence_interval.low, abs=0.35)
    assert r.high == pytest.approx(ref.confidence_interval.high, abs=0.35)


def test_icc_and_effective_trials():
    # two per packing, equal within a packing -> rho = 1, worth one trial a packing
    same = [[float(i), float(i)] for i in range(10)]
    assert intraclass_correlation(same) == pytest.approx(1.0)
    assert effective_trials([2] * 10, 1.0) == pytest.approx(10.0)
    assert effective_trials([2] * 10, 0.0) == pytest.approx(20.0)
    assert effective_trials([2] * 10, 0.4) == pytest.approx(20 / 1.4)
    # unequal sizes: m = sum(m^2)/sum(m) = (1 + 9) / 4 = 2.5
    assert design_effect([1, 3], 0.5) == pytest.approx(1.75)
    # hand-computed ANOVA ICC: groups [1,2], [3,4]: MSB = 4, MSW = 0.5, m0 = 2 -> 3.5/4.5
    assert intraclass_correlation([[1, 2], [3, 4]]) == pytest.approx(3.5 / 4.5)
    # groups less alike than chance are clipped to 0
    assert intraclass_correlation([[0, 10], [0, 10], [0, 10]]) == 0.0
    with pytest.raises(InvalidInputError):
        design_effect([2, 2], 1.5)
