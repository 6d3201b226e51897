"""GRAINS: feel a buried object through sand before touching it.

A probe dragged along a spiral through granules pushes a wedge of moving grains ahead of it;
when the wedge meets a buried object the grains jam and the force pattern changes. GRAINS
learns the normal (periodic) force pattern online with a Gaussian process, scores every new
force sample with a z-score, and raises a proximity alarm when the score crosses a calibrated
threshold.

Main names:

* :class:`SpiralTrajectory` — the search path and its force period ``period_samples``.
* :class:`ProximityDetector` — the streaming detector (``push`` one sample, ``run`` arrays).
* :class:`LiveDetector` — its live mode for the robot loop: refits on a worker thread, ``push``
  never waits, a model that does not arrive in time is a fail-safe stop.
* :class:`ForceThresholdDetector` — the fixed-force baseline.
* :class:`GaussianProcess` — the GP itself, scikit-learn style.
* :func:`calibrate` / :class:`Calibration` — D = {MV*, T*, z̄} for a material, its file, and
  the calibrations shipped for the test bed's presets.
* :class:`ProbeLog` — the record of one probe run (test bed or arm) and its file.
* :func:`probe` — the one probing loop, for the test bed and for a real arm
  (:mod:`grains.rig`).
* :class:`GrainsError` — the base of every error raised here.

The layers, each importing only those below it: the extension ``grains._grains`` and
``grains._errors``; ``gp``, ``preprocess``, ``probelog``; ``calibration``; ``replay`` and
``io``; ``testbed``; ``rig``; ``plots``; ``experiments``; ``demo``; ``cli``.
"""

from __future__ import annotations

from grains._errors import (
    CalibrationError,
    CalibrationWarning,
    GrainsError,
    InvalidInputError,
    NotFittedError,
    NumericalError,
    TimestampError,
)
from grains._grains import (
    Decision,
    ForceThresholdDetector,
    LiveDetector,
    ProximityDetector,
    RunResult,
    SpiralTrajectory,
)
from grains._version import __version__
from grains.calibration import Calibration, CalibrationReport, calibrate
from grains.gp import GaussianProcess
from grains.preprocess import ButterworthLowPass, ForcePipeline, Zeroing
from grains.probelog import ProbeLog
from grains.rig import probe

__all__ = [
    "ButterworthLowPass",
    "Calibration",
    "CalibrationError",
    "CalibrationReport",
    "CalibrationWarning",
    "Decision",
    "ForcePipeline",
    "ForceThresholdDetector",
    "GaussianProcess",
    "GrainsError",
    "InvalidInputError",
    "LiveDetector",
    "NotFittedError",
    "NumericalError",
    "ProbeLog",
    "ProximityDetector",
    "RunResult",
    "SpiralTrajectory",
    "TimestampError",
    "Zeroing",
    "__version__",
    "calibrate",
    "probe",
]
