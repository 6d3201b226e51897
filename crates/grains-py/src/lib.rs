//! The PyO3 shim: `grains._grains`, private; users import `grains`.
#![allow(unsafe_code)] // pyo3's macros expand to unsafe blocks.

use pyo3::prelude::*;

mod filters;
#[cfg(feature = "testbed")]
mod testbed;

#[pymodule]
fn _grains(m: &Bound<'_, PyModule>) -> PyResult<()> {
    filters::register(m)?;
    #[cfg(feature = "testbed")]
    testbed::register(m)?;
    Ok(())
}
