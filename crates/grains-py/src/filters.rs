//! Bindings of the preprocessing stages: `ButterworthLowPass` and `Zeroing`.
//!
//! One pyclass wraps one core type ([`filter::ButterworthLowPass`], [`filter::Zeroing`]);
//! the meaning checks (order, cutoff below Nyquist, `n_still` ≥ 1, finite samples) live in
//! the core constructors and methods.

use crate::conv::{self, Float, Int};
use crate::errors::{catch, internal_error, to_pyerr};
use grains_core::filter::{self, InitialState};
use grains_core::GrainsError;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::prelude::*;

/// Causal Butterworth low-pass filter, one sample at a time.
///
/// The design is ``scipy.signal.butter(order, cutoff_hz, btype="low", fs=sample_rate_hz,
/// output="sos")`` and the recursion is that of ``scipy.signal.sosfilt`` (direct form II
/// transposed per section), so ``filter(x)`` on a fresh filter equals ``sosfilt(sos, x)``.
///
/// Parameters
/// ----------
/// order : int
///     Filter order, 1 to 16.
/// cutoff_hz : float
///     The -3 dB frequency in Hz, ``0 < cutoff_hz < sample_rate_hz / 2``.
/// sample_rate_hz : float
///     Sample rate of the signal in Hz (the FT 300 streams at 62.5 Hz).
/// steady_state_start : bool, default False
///     Start (and restart after ``reset``) in the steady state for a constant input equal to
///     the first sample, as ``sosfilt(sos, x, zi=sosfilt_zi(sos) * x[0])``, so a biased
///     signal does not ring. Off by default: zero initial state, as ``sosfilt(sos, x)``.
///
/// Raises
/// ------
/// InvalidInputError
///     For an order outside 1..16, a cutoff not strictly between 0 and Nyquist, a
///     non-positive sample rate, or NaN/inf samples (the state is then left unchanged).
#[pyclass(name = "ButterworthLowPass", module = "grains._grains")]
pub struct PyButterworthLowPass {
    inner: filter::ButterworthLowPass,
}

#[pymethods]
impl PyButterworthLowPass {
    #[new]
    #[pyo3(signature = (*, order, cutoff_hz, sample_rate_hz, steady_state_start = false))]
    fn new(order: Int, cutoff_hz: Float, sample_rate_hz: Float, steady_state_start: bool) -> PyResult<Self> {
        let (order, cutoff_hz, sample_rate_hz) = (order.0, cutoff_hz.0, sample_rate_hz.0);
        let order = usize::try_from(order).map_err(|_| {
            to_pyerr(GrainsError::InvalidArgument {
                name: "order",
                reason: format!("must be between 1 and {}, got {order}", filter::MAX_ORDER),
            })
        })?;
        let initial = if steady_state_start { InitialState::SteadyState } else { InitialState::Zero };
        let inner = filter::ButterworthLowPass::new(order, cutoff_hz, sample_rate_hz)
            .map_err(to_pyerr)?
            .with_initial_state(initial);
        Ok(Self { inner })
    }

    /// The filter order.
    #[getter]
    fn order(&self) -> usize {
        self.inner.order()
    }

    /// The -3 dB frequency in Hz.
    #[getter]
    fn cutoff_hz(&self) -> f64 {
        self.inner.cutoff_hz()
    }

    /// The sample rate in Hz.
    #[getter]
    fn sample_rate_hz(&self) -> f64 {
        self.inner.sample_rate_hz()
    }

    /// Whether the filter starts in the steady state of its first sample.
    #[getter]
    fn steady_state_start(&self) -> bool {
        self.inner.filter_state().initial_state() == InitialState::SteadyState
    }

    /// The second-order sections, a new ``(n_sections, 6)`` float64 array in scipy's layout
    /// ``[b0, b1, b2, a0, a1, a2]`` per row.
    #[getter]
    fn sos<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let sections = self.inner.sos().sections();
        let flat: Vec<f64> = sections.iter().flatten().copied().collect();
        Array2::from_shape_vec((sections.len(), 6), flat).expect("n_sections × 6 elements").into_pyarray(py)
    }

    /// Samples processed since construction or the last ``reset``.
    #[getter]
    fn samples_seen(&self) -> usize {
        self.inner.filter_state().samples_seen()
    }

    /// The magnitude response at ``freq_hz`` (1 at DC, 1/sqrt(2) at ``cutoff_hz``).
    fn gain_at_hz(&self, freq_hz: Float) -> f64 {
        self.inner.gain_at_hz(freq_hz.0)
    }

    /// Filters one sample and returns the filtered value.
    fn process(&mut self, x: Float) -> PyResult<f64> {
        self.inner.process(x.0).map_err(to_pyerr)
    }

    /// Filters a 1-D array, continuing from the current state, and returns a new array.
    ///
    /// The same as calling ``process`` on each element. The input is checked first: with a
    /// NaN or inf anywhere nothing is filtered and the state is unchanged.
    fn filter<'py>(&mut self, py: Python<'py>, x: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let mut data = conv::vec_1d(x, "x")?;
        let inner = &mut self.inner;
        py.detach(|| catch(|| inner.filter_in_place(&mut data))).map_err(internal_error)?.map_err(to_pyerr)?;
        Ok(data.into_pyarray(py))
    }

    /// Forgets every sample: the next one starts from the initial state again.
    fn reset(&mut self) {
        self.inner.reset();
    }

    fn __repr__(&self) -> String {
        let start = if self.steady_state_start() { ", steady_state_start=True" } else { "" };
        format!(
            "ButterworthLowPass(order={}, cutoff_hz={:?}, sample_rate_hz={:?}{start})",
            self.inner.order(),
            self.inner.cutoff_hz(),
            self.inner.sample_rate_hz()
        )
    }
}

/// Zeroing of (fx, fy) against a still period.
///
/// The first ``n_still`` samples (the probe at rest) are averaged per channel; that offset is
/// subtracted from every later sample.
///
/// Parameters
/// ----------
/// n_still : int
///     Length of the still period in samples, at least 1.
///
/// Raises
/// ------
/// InvalidInputError
///     For ``n_still < 1`` or a NaN/inf sample (the stage is then left unchanged).
#[pyclass(name = "Zeroing", module = "grains._grains")]
pub struct PyZeroing {
    inner: filter::Zeroing<2>,
}

#[pymethods]
impl PyZeroing {
    #[new]
    #[pyo3(signature = (*, n_still))]
    fn new(n_still: Int) -> PyResult<Self> {
        let n_still = n_still.0;
        let n_still = usize::try_from(n_still).map_err(|_| {
            to_pyerr(GrainsError::InvalidArgument {
                name: "n_still",
                reason: format!("must be at least 1 sample, got {n_still}"),
            })
        })?;
        let inner = filter::Zeroing::new(n_still).map_err(to_pyerr)?;
        Ok(Self { inner })
    }

    /// Length of the still period in samples.
    #[getter]
    fn n_still(&self) -> usize {
        self.inner.n_still()
    }

    /// The (fx, fy) offset in N once the still period is over, else None.
    #[getter]
    fn offset(&self) -> Option<(f64, f64)> {
        self.inner.offset().map(|[x, y]| (x, y))
    }

    /// Whether the still period is over.
    #[getter]
    fn is_ready(&self) -> bool {
        self.inner.is_ready()
    }

    /// Still samples yet to come before output starts.
    #[getter]
    fn remaining_still(&self) -> usize {
        self.inner.remaining_still()
    }

    /// Takes one sample: None during the still period, else ``(fx - offset_x, fy - offset_y)``.
    fn push(&mut self, fx: Float, fy: Float) -> PyResult<Option<(f64, f64)>> {
        let out = self.inner.push([fx.0, fy.0]).map_err(to_pyerr)?;
        Ok(out.map(|[x, y]| (x, y)))
    }

    /// Forgets the offset: a new still period starts with the next sample.
    fn reset(&mut self) {
        self.inner.reset();
    }

    fn __repr__(&self) -> String {
        format!("Zeroing(n_still={})", self.inner.n_still())
    }
}

/// The F/T preprocessing of the paper's set-up: zeroing against a still period, then a causal
/// Butterworth low-pass on each of fx and fy.
///
/// Give it to :class:`ProximityDetector` (``preprocess=``) to have the detector apply it to
/// every sample (the detector takes a copy of its current state), or ``push`` samples through
/// it yourself.
///
/// Parameters
/// ----------
/// n_still : int
///     Length of the still period in samples (the probe at rest), at least 1.
/// order : int
///     Low-pass order, 1 to 16.
/// cutoff_hz : float
///     Low-pass -3 dB frequency, ``0 < cutoff_hz < sample_rate_hz / 2``.
/// sample_rate_hz : float, default 62.5
///     Sample rate of the stream.
#[pyclass(name = "ForcePipeline", module = "grains._grains")]
pub struct PyForcePipeline {
    pub inner: filter::ForcePipeline,
    settings: (usize, usize, f64, f64),
}

#[pymethods]
impl PyForcePipeline {
    #[new]
    #[pyo3(
        signature = (*, n_still, order, cutoff_hz, sample_rate_hz = Float(62.5)),
        text_signature = "(*, n_still, order, cutoff_hz, sample_rate_hz=62.5)"
    )]
    fn new(n_still: Int, order: Int, cutoff_hz: Float, sample_rate_hz: Float) -> PyResult<Self> {
        let (n_still, order) = (n_still.count("n_still")?, order.count("order")?);
        let (cutoff_hz, sample_rate_hz) = (cutoff_hz.0, sample_rate_hz.0);
        let inner = filter::ForcePipeline::force(n_still, order, cutoff_hz, sample_rate_hz).map_err(to_pyerr)?;
        Ok(Self { inner, settings: (n_still, order, cutoff_hz, sample_rate_hz) })
    }

    /// Takes one sample: None during the still period, else the zeroed, filtered (fx, fy).
    fn push(&mut self, fx: Float, fy: Float) -> PyResult<Option<(f64, f64)>> {
        self.inner.push_xy(fx.0, fy.0).map_err(to_pyerr)
    }

    /// Forgets the offset and the filter state.
    fn reset(&mut self) {
        filter::Stage::reset(&mut self.inner);
    }

    /// Whether the still period is over.
    #[getter]
    fn is_ready(&self) -> bool {
        self.inner.first.is_ready()
    }

    fn __repr__(&self) -> String {
        let (n, o, c, f) = self.settings;
        format!("ForcePipeline(n_still={n}, order={o}, cutoff_hz={c}, sample_rate_hz={f})")
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyButterworthLowPass>()?;
    m.add_class::<PyZeroing>()?;
    m.add_class::<PyForcePipeline>()?;
    Ok(())
}
