"""The adapters against fake devices speaking the real protocols (127.0.0.1, pseudo-terminals)."""

from __future__ import annotations

import os
import struct
import sys
import time

import numpy as np
import pytest

import grains
from grains.rig import Rig, SensorTimeoutError, probe
from grains.rig.fakes import FakeArm, FakeFT300, FakeRDT, FakeURCap
from grains.rig.ft300 import START_STREAM, STOP_STREAM, FrameParser, FT300Serial, FT300URCap, encode_frame
from grains.rig.rdt import RDTSource

pytestmark = pytest.mark.skipif(not hasattr(os, "openpty"), reason="needs POSIX pseudo-terminals")


def _ramp(k):
    return (0.01 * k, -0.5 - 0.01 * (k % 7), 2.0, 0.001 * (k % 5), -0.002, 0.003)


def _collect(src, seconds):
    out, end = [], time.monotonic() + seconds
    while time.monotonic() < end:
        w = src.read(0.05)
        if w is not None:
            out.append(w)
    return out


def test_ft300_start_command_bytes_and_stream_rate():
    pytest.importorskip("serial")
    assert START_STREAM == bytes.fromhex("09 10 01 9A 00 01 02 02 00 CD CA")
    with FakeFT300(_ramp) as dev:
        src = FT300Serial(dev.device)
        src.start()
        assert dev.started.wait(2.0)
        got = _collect(src, 1.0)
        src.stop()
        assert dev.stopped.wait(2.0)
        assert START_STREAM in dev.received
        assert STOP_STREAM in dev.received[dev.received.index(START_STREAM) :] or dev.received.endswith(b"\xff" * 8)
    assert len(got) >= 90, f"{len(got)} frames/s"
    k0 = round(got[0].fx * 100)
    for j, w in enumerate(got):
        exp = _ramp(k0 + j)
        assert (w.fx, w.fy, w.fz) == pytest.approx(exp[:3], abs=5e-3)
        assert (w.tx, w.ty, w.tz) == pytest.approx(exp[3:], abs=5e-4)
    assert all(b.t_s > a.t_s for a, b in zip(got, got[1:], strict=False))
    assert src.stats()["crc_errors"] == 0


def test_ft300_resynchronises_after_a_corrupt_byte_and_a_split_frame():
    pytest.importorskip("serial")
    with FakeFT300(_ramp, corrupt={10, 11}, split={20, 21}) as dev:
        src = FT300Serial(dev.device)
        src.start()
        got = _collect(src, 0.5)
        src.stop()
    ks = [round(w.fx * 100) for w in got]
    assert 10 not in ks and 11 not in ks  # the corrupted frames are dropped
    assert 20 in ks and 21 in ks and 12 in ks  # the split ones and those after are read
    assert ks == sorted(ks)
    st = src.stats()
    assert st["crc_errors"] >= 2 and st["dropped_bytes"] >= 2


def test_frame_parser_counts_what_it_drops():
    p = FrameParser()
    f = [encode_frame(k, 0, 0, 0, 0, 0) for k in range(4)]
    bad = bytearray(f[1])
    bad[5] ^= 1
    data = b"\x01\x02" + f[0] + bytes(bad) + f[2][:9]
    assert [v[0] for v in p.feed(data)] == [0.0]
    assert [v[0] for v in p.feed(f[2][9:] + f[3])] == [2.0, 3.0]
    assert p.crc_errors == 1 and p.dropped_bytes >= 2 + 16 - 1


@pytest.mark.injects_fault
def test_ft300_silence_stops_the_loop_within_80_ms():
    pytest.importorskip("serial")
    cal = grains.Calibration.for_material("sand")
    path = np.column_stack([np.linspace(0.1, 0.2, 600), np.zeros(600)])
    with FakeFT300(lambda k: (1.0 + 0.01 * (k % 7), 0.5, 0, 0, 0, 0), silence_after=300) as dev:
        arm = FakeArm()
        src = FT300Serial(dev.device)
        t0 = time.monotonic()
        with pytest.raises(SensorTimeoutError, match="silent for") as e:
            probe(Rig(arm=arm, source=src), cal, None, None, 0.04, path_xy=path, zero_s=0.5, progress=False)
        elapsed = time.monotonic() - t0
        assert dev.stopped.wait(2.0)  # the stream was stopped on the way out
    log = e.value.log
    assert ("stop", None) in arm.calls
    # 0.5 s still + the rest of the 300 frames streamed at 62.5 Hz, then <= 80 ms of silence
    assert 0 < len(log) < 300 * 62.5 / 100
    assert elapsed < 5.0
    msg = str(e.value)
    silent_ms = float(msg.split("silent for ")[1].split(" ms")[0])
    assert 80 <= silent_ms < 120


def test_urcap_socket_split_and_merged_tuples():
    with FakeURCap(_ramp) as dev:
        src = FT300URCap("127.0.0.1", dev.port)
        src.start()
        got = _collect(src, 0.6)
        src.stop()
    assert len(got) >= 50
    ks = [round(w.fx * 100) for w in got]
    assert ks == list(range(ks[0], ks[0] + len(ks)))  # none lost across the splits and merges
    assert src.stats()["bad"] == 0
    assert (got[3].fy, got[3].fz) == pytest.approx(_ramp(ks[3])[1:3], abs=5e-3)


@pytest.mark.parametrize(
    ("kind", "cpf", "cpt"),
    [("ati", 1_000_000.0, 1_000_000.0), ("onrobot", 10_000.0, 100_000.0)],
)
def test_rdt_commands_scaling_and_drops(kind, cpf, cpt):
    drop = {50, 51, 52, 120}
    with FakeRDT(_ramp, counts_per_force=cpf, counts_per_torque=cpt, rate_hz=1000.0, drop=drop) as dev:
        src = RDTSource("127.0.0.1", dev.port, kind=kind)
        src.start()
        got = _collect(src, 0.3)
        assert src.zero()
        time.sleep(0.05)
        src.flush()  # what came before the bias
        biased = src.read(0.1)
        src.stop()
        time.sleep(0.05)
    cmds = dev.commands
    assert cmds[0] == struct.pack(">HHI", 0x1234, 2, 0) == bytes.fromhex("1234 0002 00000000")
    assert struct.pack(">HHI", 0x1234, 0x42, 0) in cmds
    assert cmds[-1] == struct.pack(">HHI", 0x1234, 0, 0)
    assert len(got) >= 200, "~1 kHz"
    w = got[10]
    k = round(w.fx * 100)
    exp = _ramp(k)
    assert (w.fx, w.fy, w.fz, w.tx, w.ty, w.tz) == pytest.approx(exp, abs=1.5 / cpt + 1.5 / cpf)
    assert src.stats()["lost"] == len(drop)
    assert biased is not None and abs(biased.fy) < 0.1  # relative to the bias sample


class _BufferedPort:
    """A pyserial-like port holding bytes that have already arrived."""

    timeout = 0.005

    def __init__(self) -> None:
        self.buf = bytearray()

    @property
    def in_waiting(self) -> int:
        return len(self.buf)

    def read(self, n: int) -> bytes:
        out = bytes(self.buf[:n])
        del self.buf[:n]
        return out

    def write(self, data: bytes) -> int:
        return len(data)

    def reset_input_buffer(self) -> None:
        self.buf.clear()

    def close(self) -> None:
        pass


def test_ft300_returns_a_frame_already_received_even_with_a_zero_timeout():
    # A loop that comes back late asks with no time left: the frames waiting in the port are
    # its answer, not silence.
    port = _BufferedPort()
    src = FT300Serial(port)
    src.start()
    port.buf += encode_frame(1.25, -0.5, 2.0, 0.0, 0.0, 0.0) + encode_frame(1.5, -0.5, 2.0, 0.0, 0.0, 0.0)
    first, second = src.read(0.0), src.read(0.0)
    assert first is not None and second is not None
    assert (first.fx, second.fx) == (pytest.approx(1.25), pytest.approx(1.5))
    assert src.read(0.0) is None  # nothing left: None, at once


class _StallingArm(FakeArm):
    """Holds the interpreter (no thread switch) for ``stall_s`` in servo number ``at``: a loop
    that comes back late, and a fake sensor in this process that is held up meanwhile."""

    def __init__(self, at: int, stall_s: float) -> None:
        super().__init__()
        self.at, self.stall_s = at, stall_s

    def servo(self, xyz, dt_s):
        if self.servos == self.at:
            end = time.perf_counter() + self.stall_s
            while time.perf_counter() < end:
                pass
        return super().servo(xyz, dt_s)


def _probe_a_fake_ft300(n: int, arm: FakeArm, **kw):
    """The loop along a straight path of ``n`` samples, the FT 300 streaming a slow ramp."""
    cal = grains.Calibration.for_material("sand")
    path = np.column_stack([np.linspace(0.1, 0.2, n), np.zeros(n)])
    with FakeFT300(lambda k: (1.0 + 0.001 * k, 0.5, 0, 0, 0, 0)) as dev:
        rig = Rig(arm=arm, source=FT300Serial(dev.device))
        return probe(rig, cal, None, None, 0.04, path_xy=path, zero_s=0.2, progress=False, **kw)


@pytest.mark.skipif(sys.platform != "linux", reason="loopback timing measured on Linux")
def test_a_late_loop_is_not_read_as_a_silent_sensor():
    pytest.importorskip("serial")
    interval = sys.getswitchinterval()
    sys.setswitchinterval(1.0)  # the stall keeps the sensor's thread from running
    try:
        log = _probe_a_fake_ft300(150, _StallingArm(at=60, stall_s=0.12), max_missed_periods=20)
    finally:
        sys.setswitchinterval(interval)
    # 120 ms without a frame, longer than the 80 ms bound, but the loop was the one away.
    assert len(log) == 150
    assert log.meta["loop"]["fault"] is None and log.meta["loop"]["missed_periods"] >= 1


@pytest.mark.skipif(sys.platform != "linux", reason="loopback timing measured on Linux")
def test_ft300_through_the_loop_resampled_to_62_5_hz():
    pytest.importorskip("serial")
    log = _probe_a_fake_ft300(120, FakeArm())
    assert len(log) == 120
    loop = log.meta["loop"]
    assert loop["resampled"] and loop["source_rate_hz"] == 100.0
    assert loop["missed_periods"] <= 3
    np.testing.assert_allclose(np.diff(log.t_s), 1 / 62.5)
