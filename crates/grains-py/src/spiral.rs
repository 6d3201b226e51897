//! `SpiralTrajectory`.

use crate::conv::{point, points_2d, Float, Int};
use crate::errors::IntoPy;
use crate::errors::{catch, guarded, internal_error};
use grains_core::spiral::{self, SpiralTrajectory};
use numpy::PyArray2;
use pyo3::prelude::*;

/// The spiral trajectory of the paper (eq:path_xi … eq:T_equation).
///
/// The probe circles with radius ``circle_radius_m`` (CR) around a centre that advances by
/// ``advance_m`` (AV) per loop from a start point towards an end point, at the speed
/// ``speed_fraction * max_speed_m_s`` (MV · V_max). ``loop_length_m`` is the arc length of one
/// loop (the limit of eq:path_length_one_spiral for H → ∞) and ``period_samples`` the force
/// period T of eq:T_equation in samples at ``sample_rate_hz``.
#[pyclass(name = "SpiralTrajectory", module = "grains._grains", frozen)]
pub struct PySpiral {
    pub inner: SpiralTrajectory,
}

#[pymethods]
impl PySpiral {
    #[new]
    #[pyo3(signature = (*, circle_radius_m, advance_m, speed_fraction, max_speed_m_s = Float(spiral::DEFAULT_MAX_SPEED_M_S), sample_rate_hz = Float(spiral::DEFAULT_SAMPLE_RATE_HZ)))]
    fn new(
        circle_radius_m: Float,
        advance_m: Float,
        speed_fraction: Float,
        max_speed_m_s: Float,
        sample_rate_hz: Float,
    ) -> PyResult<Self> {
        let [cr, av, mv, vmax, fs] =
            [circle_radius_m, advance_m, speed_fraction, max_speed_m_s, sample_rate_hz].map(|v| v.0);
        Ok(Self { inner: SpiralTrajectory::new(cr, av, mv, vmax, fs).py()? })
    }

    /// Circle radius CR, m.
    #[getter]
    fn circle_radius_m(&self) -> f64 {
        self.inner.circle_radius_m()
    }
    /// Advance per loop AV, m.
    #[getter]
    fn advance_m(&self) -> f64 {
        self.inner.advance_m()
    }
    /// Speed fraction MV.
    #[getter]
    fn speed_fraction(&self) -> f64 {
        self.inner.speed_fraction()
    }
    /// Maximum speed V_max, m/s.
    #[getter]
    fn max_speed_m_s(&self) -> f64 {
        self.inner.max_speed_m_s()
    }
    /// Sample rate f_s, Hz.
    #[getter]
    fn sample_rate_hz(&self) -> f64 {
        self.inner.sample_rate_hz()
    }
    /// Probe speed MV · V_max, m/s.
    #[getter]
    fn speed_m_s(&self) -> f64 {
        self.inner.speed_m_s()
    }
    /// Arc length of one loop l_p, m.
    #[getter]
    fn loop_length_m(&self) -> f64 {
        self.inner.loop_length_m()
    }
    /// Force period T = l_p / (V_max · MV) · f_s, samples (a float).
    #[getter]
    fn period_samples(&self) -> f64 {
        self.inner.period_samples()
    }

    /// eq:path_length_one_spiral: the chord sum of one loop cut into ``points_per_loop`` segments.
    fn discrete_loop_length_m(&self, points_per_loop: Int) -> PyResult<f64> {
        let n = points_per_loop.count("points_per_loop")?;
        guarded(|| self.inner.discrete_loop_length_m(n).py())
    }

    /// Waypoints of eq:path_xi with ``points_per_loop`` segments per loop, an (N, 2) array.
    ///
    /// The path starts at ``start_xy`` and ends once the circle centre has advanced by
    /// ``|end_xy - start_xy|``; it ends exactly at ``end_xy`` when that distance is a whole
    /// number of advances.
    fn waypoints<'py>(
        &self,
        py: Python<'py>,
        start_xy: &Bound<'py, PyAny>,
        end_xy: &Bound<'py, PyAny>,
        points_per_loop: Int,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let wp = self
            .inner
            .waypoints(
                point(start_xy, "start_xy")?,
                point(end_xy, "end_xy")?,
                points_per_loop.count("points_per_loop")?,
            )
            .py()?;
        points_2d(py, &wp)
    }

    /// The probe position at every sample instant, moving along the path at constant speed,
    /// an (N, 2) array: the stream an arm or the test bed follows.
    fn sample_positions<'py>(
        &self,
        py: Python<'py>,
        start_xy: &Bound<'py, PyAny>,
        end_xy: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let (s, e) = (point(start_xy, "start_xy")?, point(end_xy, "end_xy")?);
        let inner = self.inner.clone();
        let pos = py.detach(move || catch(|| inner.sample_positions(s, e))).map_err(internal_error)?.py()?;
        points_2d(py, &pos)
    }

    fn __repr__(&self) -> String {
        let s = &self.inner;
        format!(
            "SpiralTrajectory(circle_radius_m={}, advance_m={}, speed_fraction={}, max_speed_m_s={}, sample_rate_hz={})",
            s.circle_radius_m(),
            s.advance_m(),
            s.speed_fraction(),
            s.max_speed_m_s(),
            s.sample_rate_hz()
        )
    }
}
