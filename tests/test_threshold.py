"""grains.threshold: the rules recover a known false-alarm rate on generated Gaussian AR(1)
z-streams, refuse when they would extrapolate, and are reproducible.

The streams are AR(1) with φ = 0.5, standardised to N(0, 1) marginals, at 62.5 Hz. Calibration:
K = 5 streams of 300 s (on 60 s streams the upper bound scatters 0.2-1.5 alarms an hour across
seeds, too wide for a fixed band; the benchmark ``benchmarks/threshold_rate.py`` gives the long
figures). Evaluation: 30 h of held-out stream, alarms counted as separate up-crossings.

How often the band holds, measured over 40 independent calibration sets of this size: the
upper bound delivers 0.5-2 alarms an hour in 39 (median 0.73; at most λ* = 1 in 36, so the
bootstrap over 5 packings covers about 90 %, not the nominal 95 %), the point estimate in all
40 (median 0.97); the paper's rule on one 60 s run gives more than 2 in 38 (median 37 an hour).
The seeds here are fixed, so the test is deterministic.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats as st

from grains._errors import CalibrationError, InvalidInputError
from grains.threshold import (
    InsufficientDataError,
    PoorFitError,
    ThresholdFit,
    alarm_episodes,
    block_maxima,
    gaussian_ar1,
    paper_max,
    peaks_over_threshold,
)

FS = 62.5
K = 5
CAL_SECONDS = 300
HELD_OUT_HOURS = 30


@pytest.fixture(scope="module")
def calibration_streams():
    return [gaussian_ar1(int(CAL_SECONDS * FS), 0.5, seed=1000 + i) for i in range(K)]


@pytest.fixture(scope="module")
def held_out_rate():
    """Alarms per hour at a level z on 30 h of held-out stream (seeds disjoint from the fits')."""
    x = gaussian_ar1(int(HELD_OUT_HOURS * 3600 * FS), 0.5, seed=77)
    lo, hi = x[:-1], x[1:]
    keep = (hi > 2.5) & (lo < hi)  # the up-steps that can cross a level above 2.5
    los, his = np.sort(lo[keep]), np.sort(hi[keep])

    def rate(z: float) -> float:
        assert z > 2.5
        # an up-crossing of z (the detector stops at z >= z̄) is a step with lo < z <= hi:
        # count(lo < z) - count(hi < z)
        n = np.searchsorted(los, z, side="left") - np.searchsorted(his, z, side="left")
        return float(n) / HELD_OUT_HOURS

    # the counting agrees with alarm_episodes on a piece of the stream
    piece = x[: int(3600 * FS)]
    lo1, hi1 = piece[:-1], piece[1:]
    z0 = 3.5
    assert alarm_episodes(piece, z0) == int(np.count_nonzero((lo1 < z0) & (hi1 >= z0))) + int(piece[0] >= z0)
    return rate


def test_gaussian_ar1_is_standardised_and_correlated():
    x = gaussian_ar1(200_000, 0.5, seed=3)
    assert abs(x.mean()) < 0.02 and abs(x.std() - 1) < 0.02
    assert np.corrcoef(x[:-1], x[1:])[0, 1] == pytest.approx(0.5, abs=0.01)
    np.testing.assert_array_equal(x, gaussian_ar1(200_000, 0.5, seed=3))


def test_alarm_episodes_and_declustering_by_hand():
    z = np.array([0, 3, 4, 0, 0, 3, 0, 0, 0, 0, 5, 5, 0], dtype=float)
    assert alarm_episodes(z, 2.0) == 3
    assert alarm_episodes(np.array([3.0, 0.0, 3.0]), 2.0) == 2  # a stream starting above counts
    assert alarm_episodes([], 1.0) == 0
    # the detector's rule: a sample exactly at the threshold stops it, so it is an alarm
    assert alarm_episodes(np.array([0.0, 2.0, 0.0, 2.0]), 2.0) == 2
    from grains.threshold import _cluster_peaks

    # an episode ends after r samples at or below u: with r = 3 the exceedances at 1, 2 and 5
    # (2 samples below between them) are one episode and 10-11 (4 below) another; r = 2 splits them
    np.testing.assert_array_equal(_cluster_peaks(z, 2.0, 3), [4.0, 5.0])
    np.testing.assert_array_equal(_cluster_peaks(z, 2.0, 2), [4.0, 3.0, 5.0])
    np.testing.assert_array_equal(_cluster_peaks(z, 2.0, 5), [5.0])


def test_block_maxima_recovers_the_rate(calibration_streams, held_out_rate):
    fit = block_maxima(calibration_streams, 1.0, sample_rate_hz=FS, n_bootstrap=100, seed=5)
    assert isinstance(fit, ThresholdFit)
    assert fit.rule == "gumbel_block_maxima" and fit.domain == "square"
    assert fit.n_packings == K and fit.probing_hours == pytest.approx(K * CAL_SECONDS / 3600)
    assert fit.block_samples == 125 and fit.n_extremes == K * (CAL_SECONDS * 125 // 2 // 125)
    assert fit.gof_test == "ks" and fit.gof_pvalue >= 0.01 and 0 <= fit.fit_params["shape_lr_pvalue"] <= 1
    assert fit.z_interval[0] <= fit.z_point <= fit.z_threshold == fit.z_interval[1]
    # the level is where the fitted law puts the block exceedance probability
    p_block = -np.expm1(-1.0 * 125 / (FS * 3600))
    y = st.gumbel_r.isf(p_block, fit.fit_params["loc"], fit.fit_params["scale"])
    assert fit.z_point == pytest.approx(np.sqrt(2 * y))
    # the delivered rates: the upper bound (what a user gets) and the point estimate
    assert 0.5 <= held_out_rate(fit.z_threshold) <= 2.0
    assert 0.5 <= held_out_rate(fit.z_point) <= 2.0
    assert held_out_rate(fit.z_threshold) <= held_out_rate(fit.z_point)


def test_the_band_can_fail(calibration_streams, held_out_rate):
    # The paper's rule on one 20 cm calibration run (60 s) gives tens of alarms an hour.
    z_paper = paper_max([calibration_streams[0][: int(60 * FS)]]).z_threshold
    assert held_out_rate(z_paper) > 2.0
    # A rule fitted for ten times the rate delivers it, outside the band.
    fit10 = block_maxima(calibration_streams, 10.0, sample_rate_hz=FS, n_bootstrap=0)
    assert held_out_rate(fit10.z_threshold) > 2.0
    # (i.i.d. Gaussian assumptions -- the level a sample exceeds with probability λ*/(fs 3600)
    # -- do not make a failing rule here: on a φ = 0.9 stream they give about 0.6 alarms an
    # hour, inside the band, so they are not used as the wrong rule.)
    # The block rule follows the correlation: fitted on φ = 0.9 streams, it stays in the band.
    x9 = gaussian_ar1(int(HELD_OUT_HOURS * 3600 * FS), 0.9, seed=78)
    cal9 = [gaussian_ar1(int(CAL_SECONDS * FS), 0.9, seed=2000 + i) for i in range(K)]
    fit9 = block_maxima(cal9, 1.0, sample_rate_hz=FS, n_bootstrap=0)
    assert 0.5 <= alarm_episodes(x9, fit9.z_point) / HELD_OUT_HOURS <= 2.0


def test_paper_max_is_the_largest_z(calibration_streams):
    r = paper_max(calibration_streams, sample_rate_hz=FS)
    assert r.rule == "paper_max" and r.z_threshold == max(s.max() for s in calibration_streams)
    assert np.isnan(r.target_rate_per_hour) and r.n_packings == K


def test_gev_and_pot_run_and_report(calibration_streams):
    gev = block_maxima(calibration_streams, 1.0, law="genextreme", n_bootstrap=10, seed=1)
    assert gev.rule == "gev_block_maxima" and set(gev.fit_params) >= {"c", "loc", "scale"}
    pot = peaks_over_threshold(calibration_streams, 1.0, n_bootstrap=10, seed=1)
    assert pot.rule == "gpd_pot" and pot.n_extremes >= 30 and pot.block_samples == 31
    assert pot.fit_params["u"] == pytest.approx(np.quantile(np.concatenate(calibration_streams), 0.995))
    assert pot.fit_params["episodes_per_hour"] == pytest.approx(pot.n_extremes / pot.probing_hours)
    assert 3.5 < pot.z_point < 5.5 and 3.5 < gev.z_point < 5.5
    d = pot.as_dict()
    assert d["rule"] == "gpd_pot" and d["n_packings"] == K


def test_refuses_too_little_data():
    short = [gaussian_ar1(int(60 * FS), 0.5, seed=i) for i in range(K)]
    # 5 min of probing; λ* = 0.01/h is a return period of 100 h, 1200 x the data
    with pytest.raises(InsufficientDataError, match="return period"):
        block_maxima(short, 0.01, n_bootstrap=0)
    with pytest.raises(InsufficientDataError, match="return period"):
        peaks_over_threshold(short, 0.01, n_bootstrap=0)
    # 1/h on the same 5 min is 12 x: allowed
    assert block_maxima(short, 1.0, n_bootstrap=0).z_threshold > 3
    # too few packings
    with pytest.raises(InsufficientDataError, match="packings"):
        block_maxima(short[:3], 1.0, n_bootstrap=0)
    assert issubclass(InsufficientDataError, CalibrationError)


def test_refuses_a_poor_fit():
    # scores on a coarse grid: the block maxima take three or four values, no continuous law fits
    coarse = [np.floor(gaussian_ar1(int(300 * FS), 0.5, seed=i)) for i in range(K)]
    with pytest.raises(PoorFitError, match="poorly"):
        block_maxima(coarse, 1.0, n_bootstrap=0)
    assert issubclass(PoorFitError, CalibrationError)


def test_bad_input():
    s = [gaussian_ar1(1000, 0.5, seed=i) for i in range(K)]
    with pytest.raises(InvalidInputError):
        block_maxima(s, -1.0)
    with pytest.raises(InvalidInputError):
        block_maxima(s, 1.0, law="weibull")
    with pytest.raises(InvalidInputError):
        block_maxima([*s[:-1], np.array([np.nan, 1.0])], 1.0)
    with pytest.raises(InvalidInputError):
        block_maxima(s[0], 1.0)


def test_reproducible_with_a_seed(calibration_streams):
    a = block_maxima(calibration_streams, 1.0, n_bootstrap=30, seed=11)
    b = block_maxima(calibration_streams, 1.0, n_bootstrap=30, seed=11)
    c = block_maxima(calibration_streams, 1.0, n_bootstrap=30, seed=12)
    assert a.as_dict() == b.as_dict()
    assert a.z_point == c.z_point and a.z_interval != c.z_interval


def test_exponential_pot_fixes_the_shape(calibration_streams):
    fit = peaks_over_threshold(calibration_streams, 1.0, free_shape=False, n_bootstrap=0)
    assert fit.rule == "exponential_pot" and fit.fit_params["c"] == 0.0
    # the level solves episodes/h x exp(-(y - u_y) / scale) = λ*, y = z**2 / 2
    u_y = fit.fit_params["u"] ** 2 / 2
    y = u_y + fit.fit_params["scale"] * np.log(fit.fit_params["episodes_per_hour"] / 1.0)
    assert fit.z_point == pytest.approx(np.sqrt(2 * y))
    assert np.isnan(fit.z_interval[0]) and fit.z_threshold == fit.z_point
