"""The UR adapters: RTDE receive against a fake controller on 127.0.0.1:30004, the control
interface (which needs a real controller) through an autospec of ur-rtde's class."""

from __future__ import annotations

import time
from unittest import mock

import numpy as np
import pytest

import grains
from grains.rig import ArmCommandError, DeviceProtocolError, Rig, probe
from grains.rig.fakes import FakeRTDE, ReplaySource, port_free, rtde_force, rtde_pose
from grains.rig.ur import RECEIVE_VARIABLES, URArm, URForceSource

rtde_receive = pytest.importorskip("rtde_receive", reason="needs the 'ur' extra (ur-rtde)")
rtde_control = pytest.importorskip("rtde_control", reason="needs the 'ur' extra (ur-rtde)")


@pytest.fixture
def fake_controller(request):
    if not port_free(30004):
        pytest.skip("127.0.0.1:30004 is taken (the RTDE receive interface hard-codes the port)")
    kw = getattr(request, "param", {})
    try:
        srv = FakeRTDE(**kw)
    except OSError as e:
        pytest.skip(f"cannot serve RTDE on 127.0.0.1:30004: {e}")
    yield srv
    srv.close()


def test_rtde_receive_serves_exact_samples_at_62_5_hz(fake_controller):
    rr = rtde_receive.RTDEReceiveInterface("127.0.0.1", 62.5, RECEIVE_VARIABLES)
    try:
        src = URForceSource(receive=rr, frequency_hz=62.5)
        src.start()
        got, ts = [], []
        t_end = time.monotonic() + 1.0
        while time.monotonic() < t_end:
            w = src.read(0.1)
            if w is not None:
                got.append(w)
                ts.append(rr.getTimestamp())
        info = fake_controller.info()
        assert info["frequency"] == 62.5 and info["variables"] == RECEIVE_VARIABLES
        assert len(got) >= 60
        for w, t in zip(got, ts, strict=True):
            k = round(t * 62.5)
            assert (w.fx, w.fy, w.fz, w.tx, w.ty, w.tz) == rtde_force(k)  # exact
        assert rr.getActualTCPPose()[1:] == list(rtde_pose(0)[1:])
        arm_pose = URArm(control=mock.create_autospec(rtde_control.RTDEControlInterface, instance=True), receive=rr)
        assert arm_pose.orientation == rtde_pose(0)[3:]
    finally:
        rr.disconnect()


@pytest.mark.parametrize("fake_controller", [{"drop_after": 20}], indirect=True)
@pytest.mark.injects_fault
def test_rtde_server_dropping_mid_stream_is_a_grains_error(fake_controller):
    rr = rtde_receive.RTDEReceiveInterface("127.0.0.1", 62.5, RECEIVE_VARIABLES)
    try:
        src = URForceSource(receive=rr, frequency_hz=62.5)
        src.start()
        t0 = time.monotonic()
        with pytest.raises(grains.GrainsError) as e:
            while time.monotonic() - t0 < 3.0:
                src.read(0.05)
        assert isinstance(e.value, DeviceProtocolError)
        assert time.monotonic() - t0 < 2.0
        # In the loop, the same drop is a fail-safe stop.
        cal = grains.Calibration.for_material("sand")
        arm = mock.create_autospec(rtde_control.RTDEControlInterface, instance=True)
        with pytest.raises(grains.GrainsError):
            probe(Rig(arm=_ur_arm(arm), source=src), cal, None, None, 0.04, path_xy=np.zeros((10, 2)), zero_s=0)
        arm.servoStop.assert_called() if arm.servoL.called else arm.stopL.assert_called()
    finally:
        rr.disconnect()


def _receive_mock():
    rr = mock.create_autospec(rtde_receive.RTDEReceiveInterface, instance=True)
    rr.getActualTCPPose.return_value = [0.4, -0.1, 0.3, 0.0, 3.14, 0.0]
    return rr


def _ur_arm(control, **kw):
    return URArm(control=control, receive=_receive_mock(), **kw)


def _control(servo_returns=None):
    c = mock.create_autospec(rtde_control.RTDEControlInterface, instance=True)
    for name in ("moveL", "servoStop", "setWatchdog", "kickWatchdog", "zeroFtSensor"):
        getattr(c, name).return_value = True
    c.stopL.return_value = None
    c.getAsyncOperationProgress.return_value = -1
    if servo_returns is None:
        c.servoL.return_value = True
    else:
        c.servoL.side_effect = servo_returns
    return c


def _stream(n, alarm_at=None):
    f = _live_force(n)
    if alarm_at is not None:
        f[alarm_at:] = 100.0  # over the detector's 50 N force limit below
    return f


def _cal():
    return grains.Calibration.for_material("sand")


def test_ur_arm_one_servoL_per_tick_and_the_stop_in_the_alarm_tick():
    c = _control()
    arm = _ur_arm(c)
    n, alarm = 40, 25
    det = grains.ForceThresholdDetector(threshold_n=50.0)
    src = ReplaySource(_stream(n, alarm))
    path = np.column_stack([np.linspace(0.4, 0.45, n), np.full(n, -0.1)])
    log = probe(Rig(arm=arm, source=src, surface_z_m=0.2), _cal(), None, None, 0.04, path_xy=path, detector=det)
    assert log.stop_index == alarm
    assert c.servoL.call_count == alarm + 1  # samples 0..alarm, none after
    names = [n for n, *_ in c.method_calls]
    i_stop = names.index("servoStop")
    assert names[i_stop - 1] == "servoL" and "servoL" not in names[i_stop:]
    assert c.kickWatchdog.call_count >= c.servoL.call_count  # every period
    c.setWatchdog.assert_called_once_with(10.0)
    pose, speed, acc, dt, lookahead, gain = c.servoL.call_args_list[3].args
    assert pose == [pytest.approx(path[3, 0]), pytest.approx(path[3, 1]), pytest.approx(0.16), 0.0, 3.14, 0.0]
    assert dt == pytest.approx(1 / 62.5) and (lookahead, gain) == (0.1, 300.0)
    assert names[-1] in ("moveL", "getAsyncOperationProgress", "kickWatchdog")  # retract after the stop


@pytest.mark.injects_fault
def test_ur_servoL_false_stops_with_an_error():
    c = _control(servo_returns=[True] * 10 + [False] * 100)
    arm = _ur_arm(c)
    with pytest.raises(ArmCommandError, match="refused or failed to servo to sample 10"):
        probe(Rig(arm=arm, source=ReplaySource(_stream(50))), _cal(), None, None, 0.04, path_xy=np.zeros((50, 2)))
    c.servoStop.assert_called()
    assert c.servoL.call_count == 11


@pytest.mark.injects_fault
def test_ur_watchdog_false_is_a_refusal():
    c = _control()
    c.kickWatchdog.side_effect = [True] * 5 + [False] * 100
    with pytest.raises(ArmCommandError):
        probe(
            Rig(arm=_ur_arm(c), source=ReplaySource(_stream(50))), _cal(), None, None, 0.04, path_xy=np.zeros((50, 2))
        )
    c.servoStop.assert_called()


@pytest.mark.injects_fault
def test_ur_moveL_false_before_streaming_is_an_error():
    c = _control()
    c.moveL.return_value = False
    with pytest.raises(ArmCommandError, match="move above the start"):
        probe(Rig(arm=_ur_arm(c), source=ReplaySource(_stream(5))), _cal(), None, None, 0.04, path_xy=np.zeros((5, 2)))
    c.servoL.assert_not_called()


def test_upper_range_registers_flag():
    with (
        mock.patch.object(rtde_control, "RTDEControlInterface", autospec=True) as ctl,
        mock.patch.object(rtde_receive, "RTDEReceiveInterface", autospec=True) as rcv,
    ):
        ctl.FLAG_UPLOAD_SCRIPT = rtde_control.RTDEControlInterface.FLAG_UPLOAD_SCRIPT
        ctl.FLAG_UPPER_RANGE_REGISTERS = rtde_control.RTDEControlInterface.FLAG_UPPER_RANGE_REGISTERS
        rcv.return_value.getActualTCPPose.return_value = [0, 0, 0, 0, 3.14, 0]
        URArm("192.0.2.10", upper_range_registers=True, frequency_hz=500.0)
        flags = ctl.call_args.args[2]
        assert int(flags) & int(rtde_control.RTDEControlInterface.FLAG_UPPER_RANGE_REGISTERS)
        assert rcv.call_args.args[4] is True


def _live_force(n):
    """A force of about 1 N with a live sensor's noise (a constant reading is a dead sensor)."""
    return 1.0 + 0.02 * np.random.default_rng(n).standard_normal((n, 2))
