//! The fitted GP model behind `grains.GaussianProcess` (which holds the estimator API).

use crate::conv::{array_1d, count, pair, vec_1d};
use crate::errors::{catch, guarded, internal_error};
use crate::errors::{invalid_input, IntoPy};
use grains_core::gp::{Engine, FittedGp, GpConfig};
use grains_core::kernel::Hyper;
use grains_core::optimize::{with_cancel, Options};
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyTuple;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::time::Duration;

pub fn engine(name: &str) -> PyResult<Engine> {
    match name {
        "auto" => Ok(Engine::Auto),
        "dense" => Ok(Engine::Dense),
        "features" => Ok(Engine::Features),
        other => Err(invalid_input(format!("engine must be 'auto', 'dense' or 'features', got {other:?}"))),
    }
}

/// The names of the bounds a `grains.GaussianProcess` holds, in the core's hyperparameter order.
const BOUND_NAMES: [&str; 4] = ["variance_bounds", "length_scale_bounds", "periodicity_bounds", "noise_level_bounds"];

/// A setting of the GP-settings object; a missing one means it is no `grains.GaussianProcess`.
fn attr<'py>(obj: &Bound<'py, PyAny>, name: &str) -> PyResult<Bound<'py, PyAny>> {
    obj.getattr(name).map_err(|_| {
        invalid_input(format!(
            "the GP settings must be a grains.GaussianProcess (unfitted); {} has no `{name}`",
            repr(obj)
        ))
    })
}

fn number(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<f64> {
    let v = attr(obj, name)?;
    v.extract::<f64>().map_err(|_| invalid_input(format!("{name} must be a number, got {}", repr(&v))))
}

fn repr(v: &Bound<'_, PyAny>) -> String {
    v.repr().map(|r| r.to_string()).unwrap_or_else(|_| "?".into())
}

/// The one place where GP settings cross into the core: the constructor parameters of a
/// `grains.GaussianProcess` (scikit-learn style attributes: `variance`, `length_scale`,
/// `periodicity`, `noise_level`, the four `*_bounds`, `alpha`, `normalize_y`, `engine`,
/// `max_iter`) become a `GpConfig`. `period_samples` is the period the caller fixes (the
/// detector's; the object's `periodicity` must then be None or equal to it). `base` gives the
/// defaults for the bounds the object leaves None, from the initial hyperparameters.
pub fn gp_config(
    obj: &Bound<'_, PyAny>,
    period_samples: Option<f64>,
    base: impl FnOnce(Hyper) -> PyResult<GpConfig>,
) -> PyResult<GpConfig> {
    let own = attr(obj, "periodicity")?;
    let own = if own.is_none() { None } else { Some(number(obj, "periodicity")?) };
    let period = match (period_samples, own) {
        (Some(p), None) => p,
        (Some(p), Some(q)) if p == q => p,
        (Some(p), Some(q)) => {
            return Err(invalid_input(format!(
                "the gp's periodicity {q} differs from period_samples {p}; leave it None (the detector sets it)"
            )))
        }
        (None, Some(q)) => q,
        (None, None) => return Err(invalid_input("periodicity must be a number, got None")),
    };
    let hyper =
        Hyper::new(number(obj, "variance")?, number(obj, "length_scale")?, period, number(obj, "noise_level")?).py()?;
    let mut cfg = base(hyper)?;
    for (i, name) in BOUND_NAMES.iter().enumerate() {
        let b = attr(obj, name)?;
        if !b.is_none() {
            (cfg.bounds.lower[i], cfg.bounds.upper[i]) = pair(&b, name)?;
        }
    }
    cfg.alpha = number(obj, "alpha")?;
    let ny = attr(obj, "normalize_y")?;
    cfg.normalize_y =
        ny.extract::<bool>().map_err(|_| invalid_input(format!("normalize_y must be a bool, got {}", repr(&ny))))?;
    let e = attr(obj, "engine")?;
    let e: String = e.extract().map_err(|_| invalid_input(format!("engine must be a string, got {}", repr(&e))))?;
    cfg.engine = engine(&e)?;
    let mi = attr(obj, "max_iter")?;
    let mi: i64 = if mi.is_instance_of::<pyo3::types::PyBool>() {
        return Err(invalid_input(format!("max_iter must be an integer, got {}", repr(&mi))));
    } else {
        mi.extract().map_err(|_| invalid_input(format!("max_iter must be an integer, got {}", repr(&mi))))?
    };
    cfg.options = Options { max_iter: count(mi, "max_iter")?, ..cfg.options };
    // Optional: a settings object without it (made before it was kept) has no budget. The
    // detector replaces it with its own refit budget.
    if let Ok(b) = obj.getattr("time_budget_s") {
        cfg.options.time_budget_s = if b.is_none() {
            None
        } else {
            let v: f64 = b
                .extract()
                .map_err(|_| invalid_input(format!("time_budget_s must be a number or None, got {}", repr(&b))))?;
            if !(v.is_finite() && v > 0.0) {
                return Err(invalid_input(format!("time_budget_s must be > 0 and finite, got {v}")));
            }
            Some(v)
        };
    }
    Ok(cfg)
}

/// A tuned fit in a thread of its own, while this thread waits without the GIL and checks for
/// Ctrl-C every [`SIGNAL_POLL`]. On Ctrl-C it returns the `KeyboardInterrupt` at once and sets
/// the fit's cancel flag, so the fit stops before its next evaluation and its thread ends (one
/// evaluation is not interrupted; a dense one at a large M can take a while, its memory held
/// till then).
fn tuned_fit(
    py: Python<'_>,
    cfg: GpConfig,
    t: Vec<f64>,
    y: Vec<f64>,
) -> PyResult<Result<grains_core::Result<FittedGp>, String>> {
    let flag = Arc::new(AtomicBool::new(false));
    let worker_flag = Arc::clone(&flag);
    let (tx, rx) = mpsc::channel();
    std::thread::Builder::new()
        .name("grains-gp-fit".into())
        .spawn(move || {
            let r = with_cancel(worker_flag, || catch(|| FittedGp::fit(&cfg, &t, &y, true, None)));
            let _ = tx.send(r); // the caller has gone after a Ctrl-C: nobody to tell
        })
        .map_err(|e| internal_error(format!("could not start the fit's thread: {e}")))?;
    let mut rx = rx;
    loop {
        // The receiver moves into the GIL-free wait and back out (it is Send, not Sync).
        let (got, back) = py.detach(move || (rx.recv_timeout(SIGNAL_POLL), rx));
        rx = back;
        match got {
            Ok(r) => return Ok(r),
            Err(mpsc::RecvTimeoutError::Timeout) => {
                if let Err(e) = py.check_signals() {
                    flag.store(true, Ordering::Relaxed);
                    return Err(e);
                }
            }
            Err(mpsc::RecvTimeoutError::Disconnected) => {
                return Ok(Err("the fit's thread ended without a result".into()))
            }
        }
    }
}

/// How often a waiting fit checks for Ctrl-C.
const SIGNAL_POLL: Duration = Duration::from_millis(50);

/// A Gaussian process fitted to one data set (private; use ``grains.GaussianProcess``).
#[pyclass(name = "FittedGp", module = "grains._grains", frozen)]
pub struct PyFittedGp {
    inner: FittedGp,
    engine: Engine,
}

#[pymethods]
impl PyFittedGp {
    /// Fits on (t, y) with the settings of ``gp`` (a ``grains.GaussianProcess``: its
    /// constructor parameters, read by `gp_config`). Releases the GIL while it works; Ctrl-C
    /// interrupts a tuned fit (`KeyboardInterrupt`).
    #[staticmethod]
    #[pyo3(signature = (t, y, *, gp, optimize))]
    fn fit(
        py: Python<'_>,
        t: &Bound<'_, PyAny>,
        y: &Bound<'_, PyAny>,
        gp: &Bound<'_, PyAny>,
        optimize: bool,
    ) -> PyResult<Self> {
        let (t, y) = (vec_1d(t, "t")?, vec_1d(y, "y")?);
        let cfg = gp_config(gp, None, |h| GpConfig::new(h).py())?;
        let engine = cfg.engine;
        let inner = if optimize {
            tuned_fit(py, cfg, t, y)?
        } else {
            py.detach(move || catch(|| FittedGp::fit(&cfg, &t, &y, false, None)))
        };
        Ok(Self { inner: inner.map_err(internal_error)?.py()?, engine })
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
        py.detach(|| catch(|| inner.predict_into(&ts, &mut mean, std.as_deref_mut()))).map_err(internal_error)?.py()?;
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
        let (v, g) = guarded(|| self.inner.log_marginal_likelihood_at(&h, self.engine, eval_gradient).py())?;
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
