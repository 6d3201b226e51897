"""Robotiq FT 300: its serial data stream (extra ``serial``: pyserial) and the Robotiq URCap's
TCP stream (standard library).

Serial stream mode (Robotiq FT 300 manual, *Data stream*): 19200 baud 8N1, Modbus RTU slave 9.
Writing 0x0200 to holding register 410 (function 16) starts the stream: 16-byte frames at
100 Hz — header 0x20 0x4E, six little-endian int16 (Fx, Fy, Fz in 1/100 N, Mx, My, Mz in
1/1000 N·m), and the CRC-16/MODBUS of the first 14 bytes (little-endian). About 50 bytes of
0xFF stop it. The parser resynchronises on the header after a corrupt or split frame and
counts what it dropped.

URCap stream: with the Robotiq FT 300 URCap installed on a UR controller, the controller serves
the sensor's readings on TCP port 63351 as ASCII tuples ``(fx , fy , fz , mx , my , mz)``
(N, N·m); TCP does not keep message boundaries, so tuples are split and merged arbitrarily.
"""

from __future__ import annotations

import collections
import math
import re
import socket
import struct
import time
from typing import Any

from grains.rig._base import DeviceProtocolError, RigConfigError, Wrench, require_extra

__all__ = [
    "FT300Serial",
    "FT300URCap",
    "FrameParser",
    "TupleParser",
    "crc16_modbus",
    "encode_frame",
    "START_STREAM",
    "STOP_STREAM",
]

BAUD = 19200
SLAVE_ID = 9
STREAM_REGISTER = 410
FRAME_LEN = 16
HEADER = b"\x20\x4e"
RATE_HZ = 100.0
#: Sensor silence after which the loop stops (8 frames at 100 Hz).
SILENCE_S = 0.080
URCAP_PORT = 63351
#: ~0.5 s worth of 0xFF at 100 frames/s, as the manual says.
STOP_STREAM = b"\xff" * 50


def crc16_modbus(data: bytes) -> int:
    """CRC-16/MODBUS (poly 0xA001 reflected, init 0xFFFF)."""
    crc = 0xFFFF
    for b in data:
        crc ^= b
        for _ in range(8):
            crc = (crc >> 1) ^ 0xA001 if crc & 1 else crc >> 1
    return crc


def _with_crc(body: bytes) -> bytes:
    return body + struct.pack("<H", crc16_modbus(body))


#: Modbus RTU function 16 to slave 9: register 410, one register, two bytes, value 0x0200.
START_STREAM = _with_crc(struct.pack(">BBHHBH", SLAVE_ID, 16, STREAM_REGISTER, 1, 2, 0x0200))


def encode_frame(fx: float, fy: float, fz: float, mx: float, my: float, mz: float) -> bytes:
    """One stream frame (as the sensor sends it) for forces in N and torques in N·m."""
    raw = [round(v * 100) for v in (fx, fy, fz)] + [round(v * 1000) for v in (mx, my, mz)]
    return _with_crc(HEADER + struct.pack("<6h", *raw))


class FrameParser:
    """Splits the byte stream into frames; ``feed(bytes)`` returns the wrenches completed
    (each as six floats). ``dropped_bytes`` counts bytes skipped to resynchronise,
    ``crc_errors`` the frames whose CRC failed, ``frames`` the good ones."""

    def __init__(self) -> None:
        self.buf = bytearray()
        self.frames = self.crc_errors = self.dropped_bytes = 0

    def reset(self) -> None:
        self.buf.clear()

    def feed(self, data: bytes) -> list[tuple[float, ...]]:
        self.buf += data
        out: list[tuple[float, ...]] = []
        buf = self.buf
        while True:
            i = buf.find(HEADER)
            if i < 0:
                keep = 1 if buf[-1:] == HEADER[:1] else 0
                self.dropped_bytes += len(buf) - keep
                del buf[: len(buf) - keep]
                break
            if i > 0:
                self.dropped_bytes += i
                del buf[:i]
            if len(buf) < FRAME_LEN:
                break
            frame = bytes(buf[:FRAME_LEN])
            (crc,) = struct.unpack_from("<H", frame, 14)
            if crc16_modbus(frame[:14]) != crc:
                self.crc_errors += 1
                self.dropped_bytes += 1
                del buf[:1]  # resynchronise on the next header
                continue
            v = struct.unpack_from("<6h", frame, 2)
            out.append((v[0] / 100, v[1] / 100, v[2] / 100, v[3] / 1000, v[4] / 1000, v[5] / 1000))
            self.frames += 1
            del buf[:FRAME_LEN]
        return out


class _Clock:
    """Timestamps samples that arrive in bursts: spaced at the nominal period, never later
    than their arrival, re-anchored on arrival after a real gap."""

    def __init__(self, rate_hz: float) -> None:
        self.dt = 1.0 / rate_hz
        self.t: float | None = None

    def reset(self) -> None:
        self.t = None

    def stamp(self, t_rx: float) -> float:
        if self.t is None or t_rx - (self.t + self.dt) > 3 * self.dt:
            self.t = t_rx
        else:
            self.t = max(min(t_rx, self.t + self.dt), self.t + 1e-6)
        return self.t


class _Streamed:
    """Common part of the stream readers: a queue of decoded samples."""

    sample_rate_hz = RATE_HZ
    silence_s = SILENCE_S

    def __init__(self) -> None:
        self._q: collections.deque[Wrench] = collections.deque()
        self._clock = _Clock(self.sample_rate_hz)

    def _push_all(self, values: list[tuple[float, ...]], t_rx: float) -> None:
        for v in values:
            self._q.append(Wrench(self._clock.stamp(t_rx), v[0], v[1], v[2], v[3], v[4], v[5]))

    def _fill(self, timeout_s: float) -> None:  # pragma: no cover (abstract)
        raise NotImplementedError

    def read(self, timeout_s: float) -> Wrench | None:
        """The next sample, waiting at most ``timeout_s``. The link is read at least once, so
        that a sample already received is returned even with a zero timeout."""
        deadline = time.monotonic() + max(0.0, timeout_s)
        while not self._q:
            self._fill(max(deadline - time.monotonic(), 0.0))
            if time.monotonic() >= deadline:
                break
        return self._q.popleft() if self._q else None

    def zero(self) -> bool:
        return True  # neither stream has a bias command: the loop zeroes in software


class FT300Serial(_Streamed):
    """The FT 300 on a serial port (USB converter, e.g. ``/dev/ttyUSB0``), in stream mode.

    ``port`` may also be an open pyserial-like object (``read``, ``write``, ``in_waiting``,
    ``timeout``, ``reset_input_buffer``, ``close``)."""

    def __init__(self, port: Any = "/dev/ttyUSB0", *, baudrate: int = BAUD) -> None:
        super().__init__()
        self.port = port
        self.baudrate = int(baudrate)
        self.parser = FrameParser()
        self._ser: Any = None

    def start(self) -> None:
        if self._ser is None:
            if isinstance(self.port, str):
                serial = require_extra("serial", "serial", "the Robotiq FT 300 serial stream")
                try:
                    self._ser = serial.Serial(
                        self.port, self.baudrate, bytesize=8, parity="N", stopbits=1, timeout=0.005
                    )
                except (serial.SerialException, OSError) as e:
                    raise DeviceProtocolError(f"cannot open the FT 300 on {self.port!r}: {e}") from None
            else:
                self._ser = self.port
        # A stream already running (a previous run not stopped) would hide the reply: stop it.
        self._ser.write(STOP_STREAM)
        time.sleep(0.02)
        self._ser.reset_input_buffer()
        self._ser.write(START_STREAM)
        self.parser.reset()
        self._clock.reset()

    def _fill(self, timeout_s: float) -> None:
        # The port's own timeout stays 5 ms (setting it reconfigures the tty): read() loops to
        # the caller's deadline.
        data = self._ser.read(max(1, int(getattr(self._ser, "in_waiting", 0) or 0)))
        if data:
            self._push_all(self.parser.feed(bytes(data)), time.monotonic())

    def flush(self) -> None:
        if self._ser is not None:
            self._ser.reset_input_buffer()
        self.parser.reset()
        self._q.clear()
        self._clock.reset()

    def stop(self) -> None:
        if self._ser is None:
            return
        try:
            self._ser.write(STOP_STREAM)
            flush = getattr(self._ser, "flush", None)
            if callable(flush):
                flush()
        finally:
            if isinstance(self.port, str):
                self._ser.close()
            self._ser = None

    def stats(self) -> dict[str, int]:
        p = self.parser
        return {"frames": p.frames, "crc_errors": p.crc_errors, "dropped_bytes": p.dropped_bytes}


_NUM = r"\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*"
_TUPLE = re.compile(r"\(" + ",".join([_NUM] * 6) + r"\)")


class TupleParser:
    """Splits the URCap's ASCII stream into ``(fx , fy , fz , mx , my , mz)`` tuples."""

    def __init__(self) -> None:
        self.buf = ""
        self.tuples = self.bad = 0

    def feed(self, data: bytes) -> list[tuple[float, ...]]:
        self.buf += data.decode("ascii", errors="replace")
        out = []
        while True:
            end = self.buf.find(")")
            if end < 0:
                if len(self.buf) > 4096:  # no tuple in sight: not the URCap stream
                    self.bad += 1
                    self.buf = self.buf[-256:]
                break
            start = self.buf.rfind("(", 0, end)
            chunk = self.buf[start : end + 1] if start >= 0 else ""
            self.buf = self.buf[end + 1 :]
            m = _TUPLE.fullmatch(chunk)
            if m is None:
                self.bad += 1
                continue
            vals = tuple(float(g) for g in m.groups())
            if not all(math.isfinite(v) for v in vals):
                self.bad += 1
                continue
            out.append(vals)
            self.tuples += 1
        return out


class FT300URCap(_Streamed):
    """The FT 300 through the Robotiq URCap on a UR controller: TCP ``host:63351``."""

    def __init__(self, host: str, port: int = URCAP_PORT, *, connect_timeout_s: float = 2.0) -> None:
        super().__init__()
        if not host:
            raise RigConfigError("the URCap stream needs the controller's host name or address")
        self.host, self.port = host, int(port)
        self.connect_timeout_s = connect_timeout_s
        self.parser = TupleParser()
        self._sock: socket.socket | None = None

    def start(self) -> None:
        if self._sock is None:
            try:
                self._sock = socket.create_connection((self.host, self.port), timeout=self.connect_timeout_s)
            except OSError as e:
                raise DeviceProtocolError(f"cannot reach the FT 300 URCap at {self.host}:{self.port}: {e}") from None
            self._sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self._clock.reset()

    def _fill(self, timeout_s: float) -> None:
        assert self._sock is not None
        self._sock.settimeout(max(1e-4, timeout_s))
        try:
            data = self._sock.recv(4096)
        except TimeoutError:
            return
        if not data:
            raise DeviceProtocolError(f"the FT 300 URCap at {self.host}:{self.port} closed the connection")
        self._push_all(self.parser.feed(data), time.monotonic())

    def flush(self) -> None:
        self._q.clear()
        self._clock.reset()
        if self._sock is None:
            return
        self._sock.setblocking(False)
        try:
            while self._sock.recv(65536):
                pass
        except (BlockingIOError, OSError):
            pass
        finally:
            self._sock.setblocking(True)
        self.parser.buf = ""

    def stop(self) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None

    def stats(self) -> dict[str, int]:
        return {"tuples": self.parser.tuples, "bad": self.parser.bad}
