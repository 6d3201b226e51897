"""Preprocessing stages for force signals: zeroing and a causal Butterworth low-pass.

The stages are separate and composable, and the detectors apply none of them unless you do:
they see the forces exactly as you pass them. The force-torque pipeline of the paper's set-up
is *zero against a still period, then low-pass each channel*::

    from grains.preprocess import ButterworthLowPass, Zeroing

    zero = Zeroing(n_still=125)  # 2 s of the probe at rest at 62.5 Hz
    lp_x = ButterworthLowPass(order=4, cutoff_hz=5.0, sample_rate_hz=62.5)
    lp_y = ButterworthLowPass(order=4, cutoff_hz=5.0, sample_rate_hz=62.5)
    for fx_n, fy_n in stream:
        zeroed = zero.push(fx_n, fy_n)
        if zeroed is None:  # still period: nothing to pass on yet
            continue
        fx_n, fy_n = lp_x.process(zeroed[0]), lp_y.process(zeroed[1])
        ...

:class:`ForcePipeline` is that chain in one stage; give it to a detector to have the detector
apply it (``ProximityDetector(..., preprocess=ForcePipeline(n_still=125, order=4,
cutoff_hz=5.0))``).

:class:`ButterworthLowPass` is ``scipy.signal.butter(order, cutoff_hz, btype="low",
fs=sample_rate_hz, output="sos")`` run like ``scipy.signal.sosfilt``: its ``.sos`` is scipy's
array and, from a fresh (or reset) filter, ``.filter(x)`` equals ``sosfilt(sos, x)`` to
round-off. Both run one sample at a time without allocating; both raise
:class:`~grains.InvalidInputError` (a :class:`~grains.GrainsError` and a ``ValueError``) for bad
arguments and NaN/inf samples, leaving their state unchanged.
"""

from __future__ import annotations

from grains._grains import ButterworthLowPass, ForcePipeline, Zeroing

__all__ = ["ButterworthLowPass", "ForcePipeline", "Zeroing"]
