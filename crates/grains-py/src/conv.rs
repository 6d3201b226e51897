//! numpy ↔ core conversions and shape checks, in one place.

use crate::errors::invalid_input;
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyUntypedArrayMethods};
use pyo3::exceptions::PyOverflowError;
use pyo3::prelude::*;

/// Any 1-D array-like of numbers as a contiguous float64 vector (copied; the core owns its
/// data so that the GIL can be released while it works).
pub fn vec_1d(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec<f64>> {
    if let Ok(a) = obj.extract::<PyReadonlyArray1<'_, f64>>() {
        return Ok(a.as_array().to_vec());
    }
    let py = obj.py();
    let np = py.import("numpy")?;
    let arr = np
        .call_method1("asarray", (obj, "float64"))
        .map_err(|e| invalid_input(format!("`{name}`: expected a 1-D array of numbers ({e})")))?;
    let ndim: usize = arr.getattr("ndim")?.extract()?;
    if ndim != 1 {
        return Err(invalid_input(format!("`{name}`: expected a 1-D float64 array, got {ndim}-D")));
    }
    let a: PyReadonlyArray1<'_, f64> = arr.extract()?;
    Ok(a.as_array().to_vec())
}

/// A point (x, y) from any length-2 sequence.
pub fn point(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<[f64; 2]> {
    let v = vec_1d(obj, name)?;
    match v.as_slice() {
        [x, y] => Ok([*x, *y]),
        _ => Err(invalid_input(format!("`{name}`: expected a point (x, y), got {} values", v.len()))),
    }
}

/// A (low, high) bounds pair.
pub fn pair(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<(f64, f64)> {
    let v = vec_1d(obj, name)?;
    match v.as_slice() {
        [lo, hi] => Ok((*lo, *hi)),
        _ => Err(invalid_input(format!("`{name}`: expected a (low, high) pair, got {} values", v.len()))),
    }
}

/// A 1-D float64 numpy array that takes ownership of `v`.
pub fn array_1d<'py>(py: Python<'py>, v: Vec<f64>) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_vec(py, v)
}

/// An (N, 2) float64 numpy array of points.
pub fn points_2d<'py>(py: Python<'py>, pts: &[[f64; 2]]) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let flat: Vec<f64> = pts.iter().flat_map(|p| [p[0], p[1]]).collect();
    let a = PyArray1::from_vec(py, flat);
    let shaped = a.reshape([pts.len(), 2])?;
    debug_assert_eq!(shaped.shape(), [pts.len(), 2]);
    Ok(shaped)
}

/// A count argument taken as a Python int of any sign, so that a negative one is an
/// `InvalidInputError` (a `ValueError`) rather than pyo3's `OverflowError`.
pub fn count(v: i64, name: &str) -> PyResult<usize> {
    usize::try_from(v).map_err(|_| invalid_input(format!("`{name}` must be a non-negative count, got {v}")))
}

/// An integer argument: a Python int of any size. pyo3's `i64` raises `OverflowError` for an int
/// beyond ±2⁶³; this keeps `TypeError` for a non-int and makes an out-of-range int an
/// `InvalidInputError`, so that every value a user can pass is in the documented hierarchy.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Int(pub i64);

impl<'a, 'py> FromPyObject<'a, 'py> for Int {
    type Error = PyErr;

    fn extract(obj: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        match obj.extract::<i64>() {
            Ok(v) => Ok(Int(v)),
            Err(e) if e.is_instance_of::<PyOverflowError>(obj.py()) => {
                Err(invalid_input("an integer argument is out of range (beyond ±2^63)"))
            }
            Err(e) => Err(e),
        }
    }
}

impl Int {
    /// As a count ([`count`]).
    pub fn count(self, name: &str) -> PyResult<usize> {
        count(self.0, name)
    }
}

/// A float argument: pyo3's `f64` raises `OverflowError` for an int too large for a float
/// (10**400); this keeps `TypeError` for a non-number and makes that an `InvalidInputError`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Float(pub f64);

impl<'a, 'py> FromPyObject<'a, 'py> for Float {
    type Error = PyErr;

    fn extract(obj: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        match obj.extract::<f64>() {
            Ok(v) => Ok(Float(v)),
            Err(e) if e.is_instance_of::<PyOverflowError>(obj.py()) => {
                Err(invalid_input("a number argument is out of the range of a float"))
            }
            Err(e) => Err(e),
        }
    }
}
