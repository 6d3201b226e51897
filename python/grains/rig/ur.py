"""Universal Robots arms through ``ur-rtde`` (extra ``ur``: ``pip install 'grains[ur]'``;
its wheels exist for CPython 3.10–3.12 on Linux).

* :class:`URArm` — streams one ``servoL`` target a sample, ``servoStop`` on a stop, blocking
  ``moveL`` for the approach, descent and retract, ``getActualTCPPose`` for the pose. The RTDE
  watchdog (``setWatchdog`` once, ``kickWatchdog`` every period) stops the robot if this loop
  freezes. Every command's return is checked: ur-rtde returns False instead of raising when the
  robot is protective-stopped.
* :class:`URForceSource` — an e-Series arm's wrist F/T sensor through RTDE receive
  (``actual_TCP_force``, base frame; ``zeroFtSensor`` biases it). On a CB3 arm the same field
  is estimated from the joint currents and is far too noisy for GRAINS: use a wrist sensor.
* :func:`ur_rig` — both on one controller, sharing its two interfaces.

``upper_range_registers=True`` makes ur-rtde use RTDE registers 24–47 (fieldbus setups such as
EtherNet/IP or PROFINET reserve 0–23).
"""

from __future__ import annotations

import math
import time
from typing import Any

from grains.rig._base import DeviceProtocolError, Rig, RigConfigError, Wrench, require_extra

__all__ = ["URArm", "URForceSource", "ur_rig", "RECEIVE_VARIABLES"]

#: What the receive interface subscribes to (the rest of the recipe is not needed).
RECEIVE_VARIABLES = ["timestamp", "actual_TCP_pose", "actual_TCP_force"]


def _interfaces(host: str, frequency_hz: float, upper_range_registers: bool, control: bool = True) -> tuple[Any, Any]:
    rr = require_extra("rtde_receive", "ur", "a Universal Robots arm")
    receive = rr.RTDEReceiveInterface(host, frequency_hz, RECEIVE_VARIABLES, False, upper_range_registers)
    if not control:
        return None, receive
    rc = require_extra("rtde_control", "ur", "a Universal Robots arm")
    flags = rc.RTDEControlInterface.FLAG_UPLOAD_SCRIPT
    if upper_range_registers:
        flags |= rc.RTDEControlInterface.FLAG_UPPER_RANGE_REGISTERS
    ctl = rc.RTDEControlInterface(host, frequency_hz, flags)
    return ctl, receive


class URArm:
    """A UR arm holding the probe vertical: positions are the TCP's (x, y, z) in the base
    frame, m; the orientation is the one the TCP had when the arm was opened.

    ``control`` and ``receive`` are ur-rtde's ``RTDEControlInterface`` and
    ``RTDEReceiveInterface`` (made from ``host`` when not given)."""

    realtime = True

    def __init__(
        self,
        host: str | None = None,
        *,
        control: Any = None,
        receive: Any = None,
        frequency_hz: float = 500.0,
        speed_m_s: float = 0.02,
        acceleration_m_s2: float = 0.2,
        lookahead_time_s: float = 0.1,
        gain: float = 300.0,
        stop_deceleration_m_s2: float = 2.0,
        watchdog_hz: float = 10.0,
        upper_range_registers: bool = False,
    ) -> None:
        if control is None or receive is None:
            if not host:
                raise RigConfigError("a UR arm needs its controller's host name or address")
            control, receive = _interfaces(host, frequency_hz, upper_range_registers)
        self.control, self.receive = control, receive
        self.speed_m_s, self.acceleration_m_s2 = float(speed_m_s), float(acceleration_m_s2)
        self.lookahead_time_s, self.gain = float(lookahead_time_s), float(gain)
        self.stop_deceleration_m_s2 = float(stop_deceleration_m_s2)
        self.watchdog_hz = float(watchdog_hz)
        pose = list(self.receive.getActualTCPPose())
        if len(pose) != 6 or not all(math.isfinite(v) for v in pose):
            raise DeviceProtocolError(f"the arm reported a bad TCP pose {pose!r}")
        self.orientation = tuple(float(v) for v in pose[3:])
        self._servoing = False
        self._watchdog = False
        self.kicks = 0

    def _pose(self, xyz: tuple[float, float, float]) -> list[float]:
        return [float(xyz[0]), float(xyz[1]), float(xyz[2]), *self.orientation]

    def pose(self) -> tuple[float, float, float]:
        p = self.receive.getActualTCPPose()
        return (float(p[0]), float(p[1]), float(p[2]))

    def _kick(self) -> bool:
        if not self._watchdog:
            return True
        self.kicks += 1
        return bool(self.control.kickWatchdog())

    def move_to(self, xyz: tuple[float, float, float]) -> bool:
        if self._servoing and not self.control.servoStop(self.stop_deceleration_m_s2):
            return False
        self._servoing = False
        if not self._watchdog:
            return bool(self.control.moveL(self._pose(xyz), self.speed_m_s, self.acceleration_m_s2, False))
        # With the watchdog armed the move runs asynchronously and the watchdog is kicked while
        # it lasts (getAsyncOperationProgress: >= 0 running, < 0 done).
        if not self.control.moveL(self._pose(xyz), self.speed_m_s, self.acceleration_m_s2, True):
            return False
        period = 0.5 / self.watchdog_hz
        time.sleep(period)
        while self.control.getAsyncOperationProgress() >= 0:
            if not self._kick():
                return False
            time.sleep(period)
        return self._kick()

    def servo(self, xyz: tuple[float, float, float], dt_s: float) -> bool:
        if not self._watchdog:
            if not self.control.setWatchdog(self.watchdog_hz):
                return False
            self._watchdog = True
        if not self._kick():
            return False
        self._servoing = True
        return bool(self.control.servoL(self._pose(xyz), 0.0, 0.0, float(dt_s), self.lookahead_time_s, self.gain))

    def stop(self) -> bool:
        if self._servoing:
            ok = bool(self.control.servoStop(self.stop_deceleration_m_s2))
            if ok:
                self._servoing = False
            return ok
        self.control.stopL(self.stop_deceleration_m_s2)  # returns None: nothing to check
        return True

    def close(self) -> None:
        try:
            self.control.stopScript()
        finally:
            self.control.disconnect()
            self.receive.disconnect()


class URForceSource:
    """The wrist F/T sensor of an e-Series arm through RTDE receive: ``actual_TCP_force``
    (Fx, Fy, Fz in N, Tx, Ty, Tz in N·m, base frame) at the receive interface's frequency.
    ``zero`` calls ``zeroFtSensor`` on the control interface when there is one."""

    def __init__(
        self,
        host: str | None = None,
        *,
        receive: Any = None,
        control: Any = None,
        frequency_hz: float = 500.0,
        silence_s: float = 0.05,
        upper_range_registers: bool = False,
    ) -> None:
        if receive is None:
            if not host:
                raise RigConfigError("the UR wrist sensor needs its controller's host name or address")
            _, receive = _interfaces(host, frequency_hz, upper_range_registers, control=False)
        self.receive, self.control = receive, control
        self.sample_rate_hz = float(frequency_hz)
        self.silence_s = float(silence_s)
        self._last_ts: float | None = None
        self.samples = self.skipped = 0

    def start(self) -> None:
        self._last_ts = None

    def _check_link(self) -> None:
        if not self.receive.isConnected():
            raise DeviceProtocolError("the UR controller's RTDE connection dropped")

    def read(self, timeout_s: float) -> Wrench | None:
        deadline = time.monotonic() + max(0.0, timeout_s)
        poll = min(0.25 / self.sample_rate_hz, 0.001)
        while True:
            self._check_link()
            ts = float(self.receive.getTimestamp())
            if self._last_ts is None or ts > self._last_ts:
                if self._last_ts is not None:
                    self.skipped += max(0, round((ts - self._last_ts) * self.sample_rate_hz) - 1)
                f = self.receive.getActualTCPForce()
                if ts != float(self.receive.getTimestamp()):
                    continue  # a new package came in between: read again
                self._last_ts = ts
                self.samples += 1
                return Wrench(
                    time.monotonic(), float(f[0]), float(f[1]), float(f[2]), float(f[3]), float(f[4]), float(f[5])
                )
            if time.monotonic() >= deadline:
                return None
            time.sleep(poll)

    def zero(self) -> bool:
        if self.control is None:
            return True
        return bool(self.control.zeroFtSensor())

    def flush(self) -> None:
        self._check_link()
        self._last_ts = float(self.receive.getTimestamp())

    def stop(self) -> None:
        pass

    def stats(self) -> dict[str, int]:
        return {"samples": self.samples, "skipped": self.skipped}


def ur_rig(
    host: str,
    *,
    force_source: Any = None,
    frequency_hz: float = 500.0,
    surface_z_m: float = 0.0,
    clearance_m: float = 0.02,
    upper_range_registers: bool = False,
    **arm_kw: Any,
) -> Rig:
    """A UR arm at ``host`` and a force source (default: its own wrist sensor, e-Series only)."""
    control, receive = _interfaces(host, frequency_hz, upper_range_registers)
    arm = URArm(control=control, receive=receive, **arm_kw)
    src = force_source or URForceSource(receive=receive, control=control, frequency_hz=frequency_hz)
    return Rig(arm=arm, source=src, surface_z_m=surface_z_m, clearance_m=clearance_m, name=f"ur:{host}")
