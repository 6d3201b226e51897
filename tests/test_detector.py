"""The streaming detector and the force-threshold baseline on generated streams.

These streams are synthetic (a periodic pattern plus an injected ramp): they test the
detector's logic, not the physics (that is the test bed's job).
"""

from __future__ import annotations

import numpy as np
import pytest

import grains

FS = 62.5


def stream(n=1600, period=80.0, ramp_at=1100, slope=0.01, seed=0, noise=0.05):
    rng = np.random.default_rng(seed)
    i = np.arange(n)
    phase = 2 * np.pi * i / period
    mag = 2.0 + 0.5 * np.sin(phase) + 0.2 * np.cos(2 * phase) + noise * rng.standard_normal(n)
    mag = mag + np.where(i >= ramp_at, slope * (i - ramp_at), 0.0)
    return i / FS, mag * np.cos(phase), mag * np.sin(phase)


def detector(**kw):
    args = dict(
        threshold=4.0,
        period_samples=80.0,
        window=400,
        horizon=200,
        gp=grains.GaussianProcess(variance=0.3, length_scale=1.0, noise_level=0.01),
    )
    args.update(kw)
    return grains.ProximityDetector(**args)


@pytest.mark.parametrize("optimize", [True, False])
def test_no_alarm_before_the_ramp_and_an_alarm_soon_after(optimize):
    t, fx, fy = stream()
    r = detector(optimize=optimize).run(t, fx, fy)
    assert r.stop_index is not None and r.stop_reason == "z_score"
    assert 1100 <= r.stop_index < 1100 + 60, r.stop_index
    assert np.all(np.isnan(r.z[:400])) and np.all(np.isfinite(r.z[400:]))
    # Before the ramp the stream is normal: z stays modest.
    assert np.max(r.z[400:1100]) < 4.0


def test_no_alarm_without_a_ramp():
    t, fx, fy = stream(n=2000, ramp_at=10**9, seed=3)
    r = detector().run(t, fx, fy)
    assert r.stop_index is None
    assert np.sqrt(np.mean(r.z[400:] ** 2)) < 2.0


def test_push_by_push_equals_run():
    t, fx, fy = stream(n=1300, ramp_at=1000, seed=5)
    r = detector().run(t, fx, fy)
    d = detector()
    states = []
    for i in range(len(t)):
        dec = d.push(t[i], fx[i], fy[i])
        states.append(dec.state)
        np.testing.assert_equal([dec.z, dec.mean, dec.std], [r.z[i], r.mean[i], r.std[i]])
        assert dec.force_magnitude_n == pytest.approx(np.hypot(fx[i], fy[i]), rel=1e-15)
    assert d.alarm_index == r.stop_index
    assert states[0] == "warming_up" and states[500] == "clear" and states[-1] == "proximity"


def test_alarm_is_latched_until_reset():
    t, fx, fy = stream(n=1300, ramp_at=1000)
    d = detector()
    r = d.run(t, fx, fy)
    assert r.stop_index is not None
    last = d.push(t[-1] + 1 / FS, 0.0, 0.0)  # back to a small force: still latched
    assert last.state == "proximity" and last.alarm_index == r.stop_index
    d.reset()
    assert d.samples_seen == 0 and d.alarm_index is None
    assert d.push(0.0, 1.0, 0.0).state == "warming_up"


def test_refit_schedule_and_fit_info():
    t, fx, fy = stream(n=1000, ramp_at=10**9)
    d = detector(stride=100)
    d.run(t, fx, fy)
    # Fits after samples 400, 500, ..., 1000.
    assert d.refits == 7
    info = d.last_fit
    assert info["at_sample"] == 1000
    # the fitted period is the stream's (80 samples) to 1 %, not just inside the ±10 % bounds
    # [72, 88] (measured: 80.05)
    assert info["periodicity"] == pytest.approx(80.0, rel=0.01)
    assert info["evaluations"] > 0


def test_stride_one_refits_after_every_sample():
    t, fx, fy = stream(n=800, ramp_at=650, slope=0.02)
    d = detector(stride=1)
    r = d.run(t, fx, fy)
    assert d.refits == 800 - 400 + 1 and d.last_fit["at_sample"] == 800
    assert np.all(np.isfinite(r.z[400:]))
    assert r.stop_reason == "z_score" and 650 <= r.stop_index < 650 + 80


def test_fixed_hyperparameters_without_optimisation():
    t, fx, fy = stream(n=800, ramp_at=10**9)
    d = detector(optimize=False)
    d.run(t, fx, fy)
    assert d.last_fit["evaluations"] == 0
    assert d.last_fit["length_scale"] == 1.0 and d.last_fit["periodicity"] == 80.0


def test_hard_force_limit_is_independent_of_the_gp():
    d = detector(force_limit_n=5.0)
    dec = d.push(0.0, 3.0, 4.0)
    assert dec.state == "proximity" and dec.alarm_reason == "force_limit"


def test_baseline_detector():
    b = grains.ForceThresholdDetector()
    assert b.threshold_n == 15.0
    t, fx, fy = stream(n=300, ramp_at=100, slope=0.2)
    r = b.run(t, fx, fy)
    mag = np.hypot(fx, fy)
    assert r.stop_index == int(np.argmax(mag >= 15.0))
    assert np.all(np.isnan(r.z))
    assert b.push(t[-1] + 0.016, 1.0, 1.0).state == "proximity"
    b.reset()
    assert b.push(0.0, 1.0, 1.0).state == "clear"


def test_detector_repr_and_settings():
    d = detector(stride=50)
    assert "ProximityDetector(threshold=4" in repr(d)
    assert (d.window, d.horizon, d.stride, d.optimize) == (400, 200, 50, True)
    assert grains.ProximityDetector(threshold=3.9, period_samples=438.6).stride == 1000
    assert d.period_samples == 80.0 and "period_samples=80" in repr(d)


def test_gp_settings_template_is_read_once_and_fully():
    """The detector reads its GP settings from one GaussianProcess: the same stream with the
    template's bounds spelled out as the detector's defaults gives the same z bit for bit, and
    a template setting changes the result (so it is read)."""
    t, fx, fy = stream(n=1300, ramp_at=1000, seed=5)
    base = detector().run(t, fx, fy)
    spelled = grains.GaussianProcess(
        variance=0.3,
        length_scale=1.0,
        noise_level=0.01,
        length_scale_bounds=(0.2, 1e5),
        variance_bounds=(1e-5, 1e5),
        noise_level_bounds=(1e-5, 1e5),
        periodicity_bounds=(80.0 * (1 - 0.1), 80.0 * (1 + 0.1)),
    )
    np.testing.assert_array_equal(detector(gp=spelled).run(t, fx, fy).z, base.z)
    other = detector(gp=grains.GaussianProcess(variance=0.3, length_scale=1.0, noise_level=0.01, normalize_y=True))
    assert not np.array_equal(other.run(t, fx, fy).z[400:], base.z[400:], equal_nan=True)


def test_preprocessing_only_when_given():
    t, fx, fy = stream(n=1500, ramp_at=1100)
    still = 60
    tt = np.concatenate([np.arange(still) / FS, t + still / FS])
    # A sensor offset; the still period is noisy, as a live sensor's is (a constant reading is a
    # dead sensor).
    noise = 0.05 * np.random.default_rng(1).standard_normal((2, still))
    xx = np.concatenate([2.5 + noise[0], fx + 2.5])
    yy = np.concatenate([-0.7 + noise[1], fy - 0.7])
    pipe = grains.ForcePipeline(n_still=still, order=2, cutoff_hz=20.0)
    r = detector(preprocess=pipe).run(tt, xx, yy)
    assert np.all(np.isnan(r.z[: still + 400])) and np.isfinite(r.z[still + 400])
    assert still + 1100 <= r.stop_index < still + 1100 + 80
    # The detector took a copy: the pipeline given is untouched.
    assert not pipe.is_ready
    # Equivalent to pushing through the pipeline by hand.
    pipe2 = grains.ForcePipeline(n_still=still, order=2, cutoff_hz=20.0)
    out = [pipe2.push(a, b) for a, b in zip(xx, yy, strict=True)]
    keep = [i for i, o in enumerate(out) if o is not None]
    px, py = np.array([out[i] for i in keep]).T
    r2 = detector().run(tt[keep], px, py)
    np.testing.assert_array_equal(r.z[keep], r2.z)
    assert "ForcePipeline(n_still=60" in repr(pipe)


def test_a_failed_refit_is_reported_and_fails_safe():
    d = detector(window=10, horizon=5, stride=5, threshold=1e300, force_limit_n=None, optimize=False)
    decisions = []
    for i in range(40):
        f = 1e160 if i == 12 else 1.0 + 0.1 * np.sin(i)  # finite but absurd: the LML overflows
        decisions.append(d.push(i / FS, f, 0.0))
    assert decisions[14].refit_failed and "not finite" in d.last_refit_error
    assert decisions[15].state == "proximity" and decisions[15].alarm_reason == "model_fault"
    assert not decisions[30].refit_failed and np.isfinite(decisions[30].z)
    d.reset()
    assert d.last_refit_error is None
