"""Resampling a faster force source to the calibration's rate, causally."""

from __future__ import annotations

import math
from collections.abc import Sequence

from grains._grains import ButterworthLowPass
from grains.rig._base import SourceRateError

__all__ = ["Resampler"]


class Resampler:
    """Takes samples at ``source_rate_hz`` and emits them on the grid ``t0 + k / target_rate_hz``.

    Each channel is low-passed first by a causal Butterworth (:class:`grains.ButterworthLowPass`,
    order ``order``, default cut-off 0.4 × the target rate, so below its Nyquist frequency),
    running at the source's nominal rate; the output at a grid time is the linear interpolation
    of the two filtered samples around it, emitted as soon as the sample after it arrives. A
    source at the target rate passes through unchanged (no filter, its own timestamps). A
    source slower than the target is refused: :class:`SourceRateError`.

    ``push(t_s, values)`` returns the list of ``(t_k, values_k)`` emitted (usually 0 or 1)."""

    def __init__(
        self,
        source_rate_hz: float,
        target_rate_hz: float,
        *,
        channels: int = 6,
        order: int = 4,
        cutoff_hz: float | None = None,
        rel_tol: float = 1e-6,
    ) -> None:
        for name, v in (("source_rate_hz", source_rate_hz), ("target_rate_hz", target_rate_hz)):
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise SourceRateError(f"{name} must be a positive number of Hz, got {v!r}")
        self.source_rate_hz = float(source_rate_hz)
        self.target_rate_hz = float(target_rate_hz)
        if self.source_rate_hz < self.target_rate_hz * (1 - rel_tol):
            raise SourceRateError(
                f"the force source streams at {self.source_rate_hz:g} Hz, slower than the calibration's "
                f"{self.target_rate_hz:g} Hz: resampling cannot make the missing samples. Calibrate at the "
                f"source's rate (grains calibrate with sample_rate_hz={self.source_rate_hz:g}) or use a faster source"
            )
        self.passthrough = self.source_rate_hz <= self.target_rate_hz * (1 + rel_tol)
        self.channels = int(channels)
        if cutoff_hz is None:
            cutoff_hz = min(0.4 * self.target_rate_hz, 0.45 * self.source_rate_hz)
        self.cutoff_hz = float(cutoff_hz)
        self.order = int(order)
        self._filters = (
            []
            if self.passthrough
            else [
                ButterworthLowPass(
                    order=self.order,
                    cutoff_hz=self.cutoff_hz,
                    sample_rate_hz=self.source_rate_hz,
                    steady_state_start=True,
                )
                for _ in range(self.channels)
            ]
        )
        self.reset()

    def reset(self) -> None:
        """Forgets the filter state and the grid: the next sample starts a new grid."""
        for f in self._filters:
            f.reset()
        self._t0: float | None = None
        self._k = 0
        self._prev: tuple[float, tuple[float, ...]] | None = None

    @property
    def emitted(self) -> int:
        """Grid samples emitted since the last reset."""
        return self._k

    def push(self, t_s: float, values: Sequence[float]) -> list[tuple[float, tuple[float, ...]]]:
        if self.passthrough:
            self._k += 1
            return [(float(t_s), tuple(float(v) for v in values))]
        y = tuple(f.process(float(v)) for f, v in zip(self._filters, values, strict=True))
        t = float(t_s)
        out: list[tuple[float, tuple[float, ...]]] = []
        if self._t0 is None:
            self._t0 = t
            self._prev = (t, y)
            out.append((t, y))
            self._k = 1
            return out
        assert self._prev is not None
        tp, yp = self._prev
        dt = 1.0 / self.target_rate_hz
        while True:
            tk = self._t0 + self._k * dt
            if tk > t:
                break
            a = 0.0 if t <= tp else (tk - tp) / (t - tp)
            out.append((tk, tuple(p + a * (c - p) for p, c in zip(yp, y, strict=True))))
            self._k += 1
        self._prev = (t, y)
        return out
