"""The exceptions of GRAINS. Every error the package raises derives from :class:`GrainsError`."""

from __future__ import annotations

__all__ = [
    "GrainsError",
    "InvalidInputError",
    "TimestampError",
    "NumericalError",
    "NotFittedError",
    "CalibrationError",
    "CalibrationWarning",
]


class GrainsError(Exception):
    """Base class of every error raised by GRAINS."""


class InvalidInputError(GrainsError, ValueError):
    """A bad argument or bad data: a non-positive hyperparameter, NaN in the data, ..."""


class TimestampError(InvalidInputError):
    """Timestamps that go backwards, or a gap between samples larger than the tolerance."""


class NumericalError(GrainsError, ArithmeticError):
    """The kernel matrix could not be factored, or the likelihood is not finite."""


class NotFittedError(GrainsError, AttributeError):
    """A model was used before ``fit``."""


class CalibrationError(InvalidInputError):
    """A calibration file that is corrupt, of another schema or version, fails its checksum, or
    was made for another trajectory, sample rate or material than the one it is used with."""


class CalibrationWarning(UserWarning):
    """A calibration that loads but may not fit its use: a shipped test-bed calibration made on
    another model of the test bed (``grains.testbed.BED_MODEL``) than the installed one."""


#: What ``float()`` raises on a value that is not a number: a wrong type, a bad string, an
#: integer too large for a float (10**400). Catching all three is what turns such a value into
#: an :class:`InvalidInputError` instead of a bare error.
NOT_A_NUMBER = (TypeError, ValueError, OverflowError)
