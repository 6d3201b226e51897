//! The fitted GP model behind `grains.GaussianProcess` (which holds the estimator API).

use crate::conv::{array_1d, count, vec_1d};
use crate::errors::{invalid_input, IntoPy};
use grains_core::gp::{Engine, FittedGp, GpConfig};
use grains_core::kernel::{Bounds, Hyper};
use grains_core::optimize::Options;
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyTuple;

pub fn engine(name: &str) -> PyResult<Engine> {
    match name {
        "auto" => Ok(Engine::Auto),
        "dense" => Ok(Engine::Dense),
        "features" => Ok(Engine::Features),
        other => Err(invalid_input(format!("engine must be 'auto', 'dense' or 'features', got {other:?}"))),
    }
}

fn hyper(theta_natural: [f64; 4]) -> PyResult<Hyper> {
    let h = Hyper::from_array(theta_natural);
    h.validate().py()?;
    Ok(h)
}

/// A Gaussian process fitted to one data set (private; use ``grains.GaussianProcess``).
#[pyclass(name = "FittedGp", module = "grains._grains", frozen)]
pub struct PyFittedGp {
    inner: FittedGp,
    engine: Engine,
}

#[pymethods]
impl PyFittedGp {
    /// Fits on (t, y); ``hyper`` and the bounds are [variance, length_scale, periodicity,
    /// noise_level] in natural units. Releases the GIL while it works.
    #[staticmethod]
    #[pyo3(signature = (t, y, *, hyper, lower, upper, alpha, normalize_y, engine, optimize, max_iter))]
    #[allow(clippy::too_many_arguments)]
    fn fit(
        py: Python<'_>,
        t: &Bound<'_, PyAny>,
        y: &Bound<'_, PyAny>,
        hyper: [f64; 4],
        lower: [f64; 4],
        upper: [f64; 4],
        alpha: f64,
        normalize_y: bool,
        engine: &str,
        optimize: bool,
        max_iter: i64,
    ) -> PyResult<Self> {
        let (t, y) = (vec_1d(t, "t")?, vec_1d(y, "y")?);
        let engine = self::engine(engine)?;
        let cfg = GpConfig {
            hyper: self::hyper(hyper)?,
            bounds: Bounds { lower, upper },
            alpha,
            normalize_y,
            engine,
            options: Options { max_iter: count(max_iter, "max_iter")?, ..Options::default() },
        };
        let inner = py.detach(move || FittedGp::fit(&cfg, &t, &y, optimize, None)).py()?;
        Ok(Self { inner, engine })
    }

    /// Posterior mean (and standard deviation) at ``t_star``.
    #[pyo3(signature = (t_star, return_std = false))]
    fn predict<'py>(
        &self,
        py: Python<'py>,
        t_star: &Bound<'py, PyAny>,
        return_std: bool,
    ) -> PyResult<Bound<'py, PyAny>> {
        let ts = vec_1d(t_star, "t_star")?;
        let mut mean = vec![0.0; ts.len()];
        let mut std = if return_std { Some(vec![0.0; ts.len()]) } else { None };
        let inner = &self.inner;
        py.detach(|| inner.predict_into(&ts, &mut mean, std.as_deref_mut())).py()?;
        let mean = array_1d(py, mean);
        Ok(match std {
            Some(s) => PyTuple::new(py, [mean.into_any(), array_1d(py, s).into_any()])?.into_any(),
            None => mean.into_any(),
        })
    }

    /// LML (and gradient w.r.t. θ = log hyperparameters) of the training data at ``theta``.
    #[pyo3(signature = (theta, eval_gradient = false))]
    fn log_marginal_likelihood<'py>(
        &self,
        py: Python<'py>,
        theta: [f64; 4],
        eval_gradient: bool,
    ) -> PyResult<Bound<'py, PyAny>> {
        let h = Hyper::from_theta(theta).py()?;
        let (v, g) = self.inner.log_marginal_likelihood_at(&h, self.engine, eval_gradient).py()?;
        Ok(match g {
            Some(g) => {
                PyTuple::new(py, [v.into_pyobject(py)?.into_any(), PyArray1::from_slice(py, &g).into_any()])?.into_any()
            }
            None => v.into_pyobject(py)?.into_any(),
        })
    }

    /// Fitted [variance, length_scale, periodicity, noise_level].
    #[getter]
    fn hyper(&self) -> [f64; 4] {
        self.inner.hyper().to_array()
    }
    /// LML at the fitted hyperparameters.
    #[getter]
    fn log_marginal_likelihood_value(&self) -> f64 {
        self.inner.log_marginal_likelihood()
    }
    /// LML evaluations the optimiser used.
    #[getter]
    fn evaluations(&self) -> usize {
        self.inner.evaluations()
    }
    /// Jitter added to the diagonal to factor the kernel matrix (0.0 when none was needed).
    #[getter]
    fn jitter(&self) -> f64 {
        self.inner.jitter()
    }
    /// "features" or "dense": the engine that solved this fit.
    #[getter]
    fn engine_used(&self) -> &'static str {
        if self.inner.uses_features() {
            "features"
        } else {
            "dense"
        }
    }
}

/// The default bounds used when none are given: (1e-5, 1e5), and ±10 % around the period.
#[pyfunction]
pub fn default_bounds(periodicity: f64) -> PyResult<([f64; 4], [f64; 4])> {
    let b = Bounds::around_period(periodicity, 0.1).py()?;
    Ok((b.lower, b.upper))
}
