"""GRAINS' GP against scikit-learn's on the same data, in the same run (M = 2000).

Run: ``./dev bench`` (or ``python benchmarks/gp_vs_sklearn.py`` in the venv). Prints seconds
per operation; scikit-learn's tuned fit takes tens of seconds here and is timed once.
"""

from __future__ import annotations

import time

import numpy as np
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import ConstantKernel, ExpSineSquared, WhiteKernel

import grains

PERIOD = grains.SpiralTrajectory(circle_radius_m=0.02, advance_m=0.01, speed_fraction=0.2).period_samples
M, H = 2000, 1000


def data(offset: int = 0) -> tuple[np.ndarray, np.ndarray]:
    i = np.arange(offset, offset + M)
    phase = 2 * np.pi * i / PERIOD
    rng = np.random.default_rng(0)
    y = 1.2 + 0.25 * np.sin(phase) + 0.08 * np.cos(2 * phase + 0.7) + 0.03 * rng.standard_normal(M)
    return np.arange(1, M + 1, dtype=float), y


def best_of(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def main() -> None:
    t, y = data()
    t_star = np.arange(M + 1, M + H + 1, dtype=float)
    start = dict(variance=1.0, length_scale=1.0, periodicity=PERIOD, noise_level=0.1)
    bounds = (PERIOD * 0.9, PERIOD * 1.1)

    def sk_kernel(v, ls, p, n):
        return ConstantKernel(v, (1e-5, 1e5)) * ExpSineSquared(ls, p, (1e-5, 1e5), bounds) + WhiteKernel(n, (1e-5, 1e5))

    rows = []
    t0 = time.perf_counter()
    sk_tuned = GaussianProcessRegressor(sk_kernel(1.0, 1.0, PERIOD, 0.1)).fit(t[:, None], y)
    rows.append(("tuned fit, cold start", time.perf_counter() - t0, None))
    v, ls, p, n = np.exp(sk_tuned.kernel_.theta)
    hp = dict(variance=v, length_scale=ls, periodicity=p, noise_level=n)

    ours_tuned = grains.GaussianProcess(**start)
    rows[-1] = (rows[-1][0], rows[-1][1], best_of(lambda: ours_tuned.fit(t, y), 3))
    sk_fixed = GaussianProcessRegressor(sk_kernel(v, ls, p, n), optimizer=None)
    dense = grains.GaussianProcess(**hp, engine="dense")
    feat = grains.GaussianProcess(**hp, engine="features")
    rows.append(
        (
            "fit, fixed hyperparameters (dense)",
            best_of(lambda: sk_fixed.fit(t[:, None], y), 3),
            best_of(lambda: dense.fit(t, y, optimize=False), 3),
        )
    )
    rows.append(("fit, fixed hyperparameters (features)", None, best_of(lambda: feat.fit(t, y, optimize=False), 5)))
    rows.append(
        (
            "predict mean+std of 1000 (dense)",
            best_of(lambda: sk_fixed.predict(t_star[:, None], return_std=True), 3),
            best_of(lambda: dense.predict(t_star, return_std=True), 3),
        )
    )
    rows.append(
        ("predict mean+std of 1000 (features)", None, best_of(lambda: feat.predict(t_star, return_std=True), 5))
    )
    theta = sk_fixed.kernel_.theta
    rows.append(
        (
            "LML + gradient, one evaluation",
            best_of(lambda: sk_fixed.log_marginal_likelihood(theta, eval_gradient=True), 3),
            best_of(lambda: feat.log_marginal_likelihood(theta, eval_gradient=True), 20),
        )
    )

    print(f"M = {M}, horizon = {H}, period = {PERIOD:.2f} samples; seconds (best of repeats; scikit-learn tuned: once)")
    print(f"{'operation':42s} {'scikit-learn':>14s} {'grains':>14s}")
    for name, sk, ours in rows:
        fmt = lambda x: f"{x:14.5f}" if x is not None else f"{'-':>14s}"  # noqa: E731
        print(f"{name:42s} {fmt(sk)} {fmt(ours)}")
    print(
        f"optimum: scikit-learn LML {sk_tuned.log_marginal_likelihood_value_:.6f}, "
        f"grains {ours_tuned.log_marginal_likelihood_value_:.6f} "
        f"({ours_tuned.n_evaluations_} LML evaluations, engine {ours_tuned.engine_})"
    )
    rel = np.max(np.abs(np.exp(ours_tuned.theta_) / np.exp(sk_tuned.kernel_.theta) - 1))
    print(f"hyperparameters: largest relative difference {rel:.2e} (scikit-learn's default L-BFGS-B tolerances)")


if __name__ == "__main__":
    main()
