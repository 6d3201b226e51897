"""Physics checks of the test bed: the measurements behind ``tests/test_testbed_physics.py``.

Each function runs the bed and returns the figures the tests check (DESIGN.md, "Physics a bed
must show"): the depth exponent of slow drag (Albert et al. 1999: F ∝ D·h²), its speed
independence, the failure wedge's reach ahead of the probe, the force period under the spiral.
"""

from __future__ import annotations

import numpy as np

from grains._errors import InvalidInputError
from grains.testbed._bed import SAMPLE_RATE_HZ, GranularBed

#: The paper's V_max (m/s): MV 0.2 → 0.0179 m/s, MV 0.7 → 0.0628 m/s.
V_MAX_M_S = 0.08968


__all__ = [
    "V_MAX_M_S",
    "WEDGE_SPEED_WINDOW_D",
    "autocorrelation_peak",
    "depth_exponent",
    "mean_drag_n",
    "signal_autocorrelation_peak",
    "straight_path",
    "surface_front_m",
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


#: The window over which a grain's speed is taken for the failure front: the probe's last 1.5
#: grain diameters of travel (at MV 0.2 with 6 mm sand, 32 samples, half a second).
WEDGE_SPEED_WINDOW_D = 1.5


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
    +x, measured where a laboratory sees it: at the surface.

    A grain has failed if it moved more than half a grain since the probe went in (so the heave
    of the insertion does not count), or if it moves faster than a tenth of the probe's speed,
    its speed taken over the probe's last :data:`WEDGE_SPEED_WINDOW_D` grains of travel. A
    grain's speed at one instant would count the grains that rattle in place without going
    anywhere: on the bed as it is they reach the far wall, wherever it is.

    The grains within ±1 cm of the drag line are binned along x, a grain wide, from the probe's
    axis; a bin's surface layer is its grains within 1.5 grains of its highest. The front is
    where the failed share of the surface layer first falls below one half (interpolated
    between bin centres). The share, not the farthest failed grain: one grain that slipped
    near the far wall sets the farthest, whatever the wedge does.

    Returns (reach m, grains failed, reach of the simulated region m). The reach is NaN if the
    share does not fall below one half before the far wall or the simulated region's edge: the
    front is not in the measured bed."""
    path = straight_path(x0, x0 + length_m, y, speed_m_s)
    d = bed.material.grain_diameter_m
    window = max(2, int(round(WEDGE_SPEED_WINDOW_D * d / speed_m_s * SAMPLE_RATE_HZ)))
    if window >= len(path):
        raise InvalidInputError(
            f"a drag of {length_m} m is shorter than the speed window ({WEDGE_SPEED_WINDOW_D} grains of travel)"
        )
    run = bed.start_run(path[0], depth_m=depth_m, active_radius_m=active_radius_m)
    p0 = run.grain_positions()
    for k, (x, yy) in enumerate(path):
        run.advance(x, yy)
        if k == len(path) - 1 - window:
            p_window = run.grain_positions()
    p1 = run.grain_positions()
    speed = np.linalg.norm(p1 - p_window, axis=1) * SAMPLE_RATE_HZ / window
    failed = (np.linalg.norm(p1 - p0, axis=1) > d / 2) | (speed > 0.1 * speed_m_s)
    limit = min(bed.size_m[0] - path[-1, 0], run.active_radius_m)
    reach = surface_front_m(p1, failed, path[-1, 0], y, d, limit)
    return reach, int(failed.sum()), run.active_radius_m


def surface_front_m(
    positions: np.ndarray, failed: np.ndarray, x_probe: float, y: float, grain_m: float, limit_m: float
) -> float:
    """Distance ahead of ``x_probe`` (along +x) where the failed share of the surface layer first
    falls below one half: grains within ±1 cm of ``y``, binned a grain wide from the probe's
    axis; a bin's surface layer is its grains within 1.5 grains of its highest; the crossing is
    interpolated between bin centres (from a share of 1 at the axis). NaN if it does not fall
    below one half within ``limit_m``."""
    ahead = positions[:, 0] - x_probe
    near = np.abs(positions[:, 1] - y) < 0.01
    share_before, centre_before = 1.0, 0.0
    for lo in np.arange(0.0, limit_m - grain_m + 1e-12, grain_m):
        in_bin = near & (ahead >= lo) & (ahead < lo + grain_m)
        if not in_bin.any():
            continue
        top = in_bin & (positions[:, 2] > positions[in_bin, 2].max() - 1.5 * grain_m)
        share = float(failed[top].mean())
        centre = lo + grain_m / 2
        if share < 0.5:
            return float(centre_before + (centre - centre_before) * (share_before - 0.5) / (share_before - share))
        share_before, centre_before = share, centre
    return float("nan")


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
