"""Bad input is a typed error (GrainsError, and ValueError for bad arguments/data), never a
crash, and a rejected sample changes nothing."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import grains


def gp(**kw):
    args = dict(periodicity=10.0, variance=1.0, length_scale=1.0, noise_level=0.1)
    args.update(kw)
    return grains.GaussianProcess(**args)


T = np.arange(1, 31, dtype=float)
Y = np.sin(T)


@pytest.mark.parametrize(
    ("t", "y"),
    [
        (T, np.where(T == 5, np.nan, Y)),
        (np.where(T == 5, np.inf, T), Y),
        (T, Y[:-1]),
        (T[:1], Y[:1]),
        (T.reshape(5, 6), Y),
    ],
    ids=["nan-y", "inf-t", "mismatched", "one-point", "2-d"],
)
def test_gp_bad_data(t, y):
    with pytest.raises(grains.InvalidInputError) as info:
        gp().fit(t, y)
    assert isinstance(info.value, ValueError) and isinstance(info.value, grains.GrainsError)


@pytest.mark.parametrize(
    "kw",
    [
        dict(variance=0.0),
        dict(length_scale=-1.0),
        dict(noise_level=-1e-3),
        dict(periodicity=0.0),
        dict(variance=np.nan),
        dict(length_scale_bounds=(1.0, 0.1)),
        dict(noise_level_bounds=(0.0, 1.0)),
        dict(engine="magic"),
        dict(alpha=-1.0),
    ],
)
def test_gp_bad_hyperparameters(kw):
    with pytest.raises(grains.InvalidInputError):
        gp(**kw).fit(T, Y)


@pytest.mark.parametrize(
    "kw",
    [
        dict(periodicity="x"),
        dict(variance=None),
        dict(max_iter=-3),
        dict(max_iter=2.5),
        dict(time_budget_s="soon"),
        dict(time_budget_s=0.0),
        dict(time_budget_s=float("inf")),
    ],
)
def test_gp_bad_types_are_grains_errors(kw):
    with pytest.raises(grains.InvalidInputError):
        gp(**kw).fit(T, Y)


def test_a_gp_fit_has_a_time_budget():
    """A tuned fit stops at its wall-time budget (default 60 s) with a NumericalError, instead
    of holding the caller for as long as the optimiser likes; None lifts it."""
    assert grains.GaussianProcess().time_budget_s == 60.0
    with pytest.raises(grains.NumericalError, match="budget"):
        gp(time_budget_s=1e-9).fit(T, Y)
    assert np.isfinite(gp(time_budget_s=None).fit(T, Y).log_marginal_likelihood_value_)
    gp(time_budget_s=1e-9).fit(T, Y, optimize=False)  # no tuning: nothing to budget


_INTERRUPTED_FIT = """
import os, signal, sys, time
import numpy as np
import grains

# Ctrl-C raises KeyboardInterrupt here even when the parent ignores SIGINT (a test worker
# does, and a child inherits that)
signal.signal(signal.SIGINT, signal.default_int_handler)

def threads():
    return len(os.listdir("/proc/self/task"))

n = 2000  # a dense tuned fit of a minute or more on a 2-core machine
t = np.arange(n, dtype=float)
y = np.sin(2 * np.pi * t / 125) + 0.1 * np.random.default_rng(0).normal(size=n)
gp = grains.GaussianProcess(periodicity=120.0, engine="dense", time_budget_s=None)
before = threads()
print("fitting", flush=True)
try:
    gp.fit(t, y)
    print("finished", flush=True)
except KeyboardInterrupt:
    t_int = time.monotonic()
    print("interrupted", flush=True)
    while threads() > before and time.monotonic() - t_int < 60:
        time.sleep(0.05)
    print("ended", time.monotonic() - t_int, threads() - before, flush=True)
"""


def test_ctrl_c_interrupts_a_tuned_gp_fit_and_its_thread_ends():
    """Ctrl-C during a long tuned fit: KeyboardInterrupt at once (the caller waits without the
    GIL and checks for signals), and the fit's own thread stops before its next evaluation."""
    import os
    import signal
    import time

    if not os.path.isdir("/proc/self/task"):
        pytest.skip("SIGINT and a thread count through /proc: Linux")
    proc = subprocess.Popen([sys.executable, "-c", _INTERRUPTED_FIT], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "fitting"
        time.sleep(1.0)
        sent = time.monotonic()
        proc.send_signal(signal.SIGINT)
        assert proc.stdout.readline().strip() == "interrupted"
        waited = time.monotonic() - sent
        ended = proc.stdout.readline().split()
        proc.wait(timeout=60)
    finally:
        proc.kill()
    print(f"\ninterrupted {waited:.2f} s after Ctrl-C; the fit's thread ended {float(ended[1]):.2f} s later")
    assert waited < 5.0  # the whole fit takes a minute or more
    assert ended[0] == "ended" and int(ended[2]) <= 0  # no thread left behind
    assert float(ended[1]) < 30.0  # within one evaluation, not the rest of the fit


def test_gp_bad_theta():
    g = gp().fit(T, Y, optimize=False)
    with pytest.raises(ValueError):
        g.log_marginal_likelihood([0.0, 0.0, 0.0])
    with pytest.raises(ValueError):
        g.predict([np.nan])


@pytest.mark.parametrize(
    "kw",
    [
        dict(window=1),
        dict(window=0),
        dict(horizon=0),
        dict(stride=0),
        dict(stride=300),
        dict(threshold=np.nan),
        dict(period_samples=-5.0),
        dict(gp=grains.GaussianProcess(variance=0.0)),
        dict(max_gap_s=0.0),
        dict(gp=grains.GaussianProcess(periodicity_bounds=(1.0,))),
        dict(gp=grains.GaussianProcess(periodicity=49.0)),  # the detector's period is period_samples
        dict(gp=grains.GaussianProcess(engine="magic")),
        dict(gp=grains.GaussianProcess(max_iter=True)),
        dict(gp="not a GaussianProcess"),
    ],
)
def test_detector_bad_settings(kw):
    args = dict(threshold=3.0, period_samples=50.0, window=400, horizon=200)
    args.update(kw)
    with pytest.raises(grains.InvalidInputError):
        grains.ProximityDetector(**args)


@pytest.mark.parametrize(
    "kw",
    [dict(window=-1), dict(horizon=-5), dict(stride=-1), dict(window=10**11), dict(horizon=10**11)],
    ids=["negative-window", "negative-horizon", "negative-stride", "huge-window", "huge-horizon"],
)
def test_detector_sizes_are_checked_before_allocating(kw):
    args = dict(threshold=3.0, period_samples=50.0, window=400, horizon=200)
    args.update(kw)
    with pytest.raises(grains.InvalidInputError):
        grains.ProximityDetector(**args)


def test_spiral_sizes_are_checked_before_allocating():
    s = grains.SpiralTrajectory(circle_radius_m=0.02, advance_m=0.01, speed_fraction=0.2)
    with pytest.raises(grains.InvalidInputError):
        s.waypoints((0, 0), (1, 0), -4)
    with pytest.raises(grains.InvalidInputError, match="more than"):
        s.waypoints((0, 0), (1, 0), 10**15)
    with pytest.raises(grains.InvalidInputError, match="overflows"):
        s.sample_positions((-1e308, 0), (1e308, 0))
    slow = grains.SpiralTrajectory(circle_radius_m=0.02, advance_m=0.01, speed_fraction=0.2, max_speed_m_s=1e-300)
    with pytest.raises(grains.InvalidInputError, match="more than"):
        slow.sample_positions((0, 0), (0.01, 0))
    tiny = grains.SpiralTrajectory(circle_radius_m=0.02, advance_m=1e-300, speed_fraction=0.2)
    with pytest.raises(grains.InvalidInputError):
        tiny.waypoints((0, 0), (0.01, 0), 10)


# Peak memory of one large dense prediction, measured in a fresh interpreter (the parent's peak
# is whatever earlier tests reached): M = 30 training points, m = 2·10⁶ test points.
_PREDICT_PEAK = """
import resource, sys
import numpy as np
import grains
t = np.arange(1, 31, dtype=float)
g = grains.GaussianProcess(periodicity=10.0, variance=1.0, length_scale=1.0, noise_level=0.1, engine="dense")
g.fit(t, np.sin(t), optimize=False)
ts = np.linspace(0, 100, int(sys.argv[1]))
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
mean, std = g.predict(ts, return_std=True)
after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print((after - before) * 1024)
"""


def test_large_prediction_sets_are_blocked_not_materialised():
    g = gp(engine="dense").fit(T, Y, optimize=False)
    ts = np.linspace(0, 100, 3000)
    mean, std = g.predict(ts, return_std=True)
    # Blocked: the same numbers as predicting in pieces that cross the blocks' edges.
    pieces = [g.predict(ts[i : i + 700], return_std=True) for i in range(0, len(ts), 700)]
    np.testing.assert_array_equal(mean, np.concatenate([p[0] for p in pieces]))
    np.testing.assert_array_equal(std, np.concatenate([p[1] for p in pieces]))
    # Not materialised: the M × m cross-covariance of 2·10⁶ test points would be 480 MB; the
    # prediction's peak memory stays below half of that (the arrays in and out are 16 MB each).
    pytest.importorskip("resource")  # getrusage: POSIX only
    m = 2_000_000
    proc = subprocess.run([sys.executable, "-c", _PREDICT_PEAK, str(m)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    grew = int(proc.stdout.split()[-1])
    full = len(T) * m * 8
    print(f"\npredicting {m} points: peak memory +{grew / 1e6:.0f} MB (the cross-covariance: {full / 1e6:.0f} MB)")
    assert grew < full / 2


def test_detector_bad_samples_change_nothing():
    d = grains.ProximityDetector(threshold=3.0, period_samples=50.0, window=10, horizon=5)
    d.push(0.0, 1.0, 0.0)
    d.push(0.016, 1.1, 0.0)
    with pytest.raises(grains.TimestampError, match="gap"):
        d.push(1.0, 1.0, 0.0)
    with pytest.raises(grains.TimestampError, match="backwards"):
        d.push(0.010, 1.0, 0.0)
    with pytest.raises(grains.InvalidInputError, match="fy"):
        d.push(0.032, 1.0, np.nan)
    with pytest.raises(ValueError):
        d.push(np.inf, 1.0, 0.0)
    assert d.samples_seen == 2
    # The first rejected sample latched a fault stop (tests/test_fault_core.py).
    x = d.push(0.032, 1.0, 0.0)
    assert (x.index, x.state, x.alarm_reason) == (2, "proximity", "gap")


def test_detector_run_bad_arrays():
    d = grains.ProximityDetector(threshold=3.0, period_samples=50.0, window=10, horizon=5)
    t = np.arange(20) / 62.5
    with pytest.raises(ValueError, match="length"):
        d.run(t, np.ones(20), np.ones(19))
    with pytest.raises(grains.TimestampError):
        d.run(t[::-1], np.ones(20), np.ones(20))
    with pytest.raises(ValueError, match="1-D"):
        d.run(t.reshape(4, 5), np.ones(20), np.ones(20))
    with pytest.raises(ValueError):
        d.run(["a"] * 20, np.ones(20), np.ones(20))


def test_baseline_bad_input():
    with pytest.raises(ValueError):
        grains.ForceThresholdDetector(threshold_n=0.0)
    b = grains.ForceThresholdDetector()
    with pytest.raises(ValueError):
        b.push(0.0, np.nan, 0.0)
