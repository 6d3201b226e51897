//! Core errors → Python exceptions. The exception classes live in `grains._errors` (pure
//! Python, so that `InvalidInputError` can derive from both `GrainsError` and `ValueError`).
//! `NotFittedError` is raised by the Python layer itself (no core error maps to it).

use grains_core::GrainsError;
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::PyType;

/// The exception classes, looked up once.
pub struct Classes {
    pub base: Py<PyType>,
    pub invalid_input: Py<PyType>,
    pub timestamp: Py<PyType>,
    pub numerical: Py<PyType>,
}

static CLASSES: PyOnceLock<Classes> = PyOnceLock::new();

pub fn classes(py: Python<'_>) -> PyResult<&Classes> {
    CLASSES.get_or_try_init(py, || {
        let m = py.import("grains._errors")?;
        let get = |name: &str| -> PyResult<Py<PyType>> { Ok(m.getattr(name)?.cast_into::<PyType>()?.unbind()) };
        Ok(Classes {
            base: get("GrainsError")?,
            invalid_input: get("InvalidInputError")?,
            timestamp: get("TimestampError")?,
            numerical: get("NumericalError")?,
        })
    })
}

fn raise(py: Python<'_>, pick: fn(&Classes) -> &Py<PyType>, msg: String) -> PyErr {
    match classes(py) {
        Ok(c) => PyErr::from_type(pick(c).bind(py).clone(), msg),
        Err(e) => e,
    }
}

/// An `InvalidInputError` (a `GrainsError` and a `ValueError`) with this message.
pub fn invalid_input(msg: impl Into<String>) -> PyErr {
    Python::attach(|py| raise(py, |c| &c.invalid_input, msg.into()))
}

/// The one conversion of core errors; exhaustive, so a new variant must be mapped here.
pub fn to_pyerr(e: GrainsError) -> PyErr {
    let msg = e.to_string();
    Python::attach(|py| match e {
        GrainsError::InvalidArgument { .. } | GrainsError::LengthMismatch { .. } | GrainsError::NonFinite { .. } => {
            raise(py, |c| &c.invalid_input, msg)
        }
        GrainsError::TimeNotIncreasing { .. } | GrainsError::SampleGap { .. } => raise(py, |c| &c.timestamp, msg),
        GrainsError::NotPositiveDefinite { .. } | GrainsError::NonFiniteObjective { .. } => {
            raise(py, |c| &c.numerical, msg)
        }
        GrainsError::RefitTooLate { .. } | GrainsError::OverBudget { .. } => raise(py, |c| &c.numerical, msg),
        GrainsError::UnstableWindow { .. } => raise(py, |c| &c.invalid_input, msg),
        GrainsError::Worker { .. } => raise(py, |c| &c.base, msg),
        GrainsError::Interrupted { .. } => pyo3::exceptions::PyKeyboardInterrupt::new_err(msg),
    })
}

/// `?`-friendly: `core_call().map_err(to_pyerr)?` reads as `core_call().py()?`.
pub trait IntoPy<T> {
    fn py(self) -> PyResult<T>;
}

impl<T> IntoPy<T> for Result<T, GrainsError> {
    fn py(self) -> PyResult<T> {
        self.map_err(to_pyerr)
    }
}

/// The message of a panic payload.
fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| (*s).to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "a panic without a message".into())
}

/// The last line of defence: runs `f`, turning a panic into its message (no Python needed, so
/// this can run with the GIL released and a lock held). [`internal_error`] makes it a
/// `NumericalError`.
pub fn catch<T>(f: impl FnOnce() -> T) -> Result<T, String> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)).map_err(|p| panic_message(&*p))
}

/// A `NumericalError` for a panic (a bug in GRAINS, never the user's input).
pub fn internal_error(msg: String) -> PyErr {
    Python::attach(|py| raise(py, |c| &c.numerical, format!("internal error, please report: {msg}")))
}

/// Runs core work at the boundary: a panic becomes a `NumericalError`, never a
/// `PanicException` (which `except Exception` does not catch).
pub fn guarded<T>(f: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    catch(f).unwrap_or_else(|m| Err(internal_error(m)))
}

/// The state of a pyclass used from several Python threads: each call takes the lock with the
/// GIL released, so concurrent calls serialize (never `Already borrowed`, never a torn state).
/// A panic inside a call (a bug) poisons it: every later call raises until `reset`.
pub struct Shared<T>(std::sync::Mutex<T>);

impl<T: Send> Shared<T> {
    pub fn new(t: T) -> Self {
        Self(std::sync::Mutex::new(t))
    }

    /// Runs `f` on the state with the GIL released; a panic is a `NumericalError`.
    pub fn with<R: Send>(&self, py: Python<'_>, f: impl FnOnce(&mut T) -> R + Send) -> PyResult<R> {
        let out = py.detach(|| match self.0.lock() {
            Ok(mut g) => catch(|| f(&mut g)).map_err(Some),
            Err(_) => Err(None),
        });
        out.map_err(|m| match m {
            Some(m) => internal_error(m),
            None => internal_error("an earlier call panicked; call reset() to start again".into()),
        })
    }

    /// Runs `f` on the state, clearing a poisoned lock first (for `reset`).
    pub fn with_cleared<R: Send>(&self, py: Python<'_>, f: impl FnOnce(&mut T) -> R + Send) -> PyResult<R> {
        self.0.clear_poison();
        self.with(py, f)
    }

    /// Reads the state (a getter; a poisoned state is still readable).
    pub fn read<R>(&self, f: impl FnOnce(&T) -> R) -> R {
        f(&self.0.lock().unwrap_or_else(std::sync::PoisonError::into_inner))
    }
}
