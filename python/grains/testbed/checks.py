"""Physics checks of the test bed: the measurements behind ``tests/test_testbed_physics.py``.

Each function runs the bed and returns the figures the tests check (DESIGN.md, "Physics a bed
must show"): the depth exponent of slow drag (Albert et al. 1999: F ∝ D·h²), its speed
independence, the failure wedge's reach ahead of the probe, the force period under the spiral.
"""

from __future__ import annotations

import numpy as np

from grains.testbed._bed import SAMPLE_RATE_HZ, GranularBed

#: The paper's V_max (m/s): MV 0.2 → 0.0179 m/s, MV 0.7 → 0.0628 m/s.
V_MAX_M_S = 0.08968


__all__ = [
    "V_MAX_M_S",
    "autocorrelation_peak",
    "depth_exponent",
    "mean_drag_n",
    "signal_autocorrelation_peak",
    "straight_path",
    "wedge_reach_m",
]


def straight_path(x0: float, x1: float, y: float, speed_m_s: float) -> np.ndarray:
    """Positions at 62.5 Hz of a straight line along +x from ``x0`` to ``x1`` at ``y``."""
    n = int(round((x1 - x0) / speed_m_s * SAMPLE_RATE_HZ)) + 1
    x = x0 + speed_m_s * np.arange(n) / SAMPLE_RATE_HZ
    return np.c_[x, np.full(n, y)]


def mean_drag_n(bed: GranularBed, depth_m: float, length_m: float, speed_m_s: float, x0: float, y: float) -> float:
    """Mean drag (−fx) over the second half of a straight drag along +x."""
    path = straight_path(x0, x0 + length_m, y, speed_m_s)
    log = bed.run_probe(path, depth_m=depth_m, progress=False)
    f = -log.force_xy_n[:, 0]
    return float(f[len(f) // 2 :].mean())


def depth_exponent(bed: GranularBed, depths_m, length_m, speed_m_s, x0, y) -> tuple[float, list[float]]:
    """α of F ∝ h^α fitted in log-log to the mean drag at each depth; and the forces."""
    forces = [mean_drag_n(bed, h, length_m, speed_m_s, x0, y) for h in depths_m]
    alpha = float(np.polyfit(np.log(depths_m), np.log(forces), 1)[0])
    return alpha, forces


def wedge_reach_m(
    bed: GranularBed,
    depth_m: float,
    length_m: float,
    speed_m_s: float,
    x0: float,
    y: float,
    active_radius_m: float | None = None,
) -> tuple[float, int, float]:
    """Reach of the failure front ahead of the probe's axis at the end of a straight drag along
    +x: the farthest grain, within ±1 cm of the drag line, that has failed, i.e. moved more than
    half a grain since the probe went in (so the heave of the insertion does not count) or moves
    faster than a tenth of the probe's speed (creep of a few hundredths of a grain does not
    count). ``active_radius_m`` widens the simulated region (default: the bed's own rule) so
    that the front is not cut off by it. Returns (reach m, grains failed, reach of the simulated
    region m)."""
    path = straight_path(x0, x0 + length_m, y, speed_m_s)
    run = bed.start_run(path[0], depth_m=depth_m, active_radius_m=active_radius_m)
    p0 = run.grain_positions()
    for x, yy in path:
        run.advance(x, yy)
    p1 = run.grain_positions()
    d = bed.material.grain_diameter_m
    failed = (np.linalg.norm(p1 - p0, axis=1) > d / 2) | (run.grain_speeds() > 0.1 * speed_m_s)
    near = failed & (np.abs(p1[:, 1] - y) < 0.01)
    ahead = p1[near, 0] - path[-1, 0]
    return (float(ahead.max()) if len(ahead) else 0.0), int(failed.sum()), run.active_radius_m


def autocorrelation_peak(force_xy_n: np.ndarray, period: float, smooth_samples: int | None = None) -> int:
    """Lag, in samples, of the highest autocorrelation of |f| within [0.5 T, 1.5 T]
    (:func:`signal_autocorrelation_peak` of the force magnitude, the detector's signal)."""
    return signal_autocorrelation_peak(np.hypot(force_xy_n[:, 0], force_xy_n[:, 1]), period, smooth_samples)


def signal_autocorrelation_peak(x: np.ndarray, period: float, smooth_samples: int | None = None) -> int:
    """Lag, in samples, of the highest autocorrelation of the signal ``x`` within [0.5 T, 1.5 T].

    ``x`` is first smoothed by a moving average of ``smooth_samples`` (default T / 5: a
    low-pass well above the loop frequency, as the paper low-passes its F/T stream; it removes
    the grain-scale stick-slip, which otherwise shifts the peak by ≈ 5 %) and detrended; the
    autocorrelation is the unbiased one (each lag divided by its number of pairs).
    """
    if smooth_samples is None:
        smooth_samples = max(1, int(round(period / 5)))
    m = np.asarray(x, dtype=float)
    if smooth_samples > 1:
        m = np.convolve(m, np.ones(smooth_samples) / smooth_samples, mode="valid")
    t = np.arange(len(m))
    m = m - np.polyval(np.polyfit(t, m, 1), t)
    n = len(m)
    lo, hi = int(0.5 * period), min(int(1.5 * period), n - 2)
    ac = np.array([np.dot(m[: n - k], m[k:]) / (n - k) for k in range(lo, hi + 1)])
    return lo + int(np.argmax(ac))
