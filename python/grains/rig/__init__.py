"""Real rigs: one probing loop for the simulated test bed and for a robot arm with a
force/torque sensor.

* :func:`probe` — the loop (zero at rest, descend, stream the spiral, stop at the alarm in the
  same tick, retract), returning a :class:`grains.testbed.ProbeLog`.
* :class:`Arm`, :class:`ForceSource`, :class:`Rig` — the two protocols and the pair the loop
  drives; :func:`sim_rig` makes one from a :class:`grains.testbed.GranularBed`.
* Adapters, imported lazily (each needs an optional extra): :mod:`grains.rig.ur` (Universal
  Robots arms and e-Series wrist sensors through ``ur-rtde``, extra ``ur``),
  :mod:`grains.rig.ft300` (Robotiq FT 300 over its serial stream, extra ``serial``, or the
  URCap's TCP port), :mod:`grains.rig.rdt` (ATI Net F/T and OnRobot HEX over RDT/UDP).
* :func:`calibration_source` — :func:`grains.calibrate` on the rig (empty container).
* :class:`Resampler` — a faster source to the calibration's rate, causally.
* :mod:`grains.rig.fakes` — fake devices speaking the real protocols on 127.0.0.1 or a
  pseudo-terminal, for tests and dry runs.
* :func:`open_rig` — a rig from ``--rig``/``--ft`` strings or a rig TOML file.
"""

from __future__ import annotations

from grains.rig._base import (
    Arm,
    ArmCommandError,
    DeviceProtocolError,
    ForceSource,
    LoopOverrunError,
    MissingExtraError,
    ModelFaultError,
    Rig,
    RigConfigError,
    RigError,
    RigFault,
    SensorTimeoutError,
    SourceRateError,
    Wrench,
)
from grains.rig._config import RigSpec, open_rig, parse_rig
from grains.rig._loop import calibration_source, log_force_xy, make_detector, probe, probe_log
from grains.rig._resample import Resampler
from grains.rig._sim import SimRig, sim_rig

__all__ = [
    "Arm",
    "ArmCommandError",
    "DeviceProtocolError",
    "ForceSource",
    "LoopOverrunError",
    "MissingExtraError",
    "ModelFaultError",
    "Resampler",
    "Rig",
    "RigConfigError",
    "RigError",
    "RigFault",
    "RigSpec",
    "SensorTimeoutError",
    "SimRig",
    "SourceRateError",
    "Wrench",
    "calibration_source",
    "log_force_xy",
    "make_detector",
    "open_rig",
    "parse_rig",
    "probe",
    "probe_log",
    "sim_rig",
]
