"""ATI Net F/T and OnRobot HEX sensors over RDT (Raw Data Transfer): UDP port 49152,
standard library only.

Request (8 bytes): ``>HHI`` — header 0x1234, command (2 start real-time streaming, 0 stop,
0x42 set the software bias), sample count (0: stream until stopped). Reply (36 bytes):
``>III6i`` — RDT sequence, F/T sequence, status, Fx, Fy, Fz, Tx, Ty, Tz in counts. Counts per
unit: an ATI box reports them in its configuration (``netftapi2.xml``: ``cfgcpf``, ``cfgcpt``,
often 1 000 000 for N and N·m); an OnRobot HEX uses 10 000 counts/N and 100 000 counts/N·m.
Packets lost on the way are counted from the RDT sequence number.
"""

from __future__ import annotations

import collections
import socket
import struct
import time

from grains.rig._base import DeviceProtocolError, RigConfigError, Wrench

__all__ = ["RDTSource", "RDT_PORT", "request", "SCALES", "CMD_START", "CMD_STOP", "CMD_BIAS"]

RDT_PORT = 49152
HEADER = 0x1234
CMD_STOP, CMD_START, CMD_BIAS = 0x0000, 0x0002, 0x0042
REPLY = struct.Struct(">III6i")
#: (counts per N, counts per N·m) of the known boxes.
SCALES = {"onrobot": (10_000.0, 100_000.0), "ati": (1_000_000.0, 1_000_000.0)}


def request(command: int, count: int = 0) -> bytes:
    """An RDT request: ``struct.pack(">HHI", 0x1234, command, count)``."""
    return struct.pack(">HHI", HEADER, command, count)


class RDTSource:
    """An RDT force source (ATI Net F/T, OnRobot HEX via its compute box)."""

    silence_s = 0.05

    def __init__(
        self,
        host: str,
        port: int = RDT_PORT,
        *,
        kind: str = "ati",
        counts_per_force: float | None = None,
        counts_per_torque: float | None = None,
        sample_rate_hz: float = 1000.0,
        silence_s: float | None = None,
    ) -> None:
        if not host:
            raise RigConfigError("an RDT sensor needs its host name or address")
        if kind not in SCALES:
            raise RigConfigError(f"unknown RDT sensor kind {kind!r}; choose one of {', '.join(SCALES)}")
        cpf, cpt = SCALES[kind]
        self.counts_per_force = float(counts_per_force or cpf)
        self.counts_per_torque = float(counts_per_torque or cpt)
        if self.counts_per_force <= 0 or self.counts_per_torque <= 0:
            raise RigConfigError("counts per unit must be > 0")
        self.host, self.port, self.kind = host, int(port), kind
        self.sample_rate_hz = float(sample_rate_hz)
        if silence_s is not None:
            self.silence_s = float(silence_s)
        self._sock: socket.socket | None = None
        self._q: collections.deque[Wrench] = collections.deque()
        self.packets = self.lost = self.bad = 0
        self.status = 0
        self._seq: int | None = None

    def _send(self, command: int, count: int = 0) -> None:
        if self._sock is None:
            self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
            try:
                self._sock.connect((self.host, self.port))
            except OSError as e:
                raise DeviceProtocolError(f"cannot reach the RDT sensor at {self.host}:{self.port}: {e}") from None
        self._sock.send(request(command, count))

    def start(self) -> None:
        self._seq = None
        self._send(CMD_START, 0)

    def zero(self) -> bool:
        self._send(CMD_BIAS, 0)
        return True

    def _decode(self, data: bytes, t_rx: float) -> None:
        if len(data) != REPLY.size:
            self.bad += 1
            return
        rdt_seq, _ft_seq, status, *c = REPLY.unpack(data)
        if self._seq is not None:
            gap = (rdt_seq - self._seq - 1) & 0xFFFFFFFF
            if gap < 0x80000000:
                self.lost += gap
            else:  # a late or duplicate packet: drop it
                self.bad += 1
                return
        self._seq = rdt_seq
        self.status = status
        self.packets += 1
        f, m = self.counts_per_force, self.counts_per_torque
        self._q.append(Wrench(t_rx, c[0] / f, c[1] / f, c[2] / f, c[3] / m, c[4] / m, c[5] / m))

    def read(self, timeout_s: float) -> Wrench | None:
        if self._q:
            return self._q.popleft()
        assert self._sock is not None, "start() first"
        self._sock.settimeout(max(1e-4, timeout_s))
        try:
            data = self._sock.recv(64)
        except TimeoutError:
            return None
        except ConnectionRefusedError:
            raise DeviceProtocolError(
                f"the RDT sensor at {self.host}:{self.port} refused (nothing listening)"
            ) from None
        self._decode(data, time.monotonic())
        # Take what else is queued without waiting (a 7 kHz box sends in bursts).
        self._sock.setblocking(False)
        try:
            while len(self._q) < 64:
                self._decode(self._sock.recv(64), time.monotonic())
        except (BlockingIOError, InterruptedError):
            pass
        finally:
            self._sock.setblocking(True)
        return self._q.popleft() if self._q else None

    def flush(self) -> None:
        self._q.clear()
        if self._sock is None:
            return
        self._sock.setblocking(False)
        try:
            while True:
                data = self._sock.recv(64)
                if len(data) == REPLY.size:
                    self._seq = REPLY.unpack(data)[0]
        except (BlockingIOError, InterruptedError, OSError):
            pass
        finally:
            self._sock.setblocking(True)

    def stop(self) -> None:
        if self._sock is None:
            return
        try:
            self._sock.send(request(CMD_STOP, 0))
        except OSError:
            pass
        finally:
            self._sock.close()
            self._sock = None

    def stats(self) -> dict[str, int]:
        return {"packets": self.packets, "lost": self.lost, "bad": self.bad, "status": self.status}
