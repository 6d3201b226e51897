"""Fake devices that speak the real protocols, on 127.0.0.1 only or a pseudo-terminal: for
the tests, for dry runs of a rig file, and for measuring the loop without hardware.

* :class:`FakeFT300` — a Robotiq FT 300 on a pseudo-terminal (``os.openpty``): waits for the
  Modbus start command, streams 16-byte frames at 100 Hz, stops on 0xFF bytes.
* :class:`FakeURCap` — the URCap's ASCII tuple stream on a TCP port of 127.0.0.1.
* :class:`FakeRDT` — an ATI/OnRobot RDT server on a UDP port of 127.0.0.1.
* :class:`FakeRTDE` — a UR controller's RTDE server (port 30004 of 127.0.0.1) serving
  ``timestamp``, ``actual_TCP_force`` and ``actual_TCP_pose``.
* :class:`FakeArm`, :class:`ReplaySource` — in-process stand-ins of the two protocols.

Each device thread serves ``signal(k) -> (fx, fy, fz, mx, my, mz)`` for its k-th sample.
"""

from __future__ import annotations

import os
import socket
import struct
import threading
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from grains.rig._base import Wrench
from grains.rig.ft300 import START_STREAM, encode_frame

__all__ = ["FakeArm", "FakeFT300", "FakeRDT", "FakeRTDE", "FakeURCap", "ReplaySource", "LOOPBACK"]

LOOPBACK = "127.0.0.1"
Signal = Callable[[int], Sequence[float]]


def _default_signal(k: int) -> tuple[float, ...]:
    return (1.0 + 0.01 * (k % 100), -0.5, 2.0, 0.01, -0.02, 0.003)


class _Thread:
    def __init__(self) -> None:
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def _start(self, target: Callable[[], None]) -> None:
        self._thread = threading.Thread(target=target, daemon=True, name=type(self).__name__)
        self._thread.start()

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)

    def __enter__(self) -> Any:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _pace(t0: float, k: int, rate_hz: float, stop: threading.Event) -> bool:
    """Sleeps until sample k's time; False when stopping."""
    delay = t0 + k / rate_hz - time.perf_counter()
    if delay > 0:
        return not stop.wait(delay)
    return not stop.is_set()


class FakeFT300(_Thread):
    """A Robotiq FT 300 on a pseudo-terminal: open ``device`` (the pty's name) as its port.

    It waits for the exact Modbus start command, then streams frames at ``rate_hz``; 0xFF
    bytes stop it (``stopped`` is set). ``received`` keeps every byte it was sent.
    ``corrupt`` (set of frame numbers) flips a byte of those frames; ``split`` sends those
    frames in two writes 30 ms apart; ``silence_after`` stops sending after that many frames
    (the sensor going silent)."""

    def __init__(
        self,
        signal: Signal = _default_signal,
        *,
        rate_hz: float = 100.0,
        corrupt: Sequence[int] = (),
        split: Sequence[int] = (),
        silence_after: int | None = None,
    ) -> None:
        super().__init__()
        import tty

        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        self.device = os.ttyname(self.slave)
        self.signal, self.rate_hz = signal, rate_hz
        self.corrupt, self.split = set(corrupt), set(split)
        self.silence_after = silence_after
        self.received = bytearray()
        self.started = threading.Event()
        self.stopped = threading.Event()
        self.sent_frames = 0
        self._start(self._run)

    def _read_some(self, timeout_s: float) -> bytes:
        import select

        r, _, _ = select.select([self.master], [], [], timeout_s)
        if not r:
            return b""
        try:
            return os.read(self.master, 4096)
        except OSError:
            return b""

    def _run(self) -> None:
        while not self._stop.is_set() and START_STREAM not in self.received:
            self.received += self._read_some(0.01)
        if self._stop.is_set():
            return
        self.started.set()
        t0, k = time.perf_counter(), 0
        n_stop_seen = len(self.received)
        while _pace(t0, k, self.rate_hz, self._stop):
            more = self._read_some(0)
            if more:
                self.received += more
                if b"\xff" * 8 in self.received[n_stop_seen:]:
                    self.stopped.set()
                    break
            if self.silence_after is not None and k >= self.silence_after:
                k += 1
                continue
            frame = bytearray(encode_frame(*self.signal(k)))
            if k in self.corrupt:
                frame[7] ^= 0x5A
            try:
                if k in self.split:
                    os.write(self.master, bytes(frame[:5]))
                    time.sleep(0.03)
                    os.write(self.master, bytes(frame[5:]))
                else:
                    os.write(self.master, bytes(frame))
            except OSError:
                break
            self.sent_frames += 1
            k += 1
        # Drain what the host still sends (the rest of the stop sequence).
        end = time.perf_counter() + 0.1
        while time.perf_counter() < end and not self._stop.is_set():
            self.received += self._read_some(0.01)

    def close(self) -> None:
        super().close()
        for fd in (self.master, self.slave):
            try:
                os.close(fd)
            except OSError:
                pass


class FakeURCap(_Thread):
    """The Robotiq URCap's stream on a TCP port of 127.0.0.1 (``port`` 0: an ephemeral one):
    ASCII ``(fx , fy , fz , mx , my , mz)`` tuples at ``rate_hz``, sent in chunks that split
    and merge them (a tuple cut in two, then two in one write)."""

    def __init__(self, signal: Signal = _default_signal, *, rate_hz: float = 100.0, port: int = 0) -> None:
        super().__init__()
        self.signal, self.rate_hz = signal, rate_hz
        self.server = socket.create_server((LOOPBACK, port))
        self.port = self.server.getsockname()[1]
        self.sent = 0
        self._start(self._run)

    @staticmethod
    def text(v: Sequence[float]) -> bytes:
        return ("(" + " , ".join(f"{x:.2f}" for x in v) + ")").encode()

    def _run(self) -> None:
        self.server.settimeout(0.05)
        while not self._stop.is_set():
            try:
                conn, _ = self.server.accept()
            except TimeoutError:
                continue
            break
        else:
            return
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        t0, k, carry = time.perf_counter(), 0, b""
        with conn:
            while _pace(t0, k, self.rate_hz, self._stop):
                msg = carry + self.text(self.signal(k))
                carry = b""
                phase = k % 3
                if phase == 0:  # split: send the head now, the tail with the next one
                    cut = len(msg) // 2
                    msg, carry = msg[:cut], msg[cut:]
                elif phase == 1:  # merged: this tuple and the next in one write
                    k += 1
                    msg += self.text(self.signal(k))
                try:
                    conn.sendall(msg)
                except OSError:
                    return
                self.sent = k + 1
                k += 1

    def close(self) -> None:
        super().close()
        self.server.close()


class FakeRDT(_Thread):
    """An RDT server (ATI Net F/T, OnRobot HEX) on a UDP port of 127.0.0.1 (ephemeral by
    default). Command 2 starts the stream at ``rate_hz``, 0 stops it, 0x42 biases (the values
    then read relative to the sample at the bias). ``commands`` keeps every request received;
    ``drop`` (set of sequence numbers) are never sent."""

    def __init__(
        self,
        signal: Signal = _default_signal,
        *,
        counts_per_force: float = 1_000_000.0,
        counts_per_torque: float = 1_000_000.0,
        rate_hz: float = 1000.0,
        drop: Sequence[int] = (),
    ) -> None:
        super().__init__()
        self.signal, self.rate_hz = signal, rate_hz
        self.cpf, self.cpt = counts_per_force, counts_per_torque
        self.drop = set(drop)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((LOOPBACK, 0))
        self.port = self.sock.getsockname()[1]
        self.commands: list[bytes] = []
        self.bias = np.zeros(6)
        self.sent = 0
        self._start(self._run)

    def counts(self, k: int) -> list[int]:
        v = np.asarray(self.signal(k), dtype=np.float64) - self.bias
        scale = np.array([self.cpf] * 3 + [self.cpt] * 3)
        return [int(round(x)) for x in v * scale]

    def _run(self) -> None:
        self.sock.settimeout(0.002)
        peer, streaming, t0, k, seq = None, False, 0.0, 0, 0
        while not self._stop.is_set():
            try:
                data, addr = self.sock.recvfrom(64)
                self.commands.append(data)
                if len(data) == 8:
                    hdr, cmd, _count = struct.unpack(">HHI", data)
                    if hdr == 0x1234 and cmd == 2:
                        peer, streaming, t0, k = addr, True, time.perf_counter(), 0
                    elif hdr == 0x1234 and cmd == 0:
                        streaming = False
                    elif hdr == 0x1234 and cmd == 0x42:
                        self.bias = self.bias + np.asarray(self.signal(k), dtype=np.float64) - self.bias
            except TimeoutError:
                pass
            while streaming and peer is not None and time.perf_counter() >= t0 + k / self.rate_hz:
                seq += 1
                if seq not in self.drop:
                    pkt = struct.pack(">III6i", seq, seq, 0, *self.counts(k))
                    try:
                        self.sock.sendto(pkt, peer)
                    except OSError:
                        streaming = False
                    self.sent += 1
                k += 1

    def close(self) -> None:
        super().close()
        self.sock.close()


# -- RTDE ------------------------------------------------------------------------------------

_V_REQUEST_PROTOCOL_VERSION = 86
_V_GET_URCONTROL_VERSION = 118
_V_TEXT_MESSAGE = 77
_V_DATA_PACKAGE = 85
_V_SETUP_OUTPUTS = 79
_V_SETUP_INPUTS = 73
_V_START = 83
_V_PAUSE = 80
_RTDE_TYPES = {
    "timestamp": ("DOUBLE", ">d"),
    "actual_TCP_force": ("VECTOR6D", ">6d"),
    "actual_TCP_pose": ("VECTOR6D", ">6d"),
    "target_TCP_pose": ("VECTOR6D", ">6d"),
    "actual_q": ("VECTOR6D", ">6d"),
    "robot_mode": ("INT32", ">i"),
    "safety_mode": ("INT32", ">i"),
    "runtime_state": ("UINT32", ">I"),
    "robot_status_bits": ("UINT32", ">I"),
    "safety_status_bits": ("UINT32", ">I"),
}


def rtde_force(k: int) -> tuple[float, ...]:
    """The fake controller's default wrench for package k (exact in binary floating point)."""
    return (0.5 * k, -1.25, 2.0 + 0.125 * (k % 8), 0.0625, -0.5, 0.25 * (k % 4))


def rtde_pose(k: int) -> tuple[float, ...]:
    """The fake controller's default TCP pose for package k."""
    return (0.375 + 0.0009765625 * k, -0.125, 0.25, 0.0, 3.0, 0.0)


class _RTDEServer:
    """The server side, run in its own process: ``ur-rtde``'s constructors hold the GIL while
    they wait for the handshake, so a server thread in the client's process would deadlock."""

    def __init__(self, force: Signal, pose: Signal, version: tuple[int, ...], drop_after: int | None) -> None:
        self.force, self.pose, self.version, self.drop_after = force, pose, version, drop_after
        self.frequency: float | None = None
        self.variables: list[str] = []

    @staticmethod
    def _recv_exact(conn: socket.socket, n: int) -> bytes:
        buf = b""
        while len(buf) < n:
            chunk = conn.recv(n - len(buf))
            if not chunk:
                raise ConnectionError("peer closed")
            buf += chunk
        return buf

    @staticmethod
    def _send(conn: socket.socket, kind: int, payload: bytes = b"") -> None:
        conn.sendall(struct.pack(">HB", 3 + len(payload), kind) + payload)

    def _package(self, k: int) -> bytes:
        out = b"\x01"
        for name in self.variables:
            _, fmt = _RTDE_TYPES[name]
            if name == "timestamp":
                out += struct.pack(fmt, k / (self.frequency or 500.0))
            elif name == "actual_TCP_force":
                out += struct.pack(fmt, *self.force(k))
            elif name in ("actual_TCP_pose", "target_TCP_pose"):
                out += struct.pack(fmt, *self.pose(k))
            elif fmt == ">6d":
                out += struct.pack(fmt, *([0.0] * 6))
            elif name == "robot_mode":
                out += struct.pack(fmt, 7)  # RUNNING
            elif name == "safety_mode":
                out += struct.pack(fmt, 1)  # NORMAL
            else:
                out += struct.pack(fmt, 0)
        return out

    def serve(self, conn: socket.socket, stop: Any, sent: Any, log: Any) -> None:
        streaming, t0, k = False, 0.0, 0
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        while not stop.is_set():
            timeout = 0.01
            if streaming:
                timeout = max(0.0, t0 + k / (self.frequency or 500.0) - time.perf_counter())
            conn.settimeout(timeout if timeout > 0 else 1e-6)
            try:
                head = conn.recv(3, socket.MSG_PEEK)
                if len(head) == 0:
                    return
                if len(head) == 3:
                    conn.settimeout(1.0)
                    size, kind = struct.unpack(">HB", self._recv_exact(conn, 3))
                    body = self._recv_exact(conn, size - 3)
                    log.put(("message", kind))
                    if kind == _V_REQUEST_PROTOCOL_VERSION:
                        self._send(conn, kind, b"\x01")
                    elif kind == _V_GET_URCONTROL_VERSION:
                        self._send(conn, kind, struct.pack(">IIII", *self.version))
                    elif kind == _V_SETUP_OUTPUTS:
                        (self.frequency,) = struct.unpack(">d", body[:8])
                        names = [n for n in body[8:].decode().split(",") if n]
                        types = [_RTDE_TYPES[n][0] if n in _RTDE_TYPES else "NOT_FOUND" for n in names]
                        self.variables = [n for n in names if n in _RTDE_TYPES]
                        log.put(("outputs", (self.frequency, names)))
                        self._send(conn, kind, b"\x01" + ",".join(types).encode())
                    elif kind == _V_SETUP_INPUTS:
                        names = [n for n in body.decode().split(",") if n]
                        self._send(conn, kind, b"\x02" + ",".join("IN_USE" for _ in names).encode())
                    elif kind == _V_START:
                        self._send(conn, kind, b"\x01")
                        streaming, t0, k = True, time.perf_counter(), 0
                    elif kind == _V_PAUSE:
                        self._send(conn, kind, b"\x01")
                        streaming = False
                    continue
            except (TimeoutError, BlockingIOError):
                pass
            except (ConnectionError, OSError):
                return
            if streaming and time.perf_counter() >= t0 + k / (self.frequency or 500.0):
                if self.drop_after is not None and k >= self.drop_after:
                    return
                try:
                    self._send(conn, _V_DATA_PACKAGE, self._package(k))
                except OSError:
                    return
                k += 1
                sent.value = k


def _rtde_main(port: int, args: tuple[Any, ...], ready: Any, stop: Any, sent: Any, log: Any) -> None:
    server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        server.bind((LOOPBACK, port))
    except OSError as e:
        log.put(("error", str(e)))
        ready.set()
        return
    server.listen(4)
    server.settimeout(0.05)
    ready.set()
    with server:
        while not stop.is_set():
            try:
                conn, _ = server.accept()
            except TimeoutError:
                continue
            with conn:
                _RTDEServer(*args).serve(conn, stop, sent, log)
                # Closing after a drop: the client sees the connection go.
                if args[3] is not None:
                    return


def port_free(port: int, host: str = LOOPBACK) -> bool:
    """Whether a TCP port of 127.0.0.1 can be bound now."""
    s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        s.bind((host, port))
        return True
    except OSError:
        return False
    finally:
        s.close()


class FakeRTDE:
    """A UR controller's RTDE server on 127.0.0.1 (``port`` 30004, which the ``ur-rtde``
    receive interface hard-codes), in a child process: protocol version 2, controller version
    ``version``, an output recipe of ``timestamp``, ``actual_TCP_force``, ``actual_TCP_pose``
    (and a few status fields), data packages at the recipe's frequency, every value exact.
    ``drop_after`` closes the connection after that many packages. ``force(k)`` and
    ``pose(k)`` (module-level functions: they go to the child) give the k-th package's values;
    the timestamp is k / f. Raises OSError when the port is taken."""

    def __init__(
        self,
        force: Signal = rtde_force,
        pose: Signal = rtde_pose,
        *,
        port: int = 30004,
        version: tuple[int, int, int, int] = (5, 11, 0, 0),
        drop_after: int | None = None,
    ) -> None:
        import multiprocessing as mp

        ctx = mp.get_context("spawn")
        self.port = port
        self._ready, self._stop = ctx.Event(), ctx.Event()
        self._sent = ctx.Value("l", 0)
        self._log: Any = ctx.Queue()
        self._proc = ctx.Process(
            target=_rtde_main,
            args=(port, (force, pose, version, drop_after), self._ready, self._stop, self._sent, self._log),
            daemon=True,
        )
        self._proc.start()
        self._ready.wait(10.0)
        self.messages: list[int] = []
        self.frequency: float | None = None
        self.variables: list[str] = []
        self._drain()
        if not self._proc.is_alive() and self.error:
            raise OSError(self.error)

    error: str | None = None

    def _drain(self) -> None:
        import queue

        while True:
            try:
                kind, value = self._log.get_nowait()
            except queue.Empty:
                return
            if kind == "message":
                self.messages.append(value)
            elif kind == "outputs":
                self.frequency, self.variables = value
            elif kind == "error":
                self.error = value

    @property
    def sent(self) -> int:
        return int(self._sent.value)

    def info(self) -> dict[str, Any]:
        """What the client asked for so far."""
        self._drain()
        return {"messages": self.messages, "frequency": self.frequency, "variables": self.variables}

    def close(self) -> None:
        self._stop.set()
        self._proc.join(timeout=3.0)
        if self._proc.is_alive():
            self._proc.kill()
        self._drain()

    def __enter__(self) -> FakeRTDE:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# -- in-process stand-ins ---------------------------------------------------------------------


class FakeArm:
    """An arm that accepts everything (or refuses from ``fail_at``: the n-th servo returns
    False), recording each command; ``stop_failures`` stops return False first."""

    def __init__(self, *, realtime: bool = True, fail_at: int | None = None, stop_failures: int = 0) -> None:
        self.realtime = realtime
        self.fail_at = fail_at
        self.stop_failures = stop_failures
        self.calls: list[tuple[str, Any]] = []
        self.servos = 0
        self.stops = 0
        self.xyz = (0.0, 0.0, 0.1)

    def pose(self) -> tuple[float, float, float]:
        return self.xyz

    def move_to(self, xyz: tuple[float, float, float]) -> bool:
        self.calls.append(("move_to", tuple(xyz)))
        self.xyz = tuple(xyz)  # type: ignore[assignment]
        return True

    def servo(self, xyz: tuple[float, float, float], dt_s: float) -> bool:
        self.calls.append(("servo", tuple(xyz)))
        if self.fail_at is not None and self.servos >= self.fail_at:
            return False
        self.servos += 1
        self.xyz = tuple(xyz)  # type: ignore[assignment]
        return True

    def stop(self) -> bool:
        self.calls.append(("stop", None))
        self.stops += 1
        return self.stops > self.stop_failures

    def close(self) -> None:
        self.calls.append(("close", None))


class ReplaySource:
    """A force source replaying arrays at ``rate_hz``: ``rest`` (the probe at rest above the
    surface) until the loop's second flush (after the descent), then ``force`` (N, 2) sample by
    sample. With ``realtime`` it waits for each sample's time like a sensor; ``stall_at``
    (stream index) makes it fall silent there."""

    silence_s = 0.08

    def __init__(
        self,
        force: Any,
        *,
        rate_hz: float = 62.5,
        rest: tuple[float, float] = (0.0, 0.0),
        realtime: bool = False,
        stall_at: int | None = None,
    ) -> None:
        self.force = np.asarray(force, dtype=np.float64)
        self.sample_rate_hz = float(rate_hz)
        self.rest = rest
        self.realtime, self.stall_at = realtime, stall_at
        self.clock_k = 0
        self.i = 0
        self.flushes = 0
        self.streaming = False
        self.t0 = 0.0

    def start(self) -> None:
        self.t0 = time.perf_counter()

    def zero(self) -> bool:
        return True

    def flush(self) -> None:
        self.flushes += 1
        if self.flushes >= 2:
            self.streaming, self.i = True, 0
        self.t0 = time.perf_counter() - self.clock_k / self.sample_rate_hz

    def read(self, timeout_s: float) -> Wrench | None:
        if self.streaming and (self.i >= len(self.force) or (self.stall_at is not None and self.i >= self.stall_at)):
            time.sleep(max(0.0, timeout_s))
            return None
        t = self.clock_k / self.sample_rate_hz
        if self.realtime:
            due = self.t0 + t - time.perf_counter()
            if due > timeout_s:
                time.sleep(max(0.0, timeout_s))
                return None
            if due > 0:
                time.sleep(due)
        if self.streaming:
            fx, fy = self.force[self.i]
            self.i += 1
        else:
            fx, fy = self.rest
        self.clock_k += 1
        return Wrench(t, float(fx), float(fy))

    def stop(self) -> None:
        pass


# -- measuring the adapters and the loop against the fakes ------------------------------------


def _rate(src: Any, seconds: float) -> dict[str, float]:
    src.start()
    n, t0 = 0, time.monotonic()
    first = None
    try:
        while time.monotonic() - t0 < seconds:
            w = src.read(0.2)
            if w is not None:
                n += 1
                first = first or time.monotonic()
    finally:
        src.stop()
    return {"samples": n, "per_s": n / seconds}


def measure(seconds: float = 3.0) -> dict[str, Any]:
    """The figures of the README's *On a real arm*: rates the adapters reach against the fakes
    and the loop's jitter with a fake FT 300 (resampled to 62.5 Hz) and a dry-run arm."""
    from grains.calibration import Calibration
    from grains.rig import Rig, probe
    from grains.rig.ft300 import FT300Serial, FT300URCap
    from grains.rig.rdt import RDTSource

    out: dict[str, Any] = {"seconds": seconds}
    with FakeFT300() as dev:
        out["ft300_serial_pty"] = _rate(FT300Serial(dev.device), seconds)
    with FakeURCap() as dev:
        out["ft300_urcap_tcp"] = _rate(FT300URCap(LOOPBACK, dev.port), seconds)
    for hz in (1000.0, 7000.0):
        with FakeRDT(rate_hz=hz) as dev:
            src = RDTSource(LOOPBACK, dev.port, sample_rate_hz=hz)
            r = _rate(src, seconds)
            r["lost"] = src.lost
            out[f"rdt_udp_{int(hz)}hz"] = r
    if port_free(30004):
        try:
            import rtde_receive

            from grains.rig.ur import RECEIVE_VARIABLES, URForceSource

            for hz in (62.5, 500.0):
                with FakeRTDE():
                    rr = rtde_receive.RTDEReceiveInterface(LOOPBACK, hz, RECEIVE_VARIABLES)
                    try:
                        out[f"rtde_receive_{hz:g}hz"] = _rate(URForceSource(receive=rr, frequency_hz=hz), seconds)
                    finally:
                        rr.disconnect()
        except ImportError:
            out["rtde_receive"] = "ur-rtde not installed"
    cal = Calibration.for_material("sand")
    n = int(seconds * cal.sample_rate_hz)
    path = np.column_stack([np.linspace(0.4, 0.5, n), np.full(n, -0.1)])
    for name, make in (
        ("loop_ft300_100hz_to_62_5hz", lambda: FakeFT300()),
        ("loop_rdt_1000hz_to_62_5hz", lambda: FakeRDT(rate_hz=1000.0)),
    ):
        with make() as dev:
            loop_src: Any = (
                FT300Serial(dev.device)
                if isinstance(dev, FakeFT300)
                else RDTSource(LOOPBACK, dev.port, sample_rate_hz=1000.0)
            )
            log = probe(
                Rig(arm=FakeArm(), source=loop_src), cal, None, None, 0.04, path_xy=path, zero_s=0.5, progress=False
            )
        loop = log.meta["loop"]
        out[name] = {
            "ticks": len(log),
            "detector": log.meta["detector"],
            "tick_jitter_ms": loop["jitter"],
            "work_ms": loop["work"],
            "missed_periods": loop["missed_periods"],
            "source": loop.get("source"),
        }
    return out


if __name__ == "__main__":  # python -m grains.rig.fakes [SECONDS]
    import json
    import sys

    print(json.dumps(measure(float(sys.argv[1]) if len(sys.argv) > 1 else 3.0), indent=2))
