"""The calibration's threshold rule (issue 14): z̄ for a stated false-alarm rate from the
detector's own z-scores on empty packings, kept in the calibration file under its checksum."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import grains
from grains import Calibration, CalibrationError, InvalidInputError, calibrate
from grains.calibration import THRESHOLD_RULES, score_operating, selection_test
from grains.threshold import InsufficientDataError, alarm_episodes
from test_calibration import _recorded, _rewrite, _stream, _traj

MVS = (0.5, 0.7)
RATE = 60.0  # per hour: the generated empty runs are about a minute each, too short for 1 per hour


def _nulls(mv: float, k: int = 5, loops: int = 12, seed0: int = 100) -> list[np.ndarray]:
    T = _traj(mv).period_samples
    return [_stream(int(loops * T), T, 0.05, seed=seed0 + i) for i in range(k)]


@pytest.fixture(scope="module")
def report() -> grains.CalibrationReport:
    return calibrate(
        _recorded(MVS),
        speed_fractions=MVS,
        material="sand",
        progress=False,
        null_streams={mv: _nulls(mv) for mv in MVS},
        false_alarms_per_hour=RATE,
    )


def test_the_rate_rule_is_the_default_and_rests_on_the_detectors_own_scores(report):
    cal = report.calibration
    assert cal.threshold_rule == "gumbel_block_maxima" == grains.calibration.DEFAULT_THRESHOLD_RULE
    assert cal.false_alarms_per_hour == RATE
    fit = report.threshold_fit
    assert fit is not None and fit.rule == cal.threshold_rule and cal.threshold == fit.z_threshold
    # the fit rests on the five packings at MV*, scored by the calibrated detector (its window
    # M, horizon and lead-in), one block per spiral loop
    zs = score_operating(cal, report.null_streams)
    assert len(zs) == 5 == cal.threshold_fit["n_packings"]
    assert math.isclose(cal.threshold_fit["probing_hours"], sum(z.size for z in zs) / 62.5 / 3600)
    assert cal.threshold_fit["block_samples"] == round(cal.period_samples)
    for z, f in zip(zs, report.null_streams, strict=True):
        assert z.size == len(f) - cal.window - cal.lead_in  # every sample after the first window
    # the upper bound lies above the point estimate, and the table says what the threshold is
    assert cal.threshold >= cal.threshold_fit["z_point"]
    assert cal.threshold_fit["z_interval_low"] <= cal.threshold_fit["z_point"] <= cal.threshold_fit["z_interval_high"]
    text = report.table()
    assert "gumbel_block_maxima" in text and "60 false alarm(s) per hour" in text and "5 empty packings" in text


def test_the_rate_threshold_holds_on_held_out_packings(report):
    """At λ* = 60 an hour the delivered rate on 40 held-out packings (25 min of armed probing)
    is in 15-180 an hour: a factor 3 around the target either way (the bound is an upper one,
    so the rate tends to lie below). A z̄ that ignores the rate lands outside the band: a fixed
    1.5 here (measured: a fixed 3 gives 413 an hour, the sweep's largest z 586)."""
    cal = report.calibration
    held_out = score_operating(cal, _nulls(cal.speed_fraction, k=40, seed0=5000))
    hours = sum(z.size for z in held_out) / 62.5 / 3600
    alarms = sum(alarm_episodes(z, cal.threshold) for z in held_out)
    rate = alarms / hours
    assert 15 <= rate <= 180, rate
    # the band can fail: a low threshold gives far more alarms
    low = sum(alarm_episodes(z, 1.5) for z in held_out) / hours
    assert low > 180


def test_a_rate_rule_file_round_trips_and_a_tampered_rate_fails_its_checksum(tmp_path, report):
    cal = report.calibration
    back = Calibration.load(cal.save(tmp_path / "sand.toml"))
    assert back == cal and back.threshold_fit == cal.threshold_fit
    text = (tmp_path / "sand.toml").read_text()
    assert 'rule = "gumbel_block_maxima"' in text and "target_rate_per_hour = 60.0" in text
    tampered = text.replace("target_rate_per_hour = 60.0", "target_rate_per_hour = 0.01")
    (tmp_path / "t.toml").write_text(tampered)
    with pytest.raises(CalibrationError, match="checksum"):
        Calibration.load(tmp_path / "t.toml")
    # a consistent file with an implausible fit is refused too
    for mutate, match in (
        (lambda c: c["threshold"].update(target_rate_per_hour=-1.0), "target_rate_per_hour"),
        (lambda c: c["threshold"].update(rule="guess"), "threshold rule"),
        (lambda c: c["threshold"].update(n_packings=0), "n_packings"),
        (lambda c: c["threshold"].update(n_packings=2.5), "integer"),
        (lambda c: c["threshold"].update(n_packings=10**400), "out of range"),
        (lambda c: c["threshold"].update(z_point=10**400), "out of range"),
        (lambda c: c["threshold"].update(target_rate_per_hour=1e-300), "extrapolated"),
        (lambda c: c["threshold"].update(probing_hours=1e-300), "extrapolated"),
        (lambda c: c["threshold"].update(confidence=7.0), "confidence"),
        (lambda c: c["threshold"].update(z_interval_high=c["calibration"]["threshold"] + 1), "upper bound"),
        (lambda c: c["threshold"].update(z_point=c["calibration"]["threshold"] + 1), "z_point"),
        (lambda c: c.pop("threshold"), "missing the \\[threshold\\] table"),
        (lambda c: c.update(schema_version=1), "version 1 calibration has no"),
        (lambda c: c["sweep"][0].update(rmse_sd=True), "sweep row"),
        (lambda c: c["sweep"][0].update(rmse_sd=-1.0), "rmse_sd"),
        (lambda c: c["sweep"][0].update(n_patterns=-2), "n_patterns"),
    ):
        (tmp_path / "m.toml").write_text(_rewrite(cal, mutate))
        with pytest.raises(CalibrationError, match=match):
            Calibration.load(tmp_path / "m.toml")


def test_a_version_1_file_loads_as_the_papers_rule(tmp_path, report):
    cal = dataclasses.replace(report.calibration, threshold_rule="paper_max", threshold_fit={})

    def as_v1(c):
        c["schema_version"] = 1
        del c["threshold"]

    (tmp_path / "v1.toml").write_text(_rewrite(cal, as_v1))
    back = Calibration.load(tmp_path / "v1.toml")
    assert back.threshold_rule == "paper_max" and back.false_alarms_per_hour is None
    assert back.threshold == cal.threshold


def test_the_papers_rule_keeps_the_largest_z_at_mv_star():
    rep = calibrate(_recorded(MVS), speed_fractions=MVS, material="x", progress=False, threshold_rule="paper_max")
    cal = rep.calibration
    best = next(r for r in rep.rows if r.best)
    assert cal.threshold == best.max_z and cal.threshold_rule == "paper_max" and rep.threshold_fit is None
    assert cal.threshold_fit["n_packings"] == 1 and "no stated false-alarm rate" in rep.table()


def test_with_threshold_rechooses_z_bar_for_another_rate(report):
    cal = report.calibration
    stricter, fit = cal.with_threshold(report.null_streams, false_alarms_per_hour=20.0)
    assert stricter.threshold > cal.threshold and fit.target_rate_per_hour == 20.0
    assert stricter.speed_fraction == cal.speed_fraction and stricter.window == cal.window
    for rule in THRESHOLD_RULES:
        if rule in ("gpd_pot", "exponential_pot"):
            continue  # peaks over threshold need more episodes than these short runs hold
        new, fit = cal.with_threshold(report.null_streams, rule=rule, false_alarms_per_hour=RATE)
        assert new.threshold_rule == rule and 1 < new.threshold < 10


def test_the_rate_rule_refuses_too_little_data_rather_than_extrapolate(report):
    cal = report.calibration
    # 1 per hour from about 4 minutes of probing is fine by the 20x rule, but 0.1 per hour is not
    with pytest.raises(InsufficientDataError, match="return period|probing"):
        cal.with_threshold(report.null_streams, false_alarms_per_hour=0.1)
    with pytest.raises(InsufficientDataError, match="at least 5"):
        cal.with_threshold(report.null_streams[:3], false_alarms_per_hour=RATE)
    # a planned spiral too short for the rate is refused before anything is probed
    calls = []

    def robot(path_xy):
        calls.append(len(path_xy))
        return _stream(len(path_xy), _traj(0.7).period_samples, 0.05, seed=len(calls))

    with pytest.raises(InsufficientDataError, match="null packings of the MV 0.7 spiral hold"):
        calibrate(robot, speed_fractions=(0.7,), advance_total_m=0.12, false_alarms_per_hour=1.0, progress=False)
    assert calls == []
    with pytest.raises(InvalidInputError, match="at least 5 null packings"):
        calibrate(robot, speed_fractions=(0.7,), null_packings=3, progress=False)
    with pytest.raises(InvalidInputError, match="for a rate rule"):
        calibrate(_recorded(MVS), speed_fractions=MVS, threshold_rule="paper_max", null_streams=[np.ones((9, 2))])
    for bad in ({"a": [np.ones((9, 2))]}, {0.7: 5}, 7):
        with pytest.raises(InvalidInputError, match="null_streams"):
            calibrate(_recorded(MVS), speed_fractions=MVS, null_streams=bad, progress=False)
    with pytest.raises(InvalidInputError, match="needs the detector's z-scores"):
        calibrate(_recorded(MVS), speed_fractions=MVS, progress=False)
    with pytest.raises(InvalidInputError, match="no streams at MV"):
        calibrate(_recorded(MVS), speed_fractions=MVS, progress=False, null_streams={0.2: _nulls(0.2)})
    with pytest.raises(InvalidInputError, match="threshold_rule"):
        calibrate(_recorded(MVS), speed_fractions=MVS, threshold_rule="largest")
    with pytest.raises(InvalidInputError, match="false_alarms_per_hour"):
        calibrate(_recorded(MVS), speed_fractions=MVS, false_alarms_per_hour=0)


def test_a_fault_in_an_empty_stream_is_a_false_stop_not_a_score(report):
    cal = report.calibration
    bad = [f.copy() for f in report.null_streams]
    bad[2][400:700] = bad[2][399]  # a frozen value (a dead sensor): the detector would stop on it
    with pytest.raises(CalibrationError, match=r"fault \(dead_sensor\) at sample"):
        score_operating(cal, bad)


def test_a_callable_source_is_called_once_more_per_null_packing():
    calls = []

    def robot(path_xy):
        calls.append(len(path_xy))
        T = _traj(0.7).period_samples
        return _stream(len(path_xy), T, 0.05, seed=len(calls))

    rep = calibrate(
        robot, speed_fractions=(0.7,), advance_total_m=0.12, false_alarms_per_hour=RATE, null_packings=5, progress=False
    )
    assert len(calls) == 6 and len(set(calls)) == 1  # the sweep's spiral, then five packings of the same
    assert rep.calibration.threshold_fit["n_packings"] == 5


def test_the_sweep_says_when_mv_star_is_noise():
    src = {}
    for i, mv in enumerate((0.4, 0.5, 0.7)):
        T = _traj(mv).period_samples
        # MV 0.4's force repeats every 1.3 T: off the period the GP may tune to (±10 %), so
        # every pattern of it scores badly; 0.5 and 0.7 are the same clean kind of stream
        src[mv] = _stream(int(10 * T), T * (1.3 if mv == 0.4 else 1.0), 0.05, seed=i)
    rows = calibrate(src, speed_fractions=(0.4, 0.5, 0.7), progress=False, threshold_rule="paper_max").rows
    for r in rows:
        assert r.n_patterns == 4 and r.rmse_sd > 0 and math.isclose(r.rmse_se, r.rmse_sd / 2)
    sel = selection_test(rows)
    # measured: RMSE 0.995 ± 0.065 (0.7) against 1.046 ± 0.046 (0.5), Welch p = 0.26
    assert sel is not None and {sel["best"], sel["runner_up"]} == {0.5, 0.7} and not sel["resolved"]
    # measured: 1.046 ± 0.046 against 2.62 ± 0.26 (0.4), p = 0.001
    vs = selection_test([r for r in rows if r.speed_fraction in (0.4, 0.5)])
    assert vs is not None and vs["best"] == 0.5 and vs["resolved"]


def test_a_tail_heavier_than_gumbels_is_reported():
    """When the GEV's shape is heavier than Gumbel's and the likelihood-ratio test rejects
    shape 0, the fit says the stated rate may be optimistic (reported, not refused: on Gaussian
    streams the test also rejects in a few per cent of calibrations)."""
    from grains import threshold as th

    rng = np.random.default_rng(3)
    # z with a power-law tail: like the sand calibration's (c ≈ -0.2), and Gumbel passes KS
    heavy = [rng.standard_t(10, 2500) for _ in range(6)]
    fit = th.block_maxima(heavy, 1.0, block_samples=125)
    assert fit.fit_params["gev_shape_c"] < 0 and fit.fit_params["shape_lr_pvalue"] < th.SHAPE_ALPHA
    note = fit.tail_warning()
    assert note is not None and "gev_block_maxima" in note and "optimistic" in note
    # a file's keys carry a fit_ prefix: the same sentence from them
    assert th.tail_warning({f"fit_{k}": v for k, v in fit.fit_params.items()}) == note
    assert th.tail_warning({"gev_shape_c": 0.1, "shape_lr_pvalue": 1e-6}) is None  # lighter: conservative
    assert th.tail_warning({"gev_shape_c": -0.3, "shape_lr_pvalue": 0.2}) is None  # not rejected
    assert th.tail_warning({"loc": 1.0}) is None  # a GEV or POT fit: nothing to say
