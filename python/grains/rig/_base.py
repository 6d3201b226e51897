"""The two protocols a rig implements (an arm, a force source), the wrench sample, and the
errors of the rig layer. Every error here derives from :class:`grains.GrainsError`."""

from __future__ import annotations

import importlib
from dataclasses import dataclass, field
from types import ModuleType
from typing import Any, NamedTuple, Protocol, runtime_checkable

from grains._errors import GrainsError, InvalidInputError

__all__ = [
    "Arm",
    "ArmCommandError",
    "DeviceProtocolError",
    "ForceSource",
    "LoopOverrunError",
    "MissingExtraError",
    "ModelFaultError",
    "Rig",
    "RigConfigError",
    "RigError",
    "RigFault",
    "SensorTimeoutError",
    "SourceRateError",
    "Wrench",
    "require_extra",
]


class RigError(GrainsError):
    """Base of the errors of a real or simulated rig (arm, force source, their links)."""


class RigFault(RigError):
    """A fail-safe stop: the loop stopped the arm (latched) and then raised this. ``reason``
    names the fail-safe; ``log`` is the :class:`~grains.testbed.ProbeLog` up to the stop."""

    reason = "fault"

    def __init__(self, message: str, *, log: Any = None) -> None:
        super().__init__(message)
        self.log = log


class SensorTimeoutError(RigFault):
    """The force source was silent for longer than its bound (80 ms for the FT 300)."""

    reason = "sensor_silent"


class LoopOverrunError(RigFault):
    """The loop missed its sample period more than the allowed number of times in a row."""

    reason = "loop_overrun"


class ArmCommandError(RigFault):
    """The arm refused a command or returned failure (a UR arm returns False when it is
    protective-stopped), or a stop could not be confirmed."""

    reason = "arm_command_failed"


class ModelFaultError(RigFault):
    """The detector raised a ``model_fault`` alarm (no model covered the sample)."""

    reason = "model_fault"


class DeviceProtocolError(RigError):
    """A device spoke something other than its protocol, or its link dropped."""


class RigConfigError(InvalidInputError):
    """A bad rig description: an unknown scheme, a bad host or port, a bad TOML file."""


def missed_periods_bound(value: Any) -> int:
    """``max_missed_periods`` as the loop takes it: an integer >= 0 (a bool is not one), else
    :class:`InvalidInputError`."""
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise InvalidInputError(f"max_missed_periods must be an integer >= 0, got {value!r}")
    return value


class SourceRateError(InvalidInputError):
    """A force source slower than the calibration's sample rate (resampling cannot add
    information: calibrate at the source's rate instead)."""


class MissingExtraError(InvalidInputError, ImportError):
    """An optional dependency is not installed; the message names the ``pip install``."""


def require_extra(module: str, extra: str, what: str) -> ModuleType:
    """Imports ``module`` lazily, or raises :class:`MissingExtraError` naming the extra."""
    try:
        return importlib.import_module(module)
    except ImportError as e:
        raise MissingExtraError(
            f"{what} needs the optional dependency {module!r}: pip install 'grains[{extra}]' ({e})"
        ) from None


class Wrench(NamedTuple):
    """One force/torque sample: ``t_s`` on the host's monotonic clock (s), forces (N) and
    torques (N·m) in the sensor frame. The simulated bed adds its ground truth (``gap_m``,
    ``touching``, ``dynamic_grains``); real sensors leave the defaults."""

    t_s: float
    fx: float
    fy: float
    fz: float = 0.0
    tx: float = 0.0
    ty: float = 0.0
    tz: float = 0.0
    gap_m: float = float("inf")
    touching: bool = False
    dynamic_grains: int = 0


@runtime_checkable
class ForceSource(Protocol):
    """A force/torque sensor streaming wrench samples.

    ``sample_rate_hz`` is its nominal rate; ``silence_s`` the longest gap between samples
    the loop tolerates before its fail-safe stop (80 ms for the FT 300)."""

    sample_rate_hz: float
    silence_s: float

    def start(self) -> None:
        """Starts the stream (opens the link, sends the start command)."""

    def read(self, timeout_s: float) -> Wrench | None:
        """The next sample, waiting at most ``timeout_s``; None if none arrived."""

    def zero(self) -> bool:
        """Biases the sensor in the device where it can (else does nothing and returns True);
        the loop zeroes in software as well (:class:`grains.Zeroing`)."""

    def flush(self) -> None:
        """Discards the samples that arrived while nobody read (during a blocking move)."""

    def stop(self) -> None:
        """Stops the stream and closes the link; safe to call twice."""


@runtime_checkable
class Arm(Protocol):
    """A robot arm holding the probe vertical. Positions are the probe tip's (x, y, z) in
    the arm's base frame, m; the adapter keeps the tool's orientation. Every command returns
    True when the arm accepted it and False when it refused (the loop stops on False)."""

    realtime: bool

    def pose(self) -> tuple[float, float, float]:
        """The measured tip position (x, y, z), m."""

    def move_to(self, xyz: tuple[float, float, float]) -> bool:
        """A slow blocking linear move (approach, descent, retract)."""

    def servo(self, xyz: tuple[float, float, float], dt_s: float) -> bool:
        """Streams one position target, reached in ``dt_s`` (one sample period); kicks the
        arm's watchdog where it has one."""

    def stop(self) -> bool:
        """Decelerates and ends any motion; safe to call again."""

    def close(self) -> None:
        """Releases the link (after a stop)."""


@dataclass
class Rig:
    """An arm and a force source that the loop drives together.

    ``surface_z_m`` is the height of the granular surface in the arm's base frame (the depth
    is measured from it), ``clearance_m`` the height above it for the approach, the still
    period and the retract. ``meta`` goes into the run's log."""

    arm: Any
    source: Any
    surface_z_m: float = 0.0
    clearance_m: float = 0.02
    name: str = "rig"
    meta: dict[str, Any] = field(default_factory=dict)

    def close(self) -> None:
        """Stops the source and releases the arm (each even if the other fails)."""
        try:
            self.source.stop()
        finally:
            self.arm.close()
