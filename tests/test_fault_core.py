"""Fault injection through the Python API (the core side of issue 12): every fault is a latched
stop (``state == "proximity"``, ``alarm_reason`` naming it, ``fault`` True) until ``reset()``,
never only an exception the caller may swallow."""

from __future__ import annotations

import threading

import numpy as np
import pytest

import grains
from test_detector import detector
from test_detector import stream as _stream


def stream(n=900, period=80.0, seed=0, noise=0.05):
    """test_detector's stream without its ramp: the normal pattern alone."""
    return _stream(n=n, period=period, ramp_at=10**9, seed=seed, noise=noise)


def test_a_clean_stream_trips_no_check():
    t, fx, fy = stream(1200)
    r = detector().run(t, fx, fy)
    assert r.stop_index is None and r.stop_reason is None


def push_all(d, t, fx, fy):
    return [d.push(float(a), float(b), float(c)) for a, b, c in zip(t, fx, fy, strict=True)]


def test_a_gap_latches_a_stop_and_later_pushes_return_it():
    t, fx, fy = stream(600)
    d = detector()
    push_all(d, t[:450], fx[:450], fy[:450])
    with pytest.raises(grains.TimestampError, match="gap"):
        d.push(float(t[450]) + 1.0, float(fx[450]), float(fy[450]))
    assert d.samples_seen == 450
    # What a loop that logs the error and goes on sees: a stop, never "clear", never a raise.
    later = push_all(d, t[450:] + 1.0, fx[450:], fy[450:])
    assert all(x.state == "proximity" and x.alarm_reason == "gap" and x.fault for x in later)
    assert all(x.alarm_index == 450 for x in later)
    d.reset()
    assert d.push(0.0, 1.0, 0.0).state == "warming_up"


@pytest.mark.parametrize(
    ("sample", "error"),
    [((np.nan, 1.0, 0.0), grains.InvalidInputError), ((0.0, 1.0, 0.0), grains.TimestampError)],
    ids=["nan", "time-backwards"],
)
def test_a_rejected_sample_after_the_start_is_a_bad_sample_fault(sample, error):
    t, fx, fy = stream(500)
    d = detector()
    push_all(d, t[:420], fx[:420], fy[:420])
    with pytest.raises(error):
        d.push(*sample)
    assert d.samples_seen == 420
    x = d.push(float(t[420]), float(fx[420]), float(fy[420]))
    assert (x.state, x.alarm_reason, x.alarm_index, x.fault) == ("proximity", "bad_sample", 420, True)


def test_a_rejected_first_sample_only_raises():
    d = detector()
    with pytest.raises(grains.InvalidInputError):
        d.push(0.0, np.nan, 0.0)
    assert d.push(0.0, 1.0, 0.0).alarm_reason is None


@pytest.mark.parametrize(
    ("edit", "reason", "at"),
    [
        (lambda i, x, y: (1.25, -0.5) if i >= 500 else (x, y), "dead_sensor", 624),
        (lambda i, x, y: (0.0, 0.0) if i >= 100 else (x, y), "dead_sensor", 224),
        (
            lambda i, x, y: (
                (
                    (2.0 + 1e-3 * np.sin(0.7 * i)) * np.cos(0.1 * i),
                    (2.0 + 1e-3 * np.sin(0.7 * i)) * np.sin(0.1 * i),
                )
                if i >= 100
                else (x, y)
            ),
            "stuck_sensor",
            224,
        ),
        (lambda i, x, y: (x + 50.0, y) if i >= 200 else (x, y), "unstable_window", 399),
        (lambda i, x, y: (x + 50.0, y) if i == 250 else (x, y), "unstable_window", 399),
    ],
    ids=["frozen", "zero", "stuck", "step-in-first-window", "outlier-in-first-window"],
)
def test_sensor_faults_are_latched_stops(edit, reason, at):
    t, fx, fy = stream(900)
    fx, fy = map(np.array, zip(*(edit(i, fx[i], fy[i]) for i in range(len(t))), strict=True))
    d = detector()
    out = push_all(d, t, fx, fy)
    assert all(x.state != "clear" for x in out[at:])
    assert out[-1].state == "proximity" and out[-1].fault
    assert (out[-1].alarm_index, out[-1].alarm_reason) == (at, reason)
    if reason == "unstable_window":
        assert "not stationary" in (d.last_refit_error or "")
        assert all(x.state == "warming_up" for x in out[:at])
    # The checks can be turned off.
    off = detector(dead_samples=None, stuck_spread_n=None, unstable_window_mads=None)
    assert all(x.alarm_reason != reason for x in push_all(off, t, fx, fy))


def test_a_lead_in_keeps_a_start_up_ramp_out_of_the_first_window():
    # A smooth drag (as in the test bed's sand) from a probe starting at rest: 0 N to the
    # pattern in 6 samples. Learnt, the ramp is an outlier to the stationarity check.
    t, _, _ = stream(900)
    i = np.arange(900)
    phase = 2 * np.pi * i / 80
    noise = 0.03 * np.random.default_rng(4).standard_normal(900)
    mag = (1.5 + 0.06 * np.sin(phase) + noise) * np.minimum(i / 6, 1.0)
    fx, fy = mag * np.cos(phase), mag * np.sin(phase)
    r = detector().run(t, fx, fy)
    assert (r.stop_index, r.stop_reason) == (399, "unstable_window")
    d = detector(lead_in=16)
    assert d.lead_in == 16
    out = push_all(d, t, fx, fy)
    assert all(x.state == "warming_up" and np.isnan(x.z) for x in out[:416])
    assert all(x.state == "clear" for x in out[416:])
    with pytest.raises(grains.InvalidInputError, match="lead_in"):
        detector(lead_in=-1)


def test_a_saturated_sensor_is_the_force_limit():
    t, fx, fy = stream(600)
    fx = np.where(np.arange(600) >= 450, 300.0 + 1e-3 * np.arange(600), fx)
    r = detector().run(t, fx, fy)
    assert (r.stop_index, r.stop_reason) == (450, "force_limit")


def test_two_sided_monitoring_stops_on_a_force_drop():
    t, fx, fy = stream(900)
    i = np.arange(900)
    fx, fy = np.where(i >= 700, 0.2 * fx, fx), np.where(i >= 700, 0.2 * fy, fy)
    assert detector(optimize=False).run(t, fx, fy).stop_reason is None
    r = detector(optimize=False, two_sided=True).run(t, fx, fy)
    assert r.stop_reason == "force_drop" and 700 <= r.stop_index < 705
    assert not detector(two_sided=True).push(0.0, 1.0, 0.0).fault


def test_a_refit_over_its_budget_keeps_no_model_and_the_horizon_stops():
    t, fx, fy = stream(700)
    d = detector(refit_budget_s=1e-9)
    r = d.run(t, fx, fy)
    assert "budget" in (d.last_refit_error or "")
    assert (r.stop_index, r.stop_reason) == (400, "model_fault")


@pytest.mark.parametrize(
    "kw",
    [
        dict(gp=grains.GaussianProcess(length_scale_bounds=(1e-5, 10.0))),
        dict(gp=grains.GaussianProcess(variance_bounds=(1e-5, 1e300))),
        dict(gp=grains.GaussianProcess(noise_level_bounds=(1e-20, 1.0))),
        dict(refit_budget_s=0.0),
        dict(refit_budget_s=float("nan")),
        dict(dead_samples=1),
        dict(dead_samples=-1),
        dict(stuck_samples=10**6),
        dict(stuck_spread_n=-1.0),
        dict(unstable_window_mads=0.0),
    ],
)
def test_bad_settings_are_invalid_input(kw):
    with pytest.raises(grains.InvalidInputError):
        detector(**kw)


def test_two_threads_pushing_one_detector_serialize():
    t, fx, fy = stream(1200)
    d = detector()
    errors: list[BaseException] = []
    decisions: list[grains.Decision] = []
    lock = threading.Lock()
    barrier = threading.Barrier(2)

    def worker(part):
        barrier.wait()
        for k in part:
            try:
                x = d.push(float(t[k]), float(fx[k]), float(fy[k]))
            except grains.GrainsError as e:  # a sample that lost the race comes out of order
                with lock:
                    errors.append(e)
            else:
                with lock:
                    decisions.append(x)

    threads = [threading.Thread(target=worker, args=(range(s, 1200, 2),)) for s in (0, 1)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    # Never "Already borrowed", never a corrupted state: every push took its turn, was scored
    # or rejected as a typed error, and the indices of the accepted ones are 0, 1, 2, ...
    assert all(isinstance(e, grains.TimestampError) for e in errors)
    assert len(errors) + len(decisions) == 1200
    assert sorted(x.index for x in decisions) == list(range(len(decisions)))
    assert d.samples_seen == len(decisions)
    if errors:
        # the race's rejected sample latched the stop (the order in which the threads appended
        # their decisions is not the detector's, so the next push is what tells)
        after = d.push(float(t[-1]) + 1.0 / 62.5, float(fx[0]), float(fy[0]))
        assert after.state == "proximity" and after.fault


def test_live_detector_latches_a_gap():
    t, fx, fy = stream(10)
    live = grains.LiveDetector(detector(stride=100))
    live.push(0.0, float(fx[0]), float(fy[0]))
    with pytest.raises(grains.TimestampError):
        live.push(5.0, float(fx[1]), float(fy[1]))
    x = live.push(5.016, float(fx[1]), float(fy[1]))
    assert (x.state, x.alarm_reason, x.fault) == ("proximity", "gap", True)


def test_long_pure_computations_are_refused_by_size():
    s = grains.SpiralTrajectory(circle_radius_m=0.02, advance_m=0.01, speed_fraction=0.2)
    with pytest.raises(grains.InvalidInputError, match="segments per loop"):
        s.discrete_loop_length_m(10**12)
    with pytest.raises(grains.InvalidInputError, match="samples"):
        s.sample_positions((0.0, 0.0), (100.0, 0.0))
