"""Rig descriptions: the ``--rig``/``--ft``/``--source`` strings and rig TOML files.

Strings::

    sim:MATERIAL                 the test bed (default sim:sand)
    ur:HOST                      a Universal Robots arm (its wrist sensor unless --ft is given)
    fake                         a dry-run arm that accepts every command (with a real --ft)
    ft300:/dev/ttyUSB0           a Robotiq FT 300 on a serial port (USB converter)
    urcap:HOST[:PORT]            the FT 300 through the Robotiq URCap (port 63351)
    ati:HOST[:PORT]              an ATI Net F/T (RDT over UDP, port 49152)
    onrobot:HOST[:PORT]          an OnRobot HEX (RDT over UDP, port 49152)
    ur:HOST (as a sensor)        the wrist sensor of an e-Series UR arm

A rig file (TOML) has the tables ``[arm]`` (``kind``, ``host``, ``frequency_hz``,
``upper_range_registers``, ``speed_m_s``, ...), ``[sensor]`` (``kind``, ``port`` or ``host``,
``counts_per_force``, ``counts_per_torque``, ``sample_rate_hz``, ``silence_ms``) and
``[probe]`` (``surface_z_m``, ``clearance_m``, ``depth_m``, ``start_xy_m``, ``end_xy_m``,
``zero_s``, ``max_missed_periods``), and ``[log]`` (``topic``). A rig file is untrusted:
:func:`load_rig_file` checks every key and value (``_ARM_VALUES`` and its siblings) before
anything is opened.
"""

from __future__ import annotations

import math
import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from grains._errors import NOT_A_NUMBER, InvalidInputError
from grains.rig._base import RigConfigError, missed_periods_bound

__all__ = ["RigSpec", "parse_rig", "open_rig", "open_source", "parse_endpoint", "ARM_KINDS", "SENSOR_KINDS"]

ARM_KINDS = ("sim", "ur", "fake")
SENSOR_KINDS = ("ft300", "urcap", "ati", "onrobot", "ur")


@dataclass
class RigSpec:
    """What to open: the arm (``arm`` table), the sensor (``sensor``), the probe settings."""

    arm: dict[str, Any] = field(default_factory=lambda: {"kind": "sim", "material": "sand"})
    sensor: dict[str, Any] | None = None
    probe: dict[str, Any] = field(default_factory=dict)
    log: dict[str, Any] = field(default_factory=dict)

    @property
    def is_sim(self) -> bool:
        return self.arm.get("kind") == "sim"


def parse_endpoint(text: str, what: str) -> tuple[str, str]:
    kind, sep, target = text.partition(":")
    if not sep and text not in ("ur", "sim", "fake"):
        raise RigConfigError(f"{what} is KIND:TARGET (e.g. ur:192.168.1.10, ft300:/dev/ttyUSB0), got {text!r}")
    return kind.strip().lower(), target.strip()


def _host_port(target: str, default_port: int | None, what: str) -> dict[str, Any]:
    if not target:
        raise RigConfigError(f"{what} needs a host (e.g. 192.168.1.10)")
    host, sep, port = target.rpartition(":")
    if sep and port.isdigit() and host:
        if not 1 <= int(port) <= 65535:
            raise RigConfigError(f"{what}: port must be 1 to 65535, got {port}")
        return {"host": host, "port": int(port)}
    return {"host": target, **({"port": default_port} if default_port else {})}


def _sensor_from_text(text: str) -> dict[str, Any]:
    kind, target = parse_endpoint(text, "--ft")
    if kind not in SENSOR_KINDS:
        raise RigConfigError(f"unknown sensor {kind!r}; choose one of {', '.join(SENSOR_KINDS)}")
    if kind == "ft300":
        if not target:
            raise RigConfigError("ft300 needs a serial port, e.g. ft300:/dev/ttyUSB0")
        return {"kind": kind, "port": target}
    if kind == "ur" and not target:
        return {"kind": "ur"}
    return {"kind": kind, **_host_port(target, None, kind)}


def _check_keys(table: dict[str, Any], allowed: set[str], where: str) -> None:
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise RigConfigError(f"{where}: unknown key(s) {', '.join(unknown)}; allowed: {', '.join(sorted(allowed))}")


# -- the values a rig file may hold -----------------------------------------------------------
# A rig file is untrusted: every value is checked when the file is read, so that a wrong type
# or an impossible number is a RigConfigError naming the key, never an exception from deep in
# the run (or a NaN sent to an arm). Each checker returns the value or raises with the reason.


def _brief(v: Any) -> str:
    """``repr(v)``, cut short (a hostile file's value can be a 10 000-digit integer)."""
    r = repr(v)
    return r if len(r) <= 60 else r[:56] + " ..."


def _number(lo: float | None = None, hi: float | None = None, *, above: bool = False) -> Any:
    """A finite real number (not a bool) in [lo, hi], or > lo with ``above``."""
    if lo is None:
        want = "a finite number"
    elif hi is None:
        want = f"a finite number {'>' if above else '>='} {lo:g}"
    else:
        want = f"a number from {lo:g} to {hi:g}"

    def check(v: Any) -> float:
        ok = isinstance(v, int | float) and not isinstance(v, bool)
        try:
            x = float(v) if ok else math.nan
        except OverflowError:  # an integer beyond any float
            x = math.nan
        if not math.isfinite(x) or (lo is not None and (x <= lo if above else x < lo)) or (hi is not None and x > hi):
            raise RigConfigError(f"must be {want}, got {_brief(v)}")
        return x

    return check


def _whole(lo: int, hi: int | None = None) -> Any:
    """A whole number (not a bool) in [lo, hi] (no upper bound without ``hi``)."""
    want = f"a whole number from {lo} to {hi}" if hi is not None else f"a whole number >= {lo}"

    def check(v: Any) -> int:
        if isinstance(v, bool) or not isinstance(v, int) or v < lo or (hi is not None and v > hi):
            raise RigConfigError(f"must be {want}, got {_brief(v)}")
        return v

    return check


def _text(v: Any) -> str:
    if not isinstance(v, str) or not v.strip():
        raise RigConfigError(f"must be a non-empty string, got {_brief(v)}")
    return v


def _flag(v: Any) -> bool:
    if not isinstance(v, bool):
        raise RigConfigError(f"must be true or false, got {_brief(v)}")
    return v


def _xy_pair(v: Any) -> list[float]:
    finite = _number()
    if not isinstance(v, list) or len(v) != 2:
        raise RigConfigError(f"must be [x, y] in metres, got {_brief(v)}")
    try:
        return [finite(c) for c in v]
    except RigConfigError:
        raise RigConfigError(f"must be [x, y] in metres, two finite numbers, got {_brief(v)}") from None


def _silence_s(silence_ms: Any) -> float:
    """``silence_ms`` (a rig file's or ``--silence-ms``) in seconds: a finite time > 0, else a
    :class:`RigConfigError` (NaN or inf would never call a dead sensor silent)."""
    try:
        ms = float(silence_ms)
    except NOT_A_NUMBER:
        ms = math.nan
    if isinstance(silence_ms, bool) or not (math.isfinite(ms) and ms > 0):
        raise RigConfigError(f"silence_ms must be a finite time > 0 ms, got {_brief(silence_ms)}")
    return ms / 1000


def _missed_periods(value: Any) -> int:
    """``max_missed_periods`` (a rig file's or ``--max-missed-periods``): the loop's own check
    (:func:`missed_periods_bound`), as a :class:`RigConfigError`."""
    try:
        return missed_periods_bound(value)
    except InvalidInputError as e:
        raise RigConfigError(str(e)) from None


def _silence_value(v: Any) -> Any:
    _silence_s(v)
    return v


_POSITIVE = _number(0.0, above=True)
_ARM_VALUES: dict[str, Any] = {
    "kind": _text,
    "host": _text,
    "frequency_hz": _POSITIVE,
    "upper_range_registers": _flag,
    "speed_m_s": _POSITIVE,
    "acceleration_m_s2": _POSITIVE,
    # ur-rtde's servoL takes a lookahead time of 0.03-0.2 s and a gain of 100-2000.
    "lookahead_time_s": _number(0.03, 0.2),
    "gain": _number(100.0, 2000.0),
    "stop_deceleration_m_s2": _POSITIVE,
    "watchdog_hz": _POSITIVE,
    "material": _text,
    "seed": _whole(0),
}
_SENSOR_VALUES: dict[str, Any] = {
    "kind": _text,
    "host": _text,
    "port": _whole(1, 65535),  # a serial device's path for the FT 300: see _check_values
    "counts_per_force": _POSITIVE,
    "counts_per_torque": _POSITIVE,
    "sample_rate_hz": _POSITIVE,
    "silence_ms": _silence_value,
}
_PROBE_VALUES: dict[str, Any] = {
    "surface_z_m": _number(),
    "clearance_m": _POSITIVE,
    "depth_m": _POSITIVE,
    "start_xy_m": _xy_pair,
    "end_xy_m": _xy_pair,
    "zero_s": _number(0.0),
    "max_missed_periods": _missed_periods,
}
_LOG_VALUES: dict[str, Any] = {"topic": _text}


def _check_values(table: dict[str, Any], checks: dict[str, Any], where: str) -> dict[str, Any]:
    """``table`` with each value checked (and numbers made floats), or a RigConfigError that
    names the table and the key."""
    out = {}
    for key, value in table.items():
        check = _text if (key == "port" and table.get("kind") == "ft300") else checks[key]
        try:
            out[key] = check(value)
        except RigConfigError as e:
            reason = str(e) if str(e).startswith(key) else f"{key} {e}"
            raise RigConfigError(f"{where}: {reason}") from None
    return out


def load_rig_file(path: str | os.PathLike[str]) -> RigSpec:
    p = Path(path)
    try:
        doc = tomllib.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise RigConfigError(f"{p}: no such rig file") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise RigConfigError(f"{p}: not a TOML rig file ({e})") from None
    unknown = sorted(set(doc) - {"arm", "sensor", "probe", "log"})
    if unknown:
        raise RigConfigError(f"{p}: unknown table(s) {', '.join(unknown)}; use [arm], [sensor], [probe], [log]")
    for name in ("arm", "sensor", "probe", "log"):
        if name in doc and not isinstance(doc[name], dict):
            raise RigConfigError(f"{p}: {name} must be a table ([{name}]), got {doc[name]!r}")
    arm = dict(doc.get("arm", {"kind": "sim", "material": "sand"}))
    _check_keys(arm, set(_ARM_VALUES), f"{p} [arm]")
    if arm.get("kind") not in ARM_KINDS:
        raise RigConfigError(f"{p} [arm]: kind must be one of {', '.join(ARM_KINDS)}, got {arm.get('kind')!r}")
    arm = _check_values(arm, _ARM_VALUES, f"{p} [arm]")
    sensor = doc.get("sensor")
    if sensor is not None:
        sensor = dict(sensor)
        _check_keys(sensor, set(_SENSOR_VALUES), f"{p} [sensor]")
        if sensor.get("kind") not in SENSOR_KINDS:
            raise RigConfigError(f"{p} [sensor]: kind must be one of {', '.join(SENSOR_KINDS)}")
        sensor = _check_values(sensor, _SENSOR_VALUES, f"{p} [sensor]")
    probe = dict(doc.get("probe", {}))
    _check_keys(probe, set(_PROBE_VALUES), f"{p} [probe]")
    probe = _check_values(probe, _PROBE_VALUES, f"{p} [probe]")
    log = dict(doc.get("log", {}))
    _check_keys(log, set(_LOG_VALUES), f"{p} [log]")
    log = _check_values(log, _LOG_VALUES, f"{p} [log]")
    return RigSpec(arm=arm, sensor=sensor, probe=probe, log=log)


def parse_rig(rig: str | None = None, ft: str | None = None) -> RigSpec:
    """A :class:`RigSpec` from ``--rig`` (a string or a ``.toml`` rig file) and ``--ft``."""
    rig = rig or "sim:sand"
    if rig.endswith(".toml") or (os.sep in rig and Path(rig).suffix == ".toml"):
        spec = load_rig_file(rig)
    else:
        kind, target = parse_endpoint(rig, "--rig")
        if kind == "sim":
            spec = RigSpec(arm={"kind": "sim", "material": target or "sand"})
        elif kind == "ur":
            if not target:
                raise RigConfigError("--rig ur:HOST needs the controller's address")
            spec = RigSpec(arm={"kind": "ur", "host": target})
        elif kind == "fake":
            spec = RigSpec(arm={"kind": "fake"})
        else:
            raise RigConfigError(f"unknown arm {kind!r} in --rig; choose sim:MATERIAL, ur:HOST or a rig .toml file")
    if ft is not None:
        if spec.is_sim:
            raise RigConfigError("--ft is for a real arm: the test bed has its own virtual sensor")
        spec.sensor = _sensor_from_text(ft)
    return spec


def open_source(sensor: dict[str, Any], *, control: Any = None, receive: Any = None) -> Any:
    """The force source a ``[sensor]`` table (or ``--ft``/``--source`` text) describes."""
    if isinstance(sensor, str):
        sensor = _sensor_from_text(sensor)
    kind = sensor["kind"]
    silence = sensor.get("silence_ms")
    if kind == "ft300":
        from grains.rig.ft300 import FT300Serial

        src: Any = FT300Serial(sensor["port"])
    elif kind == "urcap":
        from grains.rig.ft300 import URCAP_PORT, FT300URCap

        src = FT300URCap(sensor["host"], int(sensor.get("port") or URCAP_PORT))
    elif kind in ("ati", "onrobot"):
        from grains.rig.rdt import RDT_PORT, RDTSource

        src = RDTSource(
            sensor["host"],
            int(sensor.get("port") or RDT_PORT),
            kind=kind,
            counts_per_force=sensor.get("counts_per_force"),
            counts_per_torque=sensor.get("counts_per_torque"),
            sample_rate_hz=float(sensor.get("sample_rate_hz", 1000.0)),
        )
    elif kind == "ur":
        from grains.rig.ur import URForceSource

        src = URForceSource(
            sensor.get("host"),
            receive=receive,
            control=control,
            frequency_hz=float(sensor.get("sample_rate_hz", 500.0)),
        )
    else:
        raise RigConfigError(f"unknown sensor kind {kind!r}")
    if silence is not None:
        src.silence_s = _silence_s(silence)
    return src


def open_rig(spec: RigSpec, *, bed: Any = None) -> Any:
    """Opens the arm and the sensor of ``spec`` (connects to the hardware)."""
    from grains.rig._base import Rig

    probe = spec.probe
    if spec.arm.get("kind") == "fake":
        from grains.rig.fakes import FakeArm

        if spec.sensor is None:
            raise RigConfigError("a dry-run (fake) arm needs a sensor: --ft SENSOR or [sensor] in the rig file")
        return Rig(
            arm=FakeArm(),
            source=open_source(spec.sensor),
            surface_z_m=float(probe.get("surface_z_m", 0.0)),
            clearance_m=float(probe.get("clearance_m", 0.02)),
            name=f"fake+{spec.sensor['kind']}",
            meta={"sensor": dict(spec.sensor)},
        )
    if spec.is_sim:
        from grains.rig._sim import sim_rig
        from grains.testbed import GranularBed

        bed = bed or GranularBed(material=spec.arm.get("material", "sand"), seed=int(spec.arm.get("seed", 0)))
        return sim_rig(bed, clearance_m=float(probe.get("clearance_m", 0.02)))
    from grains.rig.ur import URArm, _interfaces

    a = spec.arm
    host = a.get("host")
    if not host:
        raise RigConfigError("the UR arm needs its host")
    freq = float(a.get("frequency_hz", 500.0))
    upper = bool(a.get("upper_range_registers", False))
    control, receive = _interfaces(host, freq, upper)
    arm_kw: dict[str, Any] = {
        k: float(a[k])
        for k in ("speed_m_s", "acceleration_m_s2", "lookahead_time_s", "gain", "stop_deceleration_m_s2", "watchdog_hz")
        if k in a
    }
    arm = URArm(control=control, receive=receive, **arm_kw)
    sensor = spec.sensor or {"kind": "ur"}
    src = (
        open_source({**sensor, "sample_rate_hz": sensor.get("sample_rate_hz", freq)}, control=control, receive=receive)
        if sensor["kind"] == "ur"
        else open_source(sensor)
    )
    return Rig(
        arm=arm,
        source=src,
        surface_z_m=float(probe.get("surface_z_m", 0.0)),
        clearance_m=float(probe.get("clearance_m", 0.02)),
        name=f"ur:{host}+{sensor['kind']}",
        meta={"arm": {k: v for k, v in a.items()}, "sensor": dict(sensor)},
    )
