"""The live detector (refits on a worker thread) against the synchronous one, and its
fail-safe behaviour when a model does not arrive in time."""

from __future__ import annotations

import os
import sys
import threading
import time

import numpy as np
import pytest

import grains
from test_detector import FS, detector, stream


def test_waiting_after_every_push_equals_the_synchronous_detector():
    t, fx, fy = stream(n=1300, ramp_at=1000, seed=5)
    reference = detector(stride=100).run(t, fx, fy)
    live = grains.LiveDetector(detector(stride=100))
    z = []
    for i in range(len(t)):
        z.append(live.push(t[i], fx[i], fy[i]).z)
        assert live.wait_idle(30.0)
    np.testing.assert_array_equal(z, reference.z)
    assert live.alarm_index == reference.stop_index is not None
    assert live.has_model and live.last_fit["at_sample"] == 1200  # 1300 is taken in by the next push


def test_a_model_that_does_not_arrive_in_time_is_a_fault():
    # A dense refit of 1500 points takes far longer than pushing 20 samples.
    dense = grains.GaussianProcess(variance=0.3, length_scale=1.0, noise_level=0.01, engine="dense")
    sync = detector(window=1500, horizon=20, stride=10, gp=dense, optimize=False)
    live = grains.LiveDetector(sync)
    t, fx, fy = stream(n=1600, ramp_at=10**9)
    decisions = [live.push(t[i], fx[i], fy[i]) for i in range(len(t))]
    assert all(d.state == "warming_up" and np.isnan(d.z) for d in decisions[:1520])
    assert decisions[1520].alarm_reason == "model_fault" and decisions[1520].alarm_index == 1520
    assert all(d.state == "proximity" and np.isnan(d.z) for d in decisions[1520:])
    assert live.wait_idle(60.0)


def test_failed_refits_are_reported_and_fail_safe():
    live = grains.LiveDetector(
        detector(window=10, horizon=5, stride=4, threshold=1e300, force_limit_n=None, optimize=False)
    )
    decisions = []
    for i in range(40):
        f = 1e160 if i == 12 else 1.0 + 0.1 * np.sin(i)
        decisions.append(live.push(i / FS, f, 0.0))
        assert live.wait_idle(10.0)
    assert any(d.refit_failed for d in decisions)
    assert "not finite" in live.last_refit_error
    # Waiting after every push makes it deterministic: the first refit whose window holds the
    # non-finite sample 12 fails (reported at sample 14), no model covers sample 15, and the
    # detector alarms there as a model fault (fail-safe), not later on a z-score.
    assert decisions[14].refit_failed and not any(d.refit_failed for d in decisions[:14])
    assert live.alarm_index == 15 and decisions[15].alarm_reason == "model_fault"
    assert np.isfinite(decisions[35].z)
    live.reset()
    assert live.samples_seen == 0 and live.alarm_index is None and not live.has_model


def test_settings_preprocessing_and_bad_input():
    pipe = grains.ForcePipeline(n_still=5, order=2, cutoff_hz=20.0)
    live = grains.LiveDetector(detector(stride=50, preprocess=pipe))
    assert (live.window, live.horizon, live.stride, live.threshold) == (400, 200, 50, 4.0)
    assert "LiveDetector(threshold=4" in repr(live)
    assert live.push(0.0, 1.0, 0.0).state == "warming_up"
    with pytest.raises(grains.TimestampError):
        live.push(-1.0, 1.0, 0.0)
    with pytest.raises(grains.InvalidInputError):
        live.push(0.016, np.nan, 0.0)
    with pytest.raises(ValueError):
        live.wait_idle(-1.0)
    with pytest.raises(grains.InvalidInputError, match="ProximityDetector"):
        grains.LiveDetector("not a detector")
    with pytest.raises(grains.InvalidInputError, match="stride < horizon"):
        grains.LiveDetector(detector())  # stride = horizon: no time for a refit to arrive
    assert live.samples_seen == 1


def test_the_refit_worker_runs_below_the_loop_thread():
    # On a busy machine a worker at the loop's own priority competes with the loop thread for
    # its core (benchmarks/loop_under_load.py); niced, it gives way to the loop.
    live = grains.LiveDetector(detector(stride=50))
    assert live.worker_nice == 10
    if sys.platform.startswith("linux"):
        mine = os.getpriority(os.PRIO_PROCESS, threading.get_native_id())
        for nice, det in ((10, live), (0, grains.LiveDetector(detector(stride=50), worker_nice=0))):
            deadline = time.monotonic() + 5.0
            while det.worker_nice_value is None and time.monotonic() < deadline:
                time.sleep(0.001)
            assert det.worker_nice_value == min(mine + nice, 19)
        assert os.getpriority(os.PRIO_PROCESS, threading.get_native_id()) == mine
    for bad in (-1, 20):
        with pytest.raises(grains.InvalidInputError, match="worker_nice"):
            grains.LiveDetector(detector(stride=50), worker_nice=bad)


def test_a_wait_does_not_hold_up_another_threads_pushes():
    """``wait_idle`` takes the detector's lock only to look (every half millisecond): while one thread waits
    for a slow refit (a dense fit of 3000 points, a second or more), another thread's pushes go
    through. Holding the lock for the whole wait would keep those pushes until it ended."""
    import threading
    import time

    dense = grains.GaussianProcess(variance=0.3, length_scale=1.0, noise_level=0.01, engine="dense")
    live = grains.LiveDetector(detector(window=3000, horizon=40, stride=20, gp=dense, optimize=False))
    t, fx, fy = stream(n=3100, ramp_at=10**9)
    for i in range(3001):  # the first refit is requested
        live.push(t[i], fx[i], fy[i])
    ended = []
    waiter = threading.Thread(target=lambda: ended.append((live.wait_idle(120.0), time.monotonic())))
    waiter.start()
    time.sleep(0.05)  # the waiter is inside wait_idle (the refit takes a second or more)
    pushed = []
    for i in range(3001, 3011):
        live.push(t[i], fx[i], fy[i])
        pushed.append(time.monotonic())
    waiter.join(130.0)
    ((idle, end),) = ended
    assert idle
    # every push returned before the wait (for a refit still running) ended
    assert max(pushed) < end, (max(pushed), end)
