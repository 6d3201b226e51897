//! The PyO3 shim: `grains._grains`, private; users import `grains`.
//!
//! One pyclass wraps one core type; conversions live in `conv`, error mapping in `errors`.
#![allow(unsafe_code)] // pyo3's macros expand to unsafe blocks.

use pyo3::prelude::*;

mod conv;
mod detector;
mod errors;
mod filters;
mod gp;
mod spiral;
#[cfg(feature = "testbed")]
mod testbed;

#[pymodule]
fn _grains(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<spiral::PySpiral>()?;
    m.add_class::<gp::PyFittedGp>()?;
    m.add("DEFAULT_ALPHA", grains_core::gp::DEFAULT_ALPHA)?;
    m.add_class::<detector::PyDecision>()?;
    m.add_class::<detector::PyRunResult>()?;
    m.add_class::<detector::PyProximityDetector>()?;
    m.add_class::<detector::PyLiveDetector>()?;
    m.add_class::<detector::PyForceThresholdDetector>()?;
    filters::register(m)?;
    #[cfg(feature = "testbed")]
    testbed::register(m)?;
    Ok(())
}
