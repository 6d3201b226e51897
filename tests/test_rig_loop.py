"""The probing loop: the same code for fakes, the test bed and hardware; its fail-safes."""

from __future__ import annotations

import numpy as np
import pytest

import grains
from grains.calibration import Calibration
from grains.rig import (
    ArmCommandError,
    LoopOverrunError,
    ModelFaultError,
    Resampler,
    Rig,
    SensorTimeoutError,
    SourceRateError,
    log_force_xy,
    make_detector,
    probe,
)
from grains.rig.fakes import FakeArm, ReplaySource

T = grains.SpiralTrajectory(circle_radius_m=0.02, advance_m=0.01, speed_fraction=0.2).period_samples


def _cal(threshold: float = 3.9, window: int = 2000, horizon: int = 1000) -> Calibration:
    return Calibration(
        speed_fraction=0.2,
        period_samples=T,
        threshold=threshold,
        material="generated",
        circle_radius_m=0.02,
        advance_m=0.01,
        max_speed_m_s=0.08968,
        sample_rate_hz=62.5,
        window=window,
        horizon=horizon,
        pattern_loops=2.0,
    )


def _readme_stream(n: int = 5200) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The README's generated stream: a periodic force, then a rise at sample 4300."""
    i = np.arange(n)
    phase = 2 * np.pi * i / T
    force = 1.2 + 0.25 * np.sin(phase) + 0.03 * np.random.default_rng(0).standard_normal(i.size)
    force += np.where(i >= 4300, 0.002 * (i - 4300), 0.0)
    return i / 62.5, force * np.cos(phase), force * np.sin(phase)


def _path(n: int) -> np.ndarray:
    return np.column_stack([np.linspace(0.4, 0.5, n), np.full(n, -0.1)])


def test_loop_stops_at_the_same_sample_as_detector_run():
    t, fx, fy = _readme_stream()
    cal = _cal()
    expected = make_detector(cal).run(t, fx, fy).stop_index
    assert expected is not None
    arm = FakeArm(realtime=False)
    # At rest the sensor reads a constant offset (exact in binary), which the loop zeroes away.
    rest = (0.5, -0.25)
    src = ReplaySource(np.column_stack([fx, fy]) + rest, rest=rest)
    log = probe(Rig(arm=arm, source=src, surface_z_m=0.1), cal, None, None, 0.04, path_xy=_path(len(t)))
    assert log.stop_index == expected
    assert len(log) == expected + 1
    np.testing.assert_allclose(log_force_xy(log), np.column_stack([fx, fy])[: expected + 1], rtol=0, atol=1e-12)
    # The stop is commanded in the alarm's tick: no servo after it, then the retract.
    kinds = [c[0] for c in arm.calls]
    assert kinds.count("servo") == expected + 1
    i_stop = kinds.index("stop")
    assert kinds[i_stop - 1] == "servo" and kinds[i_stop + 1 :] == ["move_to"]
    assert arm.calls[-1][1][2] == pytest.approx(0.12)  # retracted to the clearance
    assert [c[1][2] for c in arm.calls if c[0] == "servo"][0] == pytest.approx(0.06)  # 4 cm deep
    assert log.meta["loop"]["stop_confirmed"]


def _quick_cal() -> Calibration:
    return _cal(window=200, horizon=100)


@pytest.mark.injects_fault
def test_sensor_silence_stops():
    f = _live_force(400)
    arm = FakeArm()
    src = ReplaySource(f, realtime=True, stall_at=30)
    with pytest.raises(SensorTimeoutError, match="silent") as e:
        probe(Rig(arm=arm, source=src), _quick_cal(), None, None, 0.04, path_xy=_path(400), zero_s=0.1)
    assert arm.stops >= 1 and ("move_to" not in [c[0] for c in arm.calls[arm.calls.index(("stop", None)) :]])
    assert len(e.value.log) == 30 and e.value.log.meta["loop"]["fault"] == "sensor_silent"


@pytest.mark.parametrize("silence_s", [float("nan"), float("inf"), 0.0, -0.05, "80", True])
def test_a_silence_bound_that_could_never_fire_is_refused_before_the_arm_moves(silence_s):
    arm = FakeArm()
    src = ReplaySource(_live_force(50), realtime=True)
    src.silence_s = silence_s
    with pytest.raises(grains.InvalidInputError, match="silence_s"):
        probe(Rig(arm=arm, source=src), _quick_cal(), None, None, 0.04, path_xy=_path(50), zero_s=0.1)
    assert arm.calls == []
    with pytest.raises(grains.InvalidInputError, match="max_missed_periods"):
        probe(
            Rig(arm=arm, source=ReplaySource(_live_force(50))),
            _quick_cal(),
            None,
            None,
            0.04,
            path_xy=_path(50),
            max_missed_periods=1.5,
        )


@pytest.mark.injects_fault
def test_missed_periods_stop():
    class Slow:
        threshold = 3.9

        def __init__(self):
            self.n = 0

        def push(self, t, fx, fy):
            import time

            self.n += 1
            if self.n > 10:
                time.sleep(0.03)  # longer than the 16 ms period
            return grains.ForceThresholdDetector(threshold_n=1e9).push(t, fx, fy)

    arm = FakeArm()
    src = ReplaySource(_live_force(400), realtime=True)
    with pytest.raises(LoopOverrunError, match="3 times|4 times"):
        probe(Rig(arm=arm, source=src), _quick_cal(), None, None, 0.04, path_xy=_path(400), zero_s=0.1, detector=Slow())
    assert arm.stops >= 1


@pytest.mark.injects_fault
def test_arm_refusal_stops_with_a_typed_error():
    arm = FakeArm(realtime=False, fail_at=20)
    src = ReplaySource(_live_force(400))
    with pytest.raises(ArmCommandError, match="servo to sample 20") as e:
        probe(Rig(arm=arm, source=src), _quick_cal(), None, None, 0.04, path_xy=_path(400), zero_s=0.1)
    assert isinstance(e.value, grains.GrainsError)
    assert arm.calls[-1] == ("stop", None)


@pytest.mark.injects_fault
def test_stop_is_retried_until_confirmed_and_latched():
    arm = FakeArm(realtime=False, fail_at=5, stop_failures=2)
    src = ReplaySource(_live_force(50))
    with pytest.raises(ArmCommandError) as e:
        probe(Rig(arm=arm, source=src), _quick_cal(), None, None, 0.04, path_xy=_path(50), zero_s=0.1)
    assert arm.stops == 3
    assert e.value.log.meta["loop"]["stop_confirmed"]
    assert [c[0] for c in arm.calls].count("servo") == 6  # none after the stop
    arm = FakeArm(realtime=False, fail_at=5, stop_failures=10)
    with pytest.raises(ArmCommandError, match="did not confirm the stop"):
        probe(Rig(arm=arm, source=ReplaySource(_live_force(50))), _quick_cal(), None, None, 0.04, path_xy=_path(50))


@pytest.mark.injects_fault
def test_model_fault_stops():
    class Faulty:
        threshold = 3.9

        def push(self, t, fx, fy):
            class D:
                state = "proximity" if t > 0.3 else "clear"
                z = float("nan")
                alarm_reason = "model_fault" if t > 0.3 else None

            return D()

    arm = FakeArm(realtime=False)
    with pytest.raises(ModelFaultError):
        probe(
            Rig(arm=arm, source=ReplaySource(_live_force(100))),
            _quick_cal(),
            None,
            None,
            0.04,
            path_xy=_path(100),
            detector=Faulty(),
        )
    kinds = [c[0] for c in arm.calls]
    assert "stop" in kinds and kinds[-1] == "stop"  # no retract after a fault


def test_ctrl_c_stops_then_reraises():
    class Interrupting(ReplaySource):
        def read(self, timeout_s):
            if self.streaming and self.i == 7:
                raise KeyboardInterrupt
            return super().read(timeout_s)

    arm = FakeArm(realtime=False)
    with pytest.raises(KeyboardInterrupt):
        probe(Rig(arm=arm, source=Interrupting(_live_force(100))), _quick_cal(), None, None, 0.04, path_xy=_path(100))
    assert arm.calls[-1] == ("stop", None)


def test_slower_source_is_refused():
    src = ReplaySource(_live_force(10), rate_hz=50.0)
    with pytest.raises(SourceRateError, match="slower than the calibration"):
        probe(Rig(arm=FakeArm(), source=src), _quick_cal(), None, None, 0.04, path_xy=_path(10))


@pytest.mark.parametrize("rate", [100.0, 500.0])
def test_resampler_keeps_the_force_pattern(rate):
    signal = pytest.importorskip("scipy.signal")
    from fractions import Fraction

    dur = 40.0
    t = np.arange(int(dur * rate)) / rate
    period_s = T / 62.5
    rng = np.random.default_rng(1)
    x = 1.2 + 0.25 * np.sin(2 * np.pi * t / period_s) + 0.1 * np.sin(2 * np.pi * 3 * t / period_s)
    # A tone above the target's Nyquist frequency (45 Hz at 100 Hz, 225 Hz at 500 Hz): it would
    # alias without the anti-aliasing filter.
    x_noisy = x + 0.05 * np.sin(2 * np.pi * 0.45 * rate * t)
    del rng
    r = Resampler(rate, 62.5, channels=1)
    out = [v for k in range(t.size) for v in r.push(t[k], (x_noisy[k],))]
    tk = np.array([o[0] for o in out])
    y = np.array([o[1][0] for o in out])
    np.testing.assert_allclose(np.diff(tk), 1 / 62.5, atol=1e-9)
    frac = Fraction(62.5 / rate).limit_denominator(100)
    ref = signal.resample_poly(x_noisy, frac.numerator, frac.denominator)
    m = min(len(ref), len(y))
    core = slice(100, m - 100)  # away from both ends' transients
    err = y[core] - ref[:m][core]
    assert np.sqrt(np.mean(err**2)) < 0.03 * 0.25  # within 3 % of the pattern's amplitude
    truth = np.interp(tk, t, x)[core]
    assert np.max(np.abs(y[core] - truth)) < 0.02
    naive = np.interp(tk, t, x_noisy)[core]  # decimated without the filter: the tone aliases
    assert np.max(np.abs(naive - truth)) > 0.02


def test_resampler_refuses_50_hz():
    with pytest.raises(SourceRateError, match="50 Hz, slower than the calibration's 62.5 Hz"):
        Resampler(50.0, 62.5)


def test_calibrate_through_the_loop_on_a_rig():
    from grains.rig import calibration_source

    class Spiral(ReplaySource):
        """The empty container's force along any path: periodic in the path's arc length."""

        def __init__(self):
            super().__init__(np.zeros((0, 2)))
            self.arm = None

        def read(self, timeout_s):
            if self.streaming:
                x, y, _ = self.arm.xyz
                ang = np.arctan2(y - self.c[1], x - self.c[0])
                mag = 1.5 + 0.4 * np.sin(ang) + 0.01 * np.sin(17 * self.clock_k)
                self.clock_k += 1
                return grains.rig.Wrench(self.clock_k / 62.5, float(mag * np.cos(ang)), float(mag * np.sin(ang)))
            return super().read(timeout_s)

        def flush(self):
            super().flush()
            self.c = self.arm.xyz[:2]
            self.c = (self.c[0] + 0.02, self.c[1])  # the first circle's centre

    arm = FakeArm(realtime=False)
    src = Spiral()
    src.arm = arm
    rig = Rig(arm=arm, source=src, surface_z_m=0.1)
    report = grains.calibrate(
        calibration_source(rig, 0.04, origin_xy=(0.4, -0.1), zero_s=0.1),
        speed_fractions=(0.6, 0.7),
        advance_total_m=0.06,
        material="fake",
        threshold_rule="paper_max",
    )
    assert report.calibration.material == "fake" and report.calibration.sample_rate_hz == 62.5
    assert all(r.n_scored > 0 for r in report.rows)
    servo_x = [c[1][0] for c in arm.calls if c[0] == "servo"]
    assert min(servo_x) >= 0.4 - 1e-9  # shifted into the base frame


@pytest.mark.parametrize(
    ("module", "extra", "call"),
    [
        ("serial", "serial", lambda: __import__("grains.rig.ft300", fromlist=["x"]).FT300Serial("/dev/null").start()),
        ("rtde_receive", "ur", lambda: __import__("grains.rig.ur", fromlist=["x"]).URArm("192.0.2.1")),
        ("rosbags.highlevel", "ros", lambda: __import__("grains.io", fromlist=["x"]).read_bag("x.bag")),
    ],
)
def test_a_missing_extra_names_the_pip_install(monkeypatch, module, extra, call):
    import sys

    from grains.rig import MissingExtraError

    monkeypatch.setitem(sys.modules, module, None)  # import fails as if not installed
    with pytest.raises(MissingExtraError, match=rf"pip install 'grains\[{extra}\]'") as e:
        call()
    assert isinstance(e.value, grains.GrainsError)


def _live_force(n):
    """A force of about 1 N with a live sensor's noise (a constant reading is a dead sensor)."""
    return 1.0 + 0.02 * np.random.default_rng(n).standard_normal((n, 2))
