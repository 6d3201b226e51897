"""GaussianProcess against scikit-learn's GaussianProcessRegressor on the same data.

Tolerances (float64, same inputs): LML <= 1e-8 relative, gradient <= 1e-6 relative, mean <=
1e-8 x scale of y, std <= 1e-10; optimised hyperparameters <= 1e-5 relative from the same
start and bounds.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.optimize
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import ConstantKernel, ExpSineSquared, WhiteKernel

import grains
from conftest import periodic_force

# (M, true period, noise, initial length scale, initial period, seed)
CASES = [
    pytest.param(40, 9.3, 0.05, 0.5, 9.0, 1, id="short-M40-l0.5"),
    pytest.param(300, 43.9, 0.1, 0.3, 44.0, 2, id="M300-small-l0.3"),
    pytest.param(500, 61.0, 0.2, 5.0, 60.0, 3, id="M500-large-l5"),
    pytest.param(2000, 438.6, 0.1, 1.0, 438.6, 4, id="long-M2000-T439"),
]


def sk_kernel(variance, length_scale, periodicity, noise_level, p_bounds=None):
    p_bounds = p_bounds or (periodicity * 0.9, periodicity * 1.1)
    return ConstantKernel(variance, (1e-5, 1e5)) * ExpSineSquared(
        length_scale, periodicity, (1e-5, 1e5), p_bounds
    ) + WhiteKernel(noise_level, (1e-5, 1e5))


def tight_lbfgsb(obj_func, initial_theta, bounds):
    """scikit-learn's own optimiser (L-BFGS-B), run to convergence instead of its loose
    default tolerances, so that 'scikit-learn's optimum' is the optimum."""
    res = scipy.optimize.minimize(
        obj_func,
        initial_theta,
        method="L-BFGS-B",
        jac=True,
        bounds=bounds,
        options={"gtol": 1e-11, "ftol": 1e-16, "maxiter": 2000},
    )
    return res.x, res.fun


def assert_gradient_close(grad, ref):
    """Each component within 1e-6 relative (with a floor far below the gradient's scale)."""
    grad, ref = np.asarray(grad), np.asarray(ref)
    tol = 1e-6 * np.abs(ref) + 1e-12 * np.max(np.abs(ref))
    assert np.all(np.abs(grad - ref) <= tol), (grad, ref)


def rel(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-300))


@pytest.mark.parametrize("engine", ["dense", "features"])
@pytest.mark.parametrize(("m", "period", "noise", "l0", "p0", "seed"), CASES)
def test_fixed_hyperparameters_match_sklearn(engine, m, period, noise, l0, p0, seed):
    t, y = periodic_force(m, period, noise, seed)
    hp = dict(variance=2.0, length_scale=l0, periodicity=p0, noise_level=noise**2)
    sk = GaussianProcessRegressor(sk_kernel(2.0, l0, p0, noise**2), optimizer=None).fit(t[:, None], y)
    ours = grains.GaussianProcess(**hp, engine=engine).fit(t, y, optimize=False)

    theta = sk.kernel_.theta
    np.testing.assert_allclose(ours.theta_, theta, rtol=0, atol=1e-15)
    lml_sk, grad_sk = sk.log_marginal_likelihood(theta, eval_gradient=True)
    lml, grad = ours.log_marginal_likelihood(theta, eval_gradient=True)
    assert rel(lml, lml_sk) <= 1e-8
    assert rel(ours.log_marginal_likelihood_value_, sk.log_marginal_likelihood_value_) <= 1e-8
    assert_gradient_close(grad, grad_sk)

    # At another theta too (the gradient is not zero there).
    theta2 = theta + np.array([0.3, -0.2, 0.01, 0.5])
    l2_sk, g2_sk = sk.log_marginal_likelihood(theta2, eval_gradient=True)
    l2, g2 = ours.log_marginal_likelihood(theta2, eval_gradient=True)
    assert rel(l2, l2_sk) <= 1e-8
    assert_gradient_close(g2, g2_sk)

    t_star = np.concatenate([np.arange(m + 1, m + 1 + m // 2), [0.5, 7.25]])
    mu_sk, sd_sk = sk.predict(t_star[:, None], return_std=True)
    mu, sd = ours.predict(t_star, return_std=True)
    scale = np.max(np.abs(y))
    assert np.max(np.abs(mu - mu_sk)) <= 1e-8 * scale
    assert np.max(np.abs(sd - sd_sk)) <= 1e-10


@pytest.mark.parametrize("normalize_y", [False, True])
def test_normalize_y_has_sklearn_meaning(normalize_y):
    t, y = periodic_force(200, 25.0, 0.1, 7, offset=12.0)
    sk = GaussianProcessRegressor(sk_kernel(1.0, 1.0, 25.0, 0.01), optimizer=None, normalize_y=normalize_y).fit(
        t[:, None], y
    )
    ours = grains.GaussianProcess(
        periodicity=25.0, variance=1.0, length_scale=1.0, noise_level=0.01, normalize_y=normalize_y
    ).fit(t, y, optimize=False)
    assert rel(ours.log_marginal_likelihood_value_, sk.log_marginal_likelihood_value_) <= 1e-8
    t_star = np.arange(201, 260, dtype=float)
    mu_sk, sd_sk = sk.predict(t_star[:, None], return_std=True)
    mu, sd = ours.predict(t_star, return_std=True)
    assert np.max(np.abs(mu - mu_sk)) <= 1e-8 * np.max(np.abs(y))
    assert np.max(np.abs(sd - sd_sk)) <= 1e-10


@pytest.mark.parametrize(
    ("m", "period", "noise", "l0", "p0", "seed"),
    [*CASES[:3], pytest.param(*CASES[3].values, marks=pytest.mark.slow, id="long-M2000-T439")],
)
def test_optimised_hyperparameters_match_sklearn(m, period, noise, l0, p0, seed):
    t, y = periodic_force(m, period, noise, seed)
    start = dict(variance=1.0, length_scale=l0, periodicity=p0, noise_level=0.1)
    sk = GaussianProcessRegressor(sk_kernel(1.0, l0, p0, 0.1), optimizer=tight_lbfgsb).fit(t[:, None], y)
    ours = grains.GaussianProcess(**start).fit(t, y)
    hp_sk = np.exp(sk.kernel_.theta)
    hp = np.exp(ours.theta_)
    assert rel(hp, hp_sk) <= 1e-5, (hp, hp_sk)
    assert ours.log_marginal_likelihood_value_ >= sk.log_marginal_likelihood_value_ - 1e-8 * abs(
        sk.log_marginal_likelihood_value_
    )


def test_period_stays_within_its_default_bounds():
    t, y = periodic_force(400, 30.0, 0.3, 11)
    gp = grains.GaussianProcess(periodicity=40.0, variance=1.0, length_scale=1.0, noise_level=0.1).fit(t, y)
    # The data's period (30) is outside the ±10 % bounds [36, 44] of the start (40): the fit
    # presses against a bound and stops there, the upper one for this stream (measured: 44.0),
    # rather than staying at the start or leaving the bounds.
    assert gp.hyperparameters_["periodicity"] == pytest.approx(44.0, abs=1e-9)


def test_estimator_conventions():
    gp = grains.GaussianProcess(periodicity=10.0)
    assert gp.get_params()["periodicity"] == 10.0
    assert "GaussianProcess(periodicity=10.0" in repr(gp)
    with pytest.raises(grains.NotFittedError):
        gp.predict([1.0])
    t, y = periodic_force(50, 10.0, 0.1, 0)
    assert gp.fit(t, y) is gp
    assert gp.set_params(length_scale=2.0) is gp and gp.length_scale == 2.0
    assert gp.log_marginal_likelihood() == gp.log_marginal_likelihood_value_


@pytest.mark.parametrize("seed", range(12))
def test_spectral_engine_matches_sklearn_on_random_hyperparameters(seed):
    rng = np.random.default_rng(1000 + seed)
    m = int(rng.integers(60, 600))
    period = float(np.exp(rng.uniform(np.log(8.0), np.log(300.0))))
    t, y = periodic_force(m, period, 0.1, seed)
    hp = dict(
        variance=float(np.exp(rng.uniform(np.log(0.1), np.log(10.0)))),
        length_scale=float(np.exp(rng.uniform(np.log(0.3), np.log(5.0)))),
        periodicity=period * float(rng.uniform(0.95, 1.05)),
        noise_level=float(np.exp(rng.uniform(np.log(1e-3), np.log(0.5)))),
    )
    sk = GaussianProcessRegressor(sk_kernel(**hp), optimizer=None).fit(t[:, None], y)
    ours = grains.GaussianProcess(**hp, engine="features").fit(t, y, optimize=False)
    assert ours.engine_ == "features"
    theta = sk.kernel_.theta + rng.normal(0.0, 0.2, 4) * np.array([1.0, 1.0, 0.02, 1.0])
    lml_sk, grad_sk = sk.log_marginal_likelihood(theta, eval_gradient=True)
    lml, grad = ours.log_marginal_likelihood(theta, eval_gradient=True)
    assert rel(lml, lml_sk) <= 1e-8
    assert_gradient_close(grad, grad_sk)
    t_star = np.arange(m + 1, m + 200, dtype=float)
    mu_sk, sd_sk = sk.predict(t_star[:, None], return_std=True)
    mu, sd = ours.predict(t_star, return_std=True)
    assert np.max(np.abs(mu - mu_sk)) <= 1e-8 * np.max(np.abs(y))
    assert np.max(np.abs(sd - sd_sk)) <= 1e-10
