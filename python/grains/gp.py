"""``GaussianProcess``: exact GP regression with the ESS + White kernel, scikit-learn style.

The model is the same as scikit-learn's::

    GaussianProcessRegressor(
        ConstantKernel(variance) * ExpSineSquared(length_scale, periodicity)
        + WhiteKernel(noise_level), alpha=alpha, normalize_y=normalize_y)

so results can be compared number for number, but it is solved in Rust: by a Cholesky of the
full matrix (``engine="dense"``, O(M^3)), or by the exact Fourier-Bessel (spectral) factorisation
of the periodic kernel (``engine="features"``): 2J+1 features, J from the length scale so that
the dropped tail of the series is below 1e-16 of the variance, solved with the Woodbury identity.
On evenly spaced inputs (the detector's 1..M) its products have closed forms and a likelihood
evaluation costs O(J^3 + M J); on other inputs O(M J^2). ``"auto"`` picks the cheaper one.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from grains import _grains
from grains._errors import InvalidInputError, NotFittedError

__all__ = ["GaussianProcess"]


class GaussianProcess:
    """Exact Gaussian-process regression, kernel ``variance * ESS(length_scale, periodicity) +
    White(noise_level)``, zero prior mean (eq:def_GP).

    Parameters follow scikit-learn's estimator rules: keyword-only, stored by ``__init__``,
    checked by :meth:`fit`. ``periodicity_bounds`` defaults to ±10 % around ``periodicity``
    (scikit-learn's wide default lets the optimiser jump to 2T or T/3); the other bounds
    default to scikit-learn's ``(1e-5, 1e5)``. ``alpha`` is added to the training diagonal as
    in scikit-learn. ``engine`` is ``"auto"``, ``"dense"`` or ``"features"``. ``periodicity``
    (in samples on the detector's grid) is needed by :meth:`fit`; an unfitted instance with
    ``periodicity=None`` is the GP-settings template a :class:`grains.ProximityDetector` takes
    as ``gp`` (the detector sets the period from its ``period_samples``). ``time_budget_s``
    bounds the wall time of one tuned :meth:`fit` (default 60 s; None for none): over it the
    fit stops and raises :class:`grains.NumericalError`, so no call can hold a script for
    hours. (The spectral engine fits a detector's window in milliseconds; a dense tuned fit of
    2000 points can take a minute.) Ctrl-C interrupts a tuned fit with ``KeyboardInterrupt``
    when :meth:`fit` runs in the main thread (Python delivers signals there only).
    A detector uses its own ``refit_budget_s`` instead.

    Fitted attributes: ``theta_`` (log of [variance, length_scale, periodicity, noise_level],
    scikit-learn's order), ``hyperparameters_`` (a dict in natural units),
    ``log_marginal_likelihood_value_``, ``n_evaluations_``, ``engine_`` (the engine used) and
    ``jitter_`` (added to the diagonal when the kernel matrix needed it to factor; 0.0 if not).
    """

    def __init__(
        self,
        *,
        periodicity: float | None = None,
        variance: float = 1.0,
        length_scale: float = 1.0,
        noise_level: float = 1.0,
        periodicity_bounds: Sequence[float] | None = None,
        variance_bounds: Sequence[float] | None = None,
        length_scale_bounds: Sequence[float] | None = None,
        noise_level_bounds: Sequence[float] | None = None,
        alpha: float = _grains.DEFAULT_ALPHA,
        normalize_y: bool = False,
        engine: str = "auto",
        max_iter: int = 200,
        time_budget_s: float | None = 60.0,
    ) -> None:
        self.periodicity = periodicity
        self.variance = variance
        self.length_scale = length_scale
        self.noise_level = noise_level
        self.periodicity_bounds = periodicity_bounds
        self.variance_bounds = variance_bounds
        self.length_scale_bounds = length_scale_bounds
        self.noise_level_bounds = noise_level_bounds
        self.alpha = alpha
        self.normalize_y = normalize_y
        self.engine = engine
        self.max_iter = max_iter
        self.time_budget_s = time_budget_s

    _PARAMS = (
        "periodicity",
        "variance",
        "length_scale",
        "noise_level",
        "periodicity_bounds",
        "variance_bounds",
        "length_scale_bounds",
        "noise_level_bounds",
        "alpha",
        "normalize_y",
        "engine",
        "max_iter",
        "time_budget_s",
    )

    def get_params(self, deep: bool = True) -> dict[str, Any]:
        """The constructor's parameters, as scikit-learn's ``get_params``."""
        return {name: getattr(self, name) for name in self._PARAMS}

    def set_params(self, **params: Any) -> GaussianProcess:
        """Sets constructor parameters; returns self."""
        for name, value in params.items():
            if name not in self._PARAMS:
                raise InvalidInputError(f"unknown parameter {name!r}; valid: {', '.join(self._PARAMS)}")
            setattr(self, name, value)
        return self

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={getattr(self, k)!r}" for k in self._PARAMS)
        return f"GaussianProcess({args})"

    def fit(self, t: ArrayLike, y: ArrayLike, optimize: bool = True) -> GaussianProcess:
        """Fits on inputs ``t`` (1-D) and targets ``y``; with ``optimize`` the hyperparameters
        maximise the log marginal likelihood within the bounds, starting from the constructor's
        values (one start, as scikit-learn with ``n_restarts_optimizer=0``). Returns self."""
        # The settings cross into the core in one place: the shim reads this object's
        # constructor parameters (the detector reads its ``gp`` template the same way).
        self._model = _grains.FittedGp.fit(t, y, gp=self, optimize=bool(optimize))
        h = self._model.hyper
        self.theta_: NDArray[np.float64] = np.log(np.asarray(h, dtype=np.float64))
        self.hyperparameters_ = dict(zip(("variance", "length_scale", "periodicity", "noise_level"), h, strict=True))
        self.log_marginal_likelihood_value_: float = self._model.log_marginal_likelihood_value
        self.n_evaluations_: int = self._model.evaluations
        self.engine_: str = self._model.engine_used
        self.jitter_: float = self._model.jitter
        return self

    def _fitted(self) -> Any:
        model = getattr(self, "_model", None)
        if model is None:
            raise NotFittedError("this GaussianProcess is not fitted yet; call fit(t, y) first")
        return model

    def predict(
        self, t_star: ArrayLike, return_std: bool = False
    ) -> NDArray[np.float64] | tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Posterior mean at ``t_star``, and with ``return_std`` the standard deviation, which
        includes the white-noise level (as scikit-learn's)."""
        return self._fitted().predict(t_star, return_std=return_std)

    def log_marginal_likelihood(
        self, theta: ArrayLike | None = None, eval_gradient: bool = False
    ) -> float | tuple[float, NDArray[np.float64]]:
        """The log marginal likelihood of the training data at ``theta`` (log hyperparameters in
        scikit-learn's order), and with ``eval_gradient`` its gradient with respect to theta.
        Without ``theta``: the fitted value."""
        model = self._fitted()
        if theta is None:
            if eval_gradient:
                theta = self.theta_
            else:
                return self.log_marginal_likelihood_value_
        try:
            th = np.asarray(theta, dtype=np.float64)
        except (ValueError, OverflowError):  # a string, a ragged list, 10**400 (a wrong type stays TypeError)
            raise InvalidInputError(f"theta must be 4 numbers, got {theta!r:.80}") from None
        if th.shape != (4,):
            raise InvalidInputError(
                "theta must hold 4 log-hyperparameters [variance, length_scale, periodicity, noise_level], "
                f"got shape {th.shape}"
            )
        return model.log_marginal_likelihood([float(v) for v in th], eval_gradient=eval_gradient)
