"""GRAINS: feel a buried object through sand before touching it."""

from __future__ import annotations

from grains._errors import (
    GrainsError,
    InvalidInputError,
    NotFittedError,
    NumericalError,
    TimestampError,
)

__all__ = [
    "GrainsError",
    "InvalidInputError",
    "NotFittedError",
    "NumericalError",
    "TimestampError",
]
__version__ = "0.1.0"
