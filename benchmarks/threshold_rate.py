"""Benchmark of the threshold rules: the false-alarm rate each delivers on held-out streams.

Fits each rule of :mod:`grains.threshold` for a target λ* (default 1 alarm an hour) on K = 5
generated z-streams (Gaussian AR(1), φ = 0.5, N(0, 1) marginals, 62.5 Hz) of ``--cal-seconds``
each (default 60 s, about one 20 cm run), repeated for ``--calibrations`` independent
calibration sets, and counts the alarms (separate up-crossings of z̄) on ``--hours`` (default
100) of held-out stream. Prints, per rule, the z̄ of each calibration, the achieved rate with
its exact (Garwood) Poisson 95 % interval, and the run time. Not a test: it prints figures.

    python benchmarks/threshold_rate.py --hours 100 --cal-seconds 60 --calibrations 5
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from grains.stats import poisson_rate_interval
from grains.threshold import (
    ThresholdFitError,
    block_maxima,
    gaussian_ar1,
    paper_max,
    peaks_over_threshold,
)

FS = 62.5
K = 5
CHUNK_HOURS = 10.0


def _rules(rate: float, n_boot: int):
    return {
        "gumbel_block_maxima": lambda s, seed: block_maxima(s, rate, n_bootstrap=n_boot, seed=seed),
        "gev_block_maxima": lambda s, seed: block_maxima(s, rate, law="genextreme", n_bootstrap=n_boot, seed=seed),
        "gpd_pot": lambda s, seed: peaks_over_threshold(s, rate, n_bootstrap=n_boot, seed=seed),
        "paper_max (5 runs)": lambda s, seed: paper_max(s),
        "paper_max (1 run)": lambda s, seed: paper_max(s[:1]),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, default=100.0, help="held-out hours of stream")
    ap.add_argument("--cal-seconds", type=float, default=60.0, help="length of each calibration stream")
    ap.add_argument("--calibrations", type=int, default=5, help="independent calibration sets")
    ap.add_argument("--rate", type=float, default=1.0, help="target false alarms per hour")
    ap.add_argument("--phi", type=float, default=0.5, help="AR(1) coefficient")
    ap.add_argument("--bootstrap", type=int, default=200, help="bootstrap resamples per fit")
    args = ap.parse_args()

    t_start = time.perf_counter()
    rules = _rules(args.rate, args.bootstrap)
    # thresholds[rule] = list of (z_threshold, z_point) per calibration (None where refused)
    thresholds: dict[str, list] = {name: [] for name in rules}
    fit_time: dict[str, float] = dict.fromkeys(rules, 0.0)
    n_cal = int(args.cal_seconds * FS)
    for c in range(args.calibrations):
        streams = [gaussian_ar1(n_cal, args.phi, seed=10_000 * (c + 1) + i) for i in range(K)]
        for name, rule in rules.items():
            t0 = time.perf_counter()
            try:
                fit = rule(streams, c)
                thresholds[name].append((fit.z_threshold, fit.z_point))
            except ThresholdFitError as e:
                print(f"  calibration {c}: {name} refused: {e}")
                thresholds[name].append(None)
            fit_time[name] += time.perf_counter() - t0
    t_fit = time.perf_counter() - t_start

    # held-out stream in independent chunks; up-crossings counted for every level at once
    levels = sorted({z for v in thresholds.values() for f in v if f is not None for z in f})
    counts = dict.fromkeys(levels, 0)
    hours_done = 0.0
    chunk = 0
    while hours_done < args.hours - 1e-9:
        h = min(CHUNK_HOURS, args.hours - hours_done)
        x = gaussian_ar1(int(round(h * 3600 * FS)), args.phi, seed=7_000_000 + chunk)
        lo, hi = x[:-1], x[1:]
        keep = (hi > min(levels) - 1e-9) & (lo < hi)
        los, his = np.sort(lo[keep]), np.sort(hi[keep])
        for z in levels:
            n = np.searchsorted(los, z, side="right") - np.searchsorted(his, z, side="right")
            counts[z] += int(n) + int(x[0] > z)
        hours_done += h
        chunk += 1
        del x, lo, hi, los, his
    t_total = time.perf_counter() - t_start

    print(
        f"target {args.rate:g} false alarms/h; AR(1) phi = {args.phi}, {FS} Hz; calibration: K = {K} streams of "
        f"{args.cal_seconds:g} s ({K * args.cal_seconds / 60:g} min), {args.calibrations} independent sets; "
        f"held-out: {hours_done:g} h"
    )
    print(f"{'rule':22s} {'cal':>3s} {'z_bar':>6s} {'alarms':>6s} {'rate/h':>7s}  95% interval   | point z, rate/h")
    for name, fits in thresholds.items():
        pooled_n, pooled_cal = 0, 0
        for c, f in enumerate(fits):
            if f is None:
                print(f"{name:22s} {c:3d}  refused")
                continue
            z, zp = f
            iv = poisson_rate_interval(counts[z], hours_done)
            pooled_n += counts[z]
            pooled_cal += 1
            pt = poisson_rate_interval(counts[zp], hours_done).estimate
            print(
                f"{name:22s} {c:3d} {z:6.3f} {counts[z]:6d} {iv.estimate:7.3f}  [{iv.low:6.3f}, {iv.high:6.3f}]"
                f" | {zp:6.3f}, {pt:7.3f}"
            )
        if pooled_cal:
            iv = poisson_rate_interval(pooled_n, hours_done * pooled_cal)
            print(
                f"{name:22s} all        {pooled_n:6d} {iv.estimate:7.3f}  [{iv.low:6.3f}, {iv.high:6.3f}]"
                f"   (fit time {fit_time[name]:.1f} s)"
            )
    print(f"run time: {t_total:.1f} s (fits {t_fit:.1f} s, held-out counting {t_total - t_fit:.1f} s)")


if __name__ == "__main__":
    main()
