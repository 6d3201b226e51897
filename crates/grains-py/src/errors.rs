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
