"""GRAINS against scikit-learn on the same generated data, in one process, with ratios.

Run: ``./dev bench`` (or ``python benchmarks/gp_vs_sklearn.py`` in the venv); about six
minutes here, most of it scikit-learn's tuned fits; BLAS runs single-threaded (see below).
Prints seconds per operation and the ratio scikit-learn / grains:

* tuned fit (hyperparameters optimised) at M = 1000 and 2000, fixed fit + predict of the
  1000-sample horizon at M = 2000;
* one hour of 62.5 Hz stream (225 000 samples) through the paper's loop (window 2000, horizon
  and stride 1000, refits tuned and warm-started): written with scikit-learn, a few refits are
  timed and the rest extrapolated (all 224 would take hours) — against ``ProximityDetector.run``
  on the whole hour;
* stride 1 (a tuned refit after every sample) on five minutes of stream;
* detection with stride 1 against the paper's stride M* on the same generated streams.

The streams are generated (a formula, not physics): a periodic force with noise, and for the
detection comparison a rise (the jamming) from a known sample on.
"""

from __future__ import annotations

import os

# One BLAS thread, set before numpy loads: grains is single-threaded, and on a 2-core machine
# shared with other work OpenBLAS's default threads make scikit-learn's fits 5-10x slower
# (measured here: 4.4-6.9 s instead of 0.63 s for one fixed fit at M = 2000). Set
# OPENBLAS_NUM_THREADS yourself to time another setting.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import time  # noqa: E402

import numpy as np  # noqa: E402
from sklearn.gaussian_process import GaussianProcessRegressor  # noqa: E402
from sklearn.gaussian_process.kernels import ConstantKernel, ExpSineSquared, WhiteKernel  # noqa: E402

import grains  # noqa: E402

FS = 62.5
PERIOD = grains.SpiralTrajectory(circle_radius_m=0.02, advance_m=0.01, speed_fraction=0.2).period_samples
M, H = 2000, 1000
START = dict(variance=1.0, length_scale=1.0, periodicity=PERIOD, noise_level=0.1)


def force(n: int, seed: int = 0, onset: int | None = None, slope: float = 0.0) -> np.ndarray:
    """|f| of a generated stream: the spiral's periodic pattern, noise, and a ramp from `onset`."""
    rng = np.random.default_rng(seed)
    i = np.arange(n)
    phase = 2 * np.pi * i / PERIOD
    f = 1.2 + 0.25 * np.sin(phase) + 0.08 * np.cos(2 * phase + 0.7) + 0.03 * rng.standard_normal(n)
    if onset is not None:
        f = f + np.where(i >= onset, slope * (i - onset), 0.0)
    return f


def stream(f: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t_s, fx, fy) with magnitude f, turning with the probe."""
    i = np.arange(f.size)
    phase = 2 * np.pi * i / PERIOD
    return i / FS, f * np.cos(phase), f * np.sin(phase)


def sk_kernel(v: float, ls: float, p: float, n: float):
    bounds = (PERIOD * 0.9, PERIOD * 1.1)
    return ConstantKernel(v, (1e-5, 1e5)) * ExpSineSquared(ls, p, (1e-5, 1e5), bounds) + WhiteKernel(n, (1e-5, 1e5))


def best_of(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def once(fn) -> tuple[float, object]:
    start = time.perf_counter()
    out = fn()
    return time.perf_counter() - start, out


ROWS: list[tuple[str, float | None, float | None, str]] = []


def row(name: str, sk: float | None, ours: float | None, note: str = "") -> None:
    ROWS.append((name, sk, ours, note))
    fmt = lambda x: f"{x:12.5f}" if x is not None else f"{'-':>12s}"  # noqa: E731
    ratio = f"{sk / ours:10.0f}x" if sk is not None and ours else f"{'':>11s}"
    print(f"{name:52s} {fmt(sk)} {fmt(ours)} {ratio}  {note}", flush=True)


def tuned_fits() -> None:
    for m in (1000, 2000):
        t = np.arange(1, m + 1, dtype=float)
        y = force(m)
        sk_s, sk = once(lambda t=t, y=y: GaussianProcessRegressor(sk_kernel(1.0, 1.0, PERIOD, 0.1)).fit(t[:, None], y))
        gp = grains.GaussianProcess(**START)
        ours = best_of(lambda gp=gp, t=t, y=y: gp.fit(t, y), 3)
        row(
            f"tuned fit, M = {m} (cold start)",
            sk_s,
            ours,
            f"LML sk {sk.log_marginal_likelihood_value_:.4f} / grains {gp.log_marginal_likelihood_value_:.4f}, "
            f"{gp.n_evaluations_} evaluations, engine {gp.engine_}; scikit-learn once",
        )


def fixed_fit_predict() -> None:
    t = np.arange(1, M + 1, dtype=float)
    t_star = np.arange(M + 1, M + H + 1, dtype=float)
    y = force(M)
    v, ls, p, n = grains.GaussianProcess(**START).fit(t, y).hyperparameters_.values()
    sk = GaussianProcessRegressor(sk_kernel(v, ls, p, n), optimizer=None)

    def sk_run():
        sk.fit(t[:, None], y)
        sk.predict(t_star[:, None], return_std=True)

    hp = dict(variance=v, length_scale=ls, periodicity=p, noise_level=n)
    sk_s = best_of(sk_run, 3)
    for engine, repeat in (("auto", 20), ("dense", 3)):
        gp = grains.GaussianProcess(**hp, engine=engine)

        def ours_run(gp=gp):
            gp.fit(t, y, optimize=False)
            gp.predict(t_star, return_std=True)

        row(f"fixed fit + predict 1000 (mean, std), M = 2000, {engine}", sk_s, best_of(ours_run, repeat))


def sklearn_loop_refit_times(f: np.ndarray, refits: int) -> list[float]:
    """The paper's loop written with scikit-learn: every stride M* a tuned refit on the last M
    samples, warm-started from the previous kernel, and the mean/std of the next M*. Times the
    first `refits` refits."""
    t = np.arange(1, M + 1, dtype=float)
    t_star = np.arange(M + 1, M + H + 1, dtype=float)
    kernel = sk_kernel(1.0, 1.0, PERIOD, 0.1)
    times = []
    for r in range(refits):
        n = M + r * H
        start = time.perf_counter()
        gp = GaussianProcessRegressor(kernel).fit(t[:, None], f[n - M : n])
        mu, sd = gp.predict(t_star[:, None], return_std=True)
        _z = (f[n : n + H] - mu) / sd
        times.append(time.perf_counter() - start)
        kernel = gp.kernel_
    return times


def hour_replay() -> float:
    n = 225_000
    f = force(n, seed=1)
    t_s, fx, fy = stream(f)
    refits = (n - M) // H + 1
    timed = 2
    sk_times = sklearn_loop_refit_times(f, timed)
    sk_total = float(np.mean(sk_times)) * refits
    det = grains.ProximityDetector(threshold=3.9, period_samples=PERIOD)
    ours, result = once(lambda: det.run(t_s, fx, fy))
    row(
        "one hour (225 000 samples), stride M* = 1000",
        sk_total,
        ours,
        f"scikit-learn: {timed} of {refits} refits timed ({', '.join(f'{x:.1f}' for x in sk_times)} s), "
        f"extrapolated; grains: {det.refits} refits, stop {result.stop_index}",
    )
    return sk_times[-1]


def stride_one(sk_warm_refit_s: float) -> None:
    n = int(5 * 60 * FS)  # five minutes
    f = force(n, seed=2)
    t_s, fx, fy = stream(f)
    det = grains.ProximityDetector(threshold=3.9, period_samples=PERIOD, stride=1)
    ours, result = once(lambda: det.run(t_s, fx, fy))
    row(
        "five minutes (18 750 samples), stride 1",
        sk_warm_refit_s * det.refits,
        ours,
        f"{det.refits} refits, {300.0 / ours:.1f}x faster than real time (a sample every "
        f"{1000 * ours / (n - M):.2f} ms after the first window, budget 16 ms); stop {result.stop_index}; "
        f"scikit-learn: its warm-started refit of the hour replay ({sk_warm_refit_s:.1f} s) x refits, extrapolated",
    )


def detection() -> None:
    """Stride 1 against stride M* on the same streams: alarm delay after the onset of a rise,
    false alarms before it, and the largest z on streams without one."""
    print("\ndetection, threshold z = 3.9, window 2000, horizon 1000, tuned refits:")
    print(f"{'stream (onset, rise, seed)':34s} {'stride 1000':>22s} {'stride 1':>22s}")
    # Onsets early in, in the middle of, and just before the end of a stride-1000 horizon
    # (its refits follow samples 2000, 3000, 4000).
    delays: dict[int, list[int]] = {1000: [], 1: []}
    seed = 10
    for onset in (3100, 3500, 3950):
        for slope in (2e-4, 4e-4, 8e-4):
            seed += 1
            t_s, fx, fy = stream(force(onset + 800, seed=seed, onset=onset, slope=slope))
            cells = []
            for stride in (1000, 1):
                r = grains.ProximityDetector(threshold=3.9, period_samples=PERIOD, stride=stride).run(t_s, fx, fy)
                if r.stop_index is None:
                    cells.append("no alarm")
                elif r.stop_index < onset:
                    cells.append(f"FALSE at {r.stop_index}")
                else:
                    delays[stride].append(r.stop_index - onset)
                    cells.append(f"+{r.stop_index - onset} samples ({(r.stop_index - onset) / FS:.2f} s)")
            print(f"{onset}, {slope:.0e} N/sample, {seed:<16d} {cells[0]:>22s} {cells[1]:>22s}", flush=True)
    for stride, d in delays.items():
        median, mean = np.median(d), np.mean(d)
        print(f"stride {stride}: {len(d)} of 9 detected, median delay {median:.0f} samples, mean {mean:.0f}")
    n = 4600
    t_s, fx, fy = stream(force(n, seed=20))
    cells = []
    for stride in (1000, 1):
        r = grains.ProximityDetector(threshold=3.9, period_samples=PERIOD, stride=stride).run(t_s, fx, fy)
        z = r.z[np.isfinite(r.z)]
        cells.append(f"max z {z.max():.2f}, rms {np.sqrt(np.mean(z**2)):.2f}")
    print(f"{'no rise, seed 20':34s} {cells[0]:>22s} {cells[1]:>22s}")


def main() -> None:
    print(f"period {PERIOD:.2f} samples; seconds (grains: best of repeats unless noted)")
    print(f"{'operation':52s} {'scikit-learn':>12s} {'grains':>12s} {'ratio':>11s}")
    fixed_fit_predict()
    tuned_fits()
    stride_one(hour_replay())
    detection()


if __name__ == "__main__":
    main()
