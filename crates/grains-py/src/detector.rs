//! `ProximityDetector`, `ForceThresholdDetector`, and their `Decision` / `RunResult`.

use crate::conv::{array_1d, vec_1d, Float, Int};
use crate::errors::{guarded, invalid_input, IntoPy, Shared};
use crate::filters::PyForcePipeline;
use crate::gp::gp_config;
use grains_core::detector::{
    self, Decision, Detector, DetectorConfig, FitInfo, ForceThresholdDetector, ProximityDetector, RunResult,
};
use grains_core::live::LiveDetector;
use std::time::{Duration, Instant};

use grains_core::kernel::Hyper;

/// The detector's initial hyperparameters when it is given no `gp` (its period aside).
const DEFAULT_VARIANCE: f64 = 1.0;
const DEFAULT_LENGTH_SCALE: f64 = 1.0;
const DEFAULT_NOISE_LEVEL: f64 = 0.1;
/// The longest wait `LiveDetector.wait_idle` honours, s (a year; longer timeouts wait this long).
const MAX_WAIT_S: f64 = 365.0 * 24.0 * 3600.0;
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// The decision for one sample: ``state`` is ``"warming_up"``, ``"clear"`` or ``"proximity"``.
///
/// ``z``, ``mean`` and ``std`` are the z-score and the GP's predicted mean and standard
/// deviation of the force magnitude ``force_magnitude_n`` (NaN while warming up, and always for the
/// force-threshold baseline). ``alarm_index`` is the sample where the latched alarm was raised
/// and ``alarm_reason`` why: a detection (``"z_score"``, ``"force_limit"``, ``"force_drop"``) or
/// a fault (``"gap"``, ``"bad_sample"``, ``"dead_sensor"``, ``"stuck_sensor"``,
/// ``"unstable_window"``, ``"model_fault"``; then ``fault`` is True). A fault is a stop like any
/// other: ``state == "proximity"``, latched until ``reset()``.
#[pyclass(name = "Decision", module = "grains._grains", frozen)]
pub struct PyDecision {
    inner: Decision,
}

#[pymethods]
impl PyDecision {
    /// "warming_up", "clear" or "proximity".
    #[getter]
    fn state(&self) -> &'static str {
        self.inner.state.as_str()
    }
    /// Index of the sample in the stream.
    #[getter]
    fn index(&self) -> usize {
        self.inner.index
    }
    /// Force magnitude √(fx² + fy²), N.
    #[getter]
    fn force_magnitude_n(&self) -> f64 {
        self.inner.force_n
    }
    /// z-score (NaN where no prediction covers the sample).
    #[getter]
    fn z(&self) -> f64 {
        self.inner.z
    }
    /// Predicted mean force, N (NaN where none).
    #[getter]
    fn mean(&self) -> f64 {
        self.inner.mean
    }
    /// Predicted standard deviation, N (NaN where none).
    #[getter]
    fn std(&self) -> f64 {
        self.inner.std
    }
    /// The sample index of the latched alarm, or None.
    #[getter]
    fn alarm_index(&self) -> Option<usize> {
        self.inner.alarm.map(|a| a.0)
    }
    /// Why the latched stop was raised, or None: "z_score", "force_limit", "force_drop"
    /// (two-sided monitoring), or a fault: "gap", "bad_sample", "dead_sensor", "stuck_sensor",
    /// "unstable_window", "model_fault" (no model covered a sample: refits failed, or were over
    /// their budget, until the horizon ran out).
    #[getter]
    fn alarm_reason(&self) -> Option<&'static str> {
        self.inner.alarm.map(|a| a.1.as_str())
    }
    /// Whether the latched stop is a fault (of the sensor, the stream or the model) rather than a
    /// detection.
    #[getter]
    fn fault(&self) -> bool {
        self.inner.fault()
    }
    /// Whether a refit due at this sample failed (see ``ProximityDetector.last_refit_error``).
    #[getter]
    fn refit_failed(&self) -> bool {
        self.inner.refit_failed
    }
    fn __repr__(&self) -> String {
        let d = &self.inner;
        format!(
            "Decision(state={:?}, index={}, force_magnitude_n={:.4}, z={:.3}, mean={:.4}, std={:.4})",
            d.state.as_str(),
            d.index,
            d.force_n,
            d.z,
            d.mean,
            d.std
        )
    }
}

/// The result of replaying a stream: per-sample arrays and the stop sample.
#[pyclass(name = "RunResult", module = "grains._grains", frozen)]
pub struct PyRunResult {
    /// Force magnitude √(fx² + fy²) per sample, N.
    #[pyo3(get)]
    force_magnitude_n: Py<PyArray1<f64>>,
    #[pyo3(get)]
    z: Py<PyArray1<f64>>,
    #[pyo3(get)]
    mean: Py<PyArray1<f64>>,
    #[pyo3(get)]
    std: Py<PyArray1<f64>>,
    /// First alarm sample, or None.
    #[pyo3(get)]
    stop_index: Option<usize>,
    /// The reason of the first alarm (as ``Decision.alarm_reason``), or None.
    #[pyo3(get)]
    stop_reason: Option<&'static str>,
}

#[pymethods]
impl PyRunResult {
    fn __repr__(&self, py: Python<'_>) -> String {
        format!(
            "RunResult(samples={}, stop_index={:?}, stop_reason={:?})",
            self.z.bind(py).len().unwrap_or(0),
            self.stop_index,
            self.stop_reason
        )
    }
}

fn run_result(py: Python<'_>, r: RunResult) -> PyRunResult {
    PyRunResult {
        force_magnitude_n: array_1d(py, r.force_n).unbind(),
        z: array_1d(py, r.z).unbind(),
        mean: array_1d(py, r.mean).unbind(),
        std: array_1d(py, r.std).unbind(),
        stop_index: r.stop.map(|s| s.0),
        stop_reason: r.stop.map(|s| s.1.as_str()),
    }
}

fn run_any<D: Detector + Send>(
    py: Python<'_>,
    det: &Shared<D>,
    t_s: &Bound<'_, PyAny>,
    fx: &Bound<'_, PyAny>,
    fy: &Bound<'_, PyAny>,
) -> PyResult<PyRunResult> {
    let (t, x, y) = (vec_1d(t_s, "t_s")?, vec_1d(fx, "fx")?, vec_1d(fy, "fy")?);
    let r = det.with(py, |d| d.run(&t, &x, &y))?.py()?;
    Ok(run_result(py, r))
}

/// GRAINS: the streaming z-score proximity detector (eq:z_scores, eq:grains_eq).
///
/// Push one F/T sample at a time (time in s, horizontal force in N). After ``window`` (M)
/// samples a Gaussian process with the ESS + White kernel is fitted on them as inputs 1..M
/// and predicts the next ``horizon`` (M*) samples; every ``stride`` samples (default M*) it is
/// refitted on the latest M. A sample whose z-score reaches ``threshold`` (z̄) raises a
/// proximity alarm, latched until :meth:`reset`; so does a force magnitude at or above
/// ``force_limit_n`` (a hard limit independent of the GP; None turns it off).
///
/// ``period_samples`` is the trajectory's force period T in samples
/// (``SpiralTrajectory.period_samples``, ``Calibration.period_samples``); the optimiser keeps
/// the kernel's periodicity within ±10 % of it. ``window`` (M), ``horizon`` (M*) and ``stride``
/// are counts of samples. ``gp`` is an unfitted :class:`grains.GaussianProcess` holding the GP's
/// settings — the initial hyperparameters (or the fixed ones with ``optimize=False``), bounds,
/// ``alpha``, ``normalize_y``, ``engine``, ``max_iter`` — as a scikit-learn meta-estimator takes
/// its estimator; its ``periodicity`` is left None (the detector sets it to ``period_samples``)
/// and bounds it leaves None take the detector's defaults. Without ``gp``: variance 1,
/// length scale 1, noise level 0.1, the length scale bounded below by 0.2 (smaller ones model
/// noise, not a pattern, and make refits slow). Timestamps
/// must increase, with no gap above ``max_gap_s`` (None: no
/// /// check). No preprocessing is applied unless ``preprocess`` is a :class:`ForcePipeline`
/// (zeroing, then a low-pass per channel); samples of its still period are ``"warming_up"``
/// and do not enter the window. The hard force limit looks at the raw force.
///
/// Refits run inside ``push`` (≈ 2 ms tuned at M = 2000), in order, so ``push`` and ``run`` are
/// deterministic; ``stride=1`` refits after every sample (warm-started). For the robot loop wrap
/// the detector in :class:`LiveDetector`, whose refits never block ``push``.
///
/// Every fault is a latched stop: ``state == "proximity"`` with ``alarm_reason`` naming it and
/// ``fault`` True, until :meth:`reset` (there is no separate fault state, so anything that stops
/// on ``"proximity"`` stops on a fault). A rejected sample (non-finite, time not increasing, a gap
/// above ``max_gap_s``) still raises for that sample and changes nothing else, but once the
/// stream has begun it latches ``"bad_sample"`` or ``"gap"``, and every later push returns the
/// stop. Sensor health, on the raw samples: ``dead_samples`` (default 125, 2 s) identical (fx, fy)
/// readings in a row are ``"dead_sensor"``; a spread of |f| below ``stuck_spread_n`` (default
/// 0.01 N, a tenth of the FT 300's ≈ 0.1 N noise) over ``stuck_samples`` (default 125, 2 s)
/// samples is ``"stuck_sensor"``; a first window whose instability (a step or an outlier: the
/// deviation from a running median over one period, in robust standard deviations) exceeds
/// ``unstable_window_mads`` (default 10) is ``"unstable_window"`` and the detector does not arm
/// on it. None turns a check off. ``lead_in`` (default 0, the paper's detector) keeps that many
/// start-up samples (after a preprocessing's still period) out of the window: they are checked
/// and ``"warming_up"``, and the first window begins after them, so the ramp of a probe starting
/// from rest is not learnt as the pattern (:meth:`Calibration.detector` sets a tenth of T).
/// ``two_sided=True`` stops on z ≤ −z̄ as well
/// (``"force_drop"``). A tuned refit has ``refit_budget_s`` (default 10 s, far above a normal refit)
/// of wall time: over it the refit fails, the previous model stays and its horizon decides.
#[pyclass(name = "ProximityDetector", module = "grains._grains")]
pub struct PyProximityDetector {
    inner: Shared<ProximityDetector>,
}

// The signature below spells the core's defaults as literals so that Python shows them.
const _: () = assert!(detector::DEFAULT_WINDOW == 2000 && detector::DEFAULT_HORIZON == 1000);
const _: () = assert!(detector::DEFAULT_DEAD_SAMPLES == 125 && detector::DEFAULT_STUCK_SAMPLES == 125);

#[pymethods]
impl PyProximityDetector {
    #[new]
    #[pyo3(signature = (
        *, threshold, period_samples, window = Int(2000), horizon = Int(1000), stride = None, optimize = true, gp = None,
        max_gap_s = Some(Float(detector::DEFAULT_MAX_GAP_S)), force_limit_n = Some(Float(detector::DEFAULT_FORCE_LIMIT_N)),
        preprocess = None, dead_samples = Some(Int(125)), stuck_spread_n = Some(Float(detector::DEFAULT_STUCK_SPREAD_N)),
        stuck_samples = Int(125), unstable_window_mads = Some(Float(detector::DEFAULT_UNSTABLE_WINDOW_MADS)),
        lead_in = Int(0), two_sided = false, refit_budget_s = Some(Float(detector::DEFAULT_REFIT_BUDGET_S)),
    ), text_signature = "(*, threshold, period_samples, window=2000, horizon=1000, stride=None, optimize=True, \
        gp=None, max_gap_s=..., force_limit_n=..., preprocess=None, dead_samples=125, stuck_spread_n=..., \
        stuck_samples=125, unstable_window_mads=..., lead_in=0, two_sided=False, refit_budget_s=...)")]
    #[allow(clippy::too_many_arguments)]
    fn new(
        threshold: Float,
        period_samples: Float,
        window: Int,
        horizon: Int,
        stride: Option<Int>,
        optimize: bool,
        gp: Option<Bound<'_, PyAny>>,
        max_gap_s: Option<Float>,
        force_limit_n: Option<Float>,
        preprocess: Option<PyRef<'_, PyForcePipeline>>,
        dead_samples: Option<Int>,
        stuck_spread_n: Option<Float>,
        stuck_samples: Int,
        unstable_window_mads: Option<Float>,
        lead_in: Int,
        two_sided: bool,
        refit_budget_s: Option<Float>,
    ) -> PyResult<Self> {
        let (threshold, period_samples) = (threshold.0, period_samples.0);
        let (max_gap_s, force_limit_n) = (max_gap_s.map(|v| v.0), force_limit_n.map(|v| v.0));
        let detector_defaults = |h: Hyper| DetectorConfig::new(threshold, h).py();
        let gp = match gp {
            Some(obj) => gp_config(&obj, Some(period_samples), |h| Ok(detector_defaults(h)?.gp))?,
            None => {
                let h = Hyper::new(DEFAULT_VARIANCE, DEFAULT_LENGTH_SCALE, period_samples, DEFAULT_NOISE_LEVEL).py()?;
                detector_defaults(h)?.gp
            }
        };
        let (window, horizon) = (window.count("window")?, horizon.count("horizon")?);
        let stride = match stride {
            Some(s) => s.count("stride")?,
            None => horizon,
        };
        let dead_samples = dead_samples.map(|k| k.count("dead_samples")).transpose()?;
        let stuck_samples = stuck_samples.count("stuck_samples")?;
        let (stuck_spread_n, unstable_window_mads) = (stuck_spread_n.map(|v| v.0), unstable_window_mads.map(|v| v.0));
        let refit_budget_s = refit_budget_s.map(|v| v.0);
        let lead_in = lead_in.count("lead_in")?;
        let cfg = DetectorConfig {
            threshold,
            window,
            horizon,
            stride,
            optimize,
            gp,
            max_gap_s,
            force_limit_n,
            dead_samples,
            stuck_spread_n,
            stuck_samples,
            unstable_window_mads,
            lead_in,
            two_sided,
            refit_budget_s,
        };
        let mut inner = guarded(|| ProximityDetector::new(cfg).py())?;
        if let Some(p) = preprocess {
            inner = inner.with_preprocess(p.inner.clone());
        }
        Ok(Self { inner: Shared::new(inner) })
    }

    /// Scores one sample; returns a :class:`Decision`. A bad sample raises and changes nothing
    /// but the latched fault stop (once the stream has begun). Calls from several threads
    /// serialize.
    fn push(&self, py: Python<'_>, t_s: Float, fx: Float, fy: Float) -> PyResult<PyDecision> {
        let d = self.inner.with(py, |d| d.push(t_s.0, fx.0, fy.0))?.py()?;
        Ok(PyDecision { inner: d })
    }

    /// Replays whole arrays from a reset detector and returns a :class:`RunResult` with z,
    /// mean and std per sample (NaN where no prediction exists) and the stop index.
    fn run(
        &self,
        py: Python<'_>,
        t_s: &Bound<'_, PyAny>,
        fx: &Bound<'_, PyAny>,
        fy: &Bound<'_, PyAny>,
    ) -> PyResult<PyRunResult> {
        run_any(py, &self.inner, t_s, fx, fy)
    }

    /// Forgets every sample, model and alarm; the settings stay. The one way out of a stop.
    fn reset(&self, py: Python<'_>) -> PyResult<()> {
        self.inner.with_cleared(py, |d| d.reset())
    }

    /// z̄.
    #[getter]
    fn threshold(&self) -> f64 {
        self.inner.read(|d| d.config().threshold)
    }
    /// T, the force period in samples the detector was made for (the kernel's initial
    /// periodicity).
    #[getter]
    fn period_samples(&self) -> f64 {
        self.inner.read(|d| d.config().gp.hyper.periodicity)
    }
    /// M, the training window, samples.
    #[getter]
    fn window(&self) -> usize {
        self.inner.read(|d| d.config().window)
    }
    /// Start-up samples kept out of the first window.
    #[getter]
    fn lead_in(&self) -> usize {
        self.inner.read(|d| d.config().lead_in)
    }
    /// M*, the prediction horizon, samples.
    #[getter]
    fn horizon(&self) -> usize {
        self.inner.read(|d| d.config().horizon)
    }
    /// Samples between refits.
    #[getter]
    fn stride(&self) -> usize {
        self.inner.read(|d| d.config().stride)
    }
    /// Whether refits re-optimise the hyperparameters.
    #[getter]
    fn optimize(&self) -> bool {
        self.inner.read(|d| d.config().optimize)
    }
    /// Samples accepted since the last reset.
    #[getter]
    fn samples_seen(&self) -> usize {
        self.inner.read(|d| d.samples_seen())
    }
    /// Refits since the last reset.
    #[getter]
    fn refits(&self) -> usize {
        self.inner.read(|d| d.refits())
    }
    /// Sample index of the latched alarm, or None.
    #[getter]
    fn alarm_index(&self) -> Option<usize> {
        self.inner.read(|d| d.alarm().map(|a| a.0))
    }
    /// Why the last failed refit failed (kept until ``reset``), or None.
    #[getter]
    fn last_refit_error(&self) -> Option<String> {
        self.inner.read(|d| d.last_refit_error().map(|e| e.to_string()))
    }
    /// The last refit: a dict with ``at_sample``, ``variance``, ``length_scale``,
    /// ``periodicity``, ``noise_level``, ``log_marginal_likelihood``, ``evaluations``; or None.
    #[getter]
    fn last_fit<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        fit_info(py, self.inner.read(|d| d.last_fit()))
    }

    fn __repr__(&self) -> String {
        let c = self.inner.read(|d| *d.config());
        format!(
            "ProximityDetector(threshold={}, period_samples={}, window={}, horizon={}, stride={}, optimize={})",
            c.threshold,
            c.gp.hyper.periodicity,
            c.window,
            c.horizon,
            c.stride,
            if c.optimize { "True" } else { "False" }
        )
    }
}

fn fit_info(py: Python<'_>, info: Option<FitInfo>) -> PyResult<Option<Bound<'_, PyDict>>> {
    let Some(f) = info else { return Ok(None) };
    let d = PyDict::new(py);
    d.set_item("at_sample", f.at_sample)?;
    for (k, v) in grains_core::kernel::NAMES.iter().zip(f.hyper.to_array()) {
        d.set_item(*k, v)?;
    }
    d.set_item("log_marginal_likelihood", f.log_marginal_likelihood)?;
    d.set_item("evaluations", f.evaluations)?;
    Ok(Some(d))
}

// The default of `worker_nice` in the signature of `LiveDetector.__new__` (a literal, so that
// Python shows it) is the core's.
const _: () = assert!(grains_core::live::DEFAULT_WORKER_NICE == 10);

/// The live mode of a :class:`ProximityDetector`, for the robot loop: the same settings,
/// preprocessing, schedule and decisions, but refits run on a worker thread and ``push`` never
/// waits for one (it does O(1) work and allocates nothing).
///
/// A refit requested at sample n predicts samples n..n+horizon-1 while the current model covers
/// up to its own horizon, so the live mode needs ``stride < horizon`` (the detector's default
/// ``stride = horizon`` raises): the ``horizon - stride`` samples between them are the time a
/// refit has to arrive. If the model that should cover a sample has not arrived — the refit is
/// too slow, or it failed — ``push`` stops with ``alarm_reason == "model_fault"`` (a fail-safe
/// stop), never a guess. Before the first model arrives the samples are ``"warming_up"``, for at
/// most one horizon after the first window. Which model scores which sample depends on the
/// worker's speed, so replays of recorded data should use :class:`ProximityDetector` (refits in
/// order, deterministic); :meth:`wait_idle` after every push makes the two agree exactly.
#[pyclass(name = "LiveDetector", module = "grains._grains")]
pub struct PyLiveDetector {
    inner: Shared<LiveDetector>,
}

#[pymethods]
impl PyLiveDetector {
    /// Takes the settings and preprocessing of ``detector`` (not its stream state). The refit
    /// worker runs ``worker_nice`` nice levels (0..19) below the thread that creates the
    /// detector (or calls ``reset``), under the normal policy even when that thread has a
    /// real-time one, so that a refit gives way to the loop on a busy core (Linux; elsewhere
    /// ignored).
    #[new]
    #[pyo3(signature = (detector, *, worker_nice = 10))] // DEFAULT_WORKER_NICE, checked above the class
    fn new(detector: &Bound<'_, PyAny>, worker_nice: i32) -> PyResult<Self> {
        let det = detector.cast::<PyProximityDetector>().map_err(|_| {
            let got = detector.get_type().name().map(|n| n.to_string()).unwrap_or_else(|_| "?".into());
            invalid_input(format!("`detector` must be a grains.ProximityDetector, got {got}"))
        })?;
        // One worker, started at its nice level (not a default one replaced by a second).
        let live = det
            .borrow()
            .inner
            .read(|d| guarded(|| LiveDetector::from_detector_with_worker_nice(d, worker_nice).py()))?;
        Ok(Self { inner: Shared::new(live) })
    }

    /// How many nice levels below the thread that started it the refit worker runs.
    #[getter]
    fn worker_nice(&self) -> i32 {
        self.inner.read(|d| d.worker_nice())
    }

    /// The refit worker's nice value once it has set it (Linux), else None.
    #[getter]
    fn worker_nice_value(&self) -> Option<i32> {
        self.inner.read(|d| d.worker_nice_value())
    }

    /// Scores one sample; returns a :class:`Decision`. Never waits for a refit. A bad sample
    /// raises and changes nothing but the latched fault stop (once the stream has begun).
    fn push(&self, py: Python<'_>, t_s: Float, fx: Float, fy: Float) -> PyResult<PyDecision> {
        Ok(PyDecision { inner: self.inner.with(py, |d| d.push(t_s.0, fx.0, fy.0))?.py()? })
    }

    /// Blocks until every refit requested so far has been published (at most ``timeout_s``
    /// seconds); returns whether it finished. The next ``push`` takes the model in. For tests
    /// and paced replays, not for the robot loop. A timeout above a year is taken as a year.
    /// Other threads' calls go on meanwhile (the wait takes the lock only to look, every half
    /// millisecond), and Ctrl-C interrupts it (``KeyboardInterrupt``).
    #[pyo3(signature = (timeout_s = Float(10.0)), text_signature = "($self, timeout_s=10.0)")]
    fn wait_idle(&self, py: Python<'_>, timeout_s: Float) -> PyResult<bool> {
        let timeout_s = timeout_s.0;
        if !(timeout_s.is_finite() && timeout_s >= 0.0) {
            return Err(invalid_input(format!("`timeout_s` must be finite and >= 0, got {timeout_s}")));
        }
        // Longer waits are taken as MAX_WAIT_S: a deadline beyond what `Instant` can hold
        // (1e19 s) would panic inside the core.
        let deadline = Instant::now() + Duration::from_secs_f64(timeout_s.min(MAX_WAIT_S));
        // Polled: the lock is taken only to look, and the pause between looks is outside it
        // (a lock released and taken again at once can starve another thread's `push` on a
        // busy machine). Ctrl-C interrupts the wait.
        loop {
            if self.inner.with(py, |d| d.wait_idle(Duration::ZERO))? {
                return Ok(true);
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Ok(false);
            }
            let pause = left.min(Duration::from_micros(500));
            py.detach(|| std::thread::sleep(pause));
            py.check_signals()?;
        }
    }

    /// Forgets every sample, model and alarm; the settings stay (starts a fresh worker).
    fn reset(&self, py: Python<'_>) -> PyResult<()> {
        self.inner.with_cleared(py, |d| d.reset())?.py()
    }

    /// z̄.
    #[getter]
    fn threshold(&self) -> f64 {
        self.inner.read(|d| d.config().threshold)
    }
    /// T, the force period in samples the detector was made for (the kernel's initial
    /// periodicity).
    #[getter]
    fn period_samples(&self) -> f64 {
        self.inner.read(|d| d.config().gp.hyper.periodicity)
    }
    /// M, the training window, samples.
    #[getter]
    fn window(&self) -> usize {
        self.inner.read(|d| d.config().window)
    }
    /// Start-up samples kept out of the first window.
    #[getter]
    fn lead_in(&self) -> usize {
        self.inner.read(|d| d.config().lead_in)
    }
    /// M*, the prediction horizon, samples.
    #[getter]
    fn horizon(&self) -> usize {
        self.inner.read(|d| d.config().horizon)
    }
    /// Samples between refits.
    #[getter]
    fn stride(&self) -> usize {
        self.inner.read(|d| d.config().stride)
    }
    /// Samples accepted since the last reset.
    #[getter]
    fn samples_seen(&self) -> usize {
        self.inner.read(|d| d.samples_seen())
    }
    /// Models received from the worker since the last reset.
    #[getter]
    fn refits(&self) -> usize {
        self.inner.read(|d| d.refits())
    }
    /// Whether a model has arrived since the last reset.
    #[getter]
    fn has_model(&self) -> bool {
        self.inner.read(|d| d.has_model())
    }
    /// Sample index of the latched alarm, or None.
    #[getter]
    fn alarm_index(&self) -> Option<usize> {
        self.inner.read(|d| d.alarm().map(|a| a.0))
    }
    /// Why the last failed refit failed (kept until ``reset``), or None.
    #[getter]
    fn last_refit_error(&self) -> Option<String> {
        self.inner.read(|d| d.last_refit_error().map(|e| e.to_string()))
    }
    /// The last model received, as :attr:`ProximityDetector.last_fit`; or None.
    #[getter]
    fn last_fit<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        fit_info(py, self.inner.read(|d| d.last_fit()))
    }

    fn __repr__(&self) -> String {
        let c = self.inner.read(|d| *d.config());
        format!(
            "LiveDetector(threshold={}, period_samples={}, window={}, horizon={}, stride={})",
            c.threshold, c.gp.hyper.periodicity, c.window, c.horizon, c.stride
        )
    }
}

/// The baseline of Jia et al. 2022: stop when the force magnitude reaches ``threshold_n``
/// (the paper uses 15 N). Same ``push`` / ``run`` / ``reset`` as :class:`ProximityDetector`.
#[pyclass(name = "ForceThresholdDetector", module = "grains._grains")]
pub struct PyForceThresholdDetector {
    inner: Shared<ForceThresholdDetector>,
}

#[pymethods]
impl PyForceThresholdDetector {
    #[new]
    #[pyo3(
        signature = (*, threshold_n = Float(15.0), max_gap_s = Some(Float(detector::DEFAULT_MAX_GAP_S))),
        text_signature = "(*, threshold_n=15.0, max_gap_s=...)"
    )]
    fn new(threshold_n: Float, max_gap_s: Option<Float>) -> PyResult<Self> {
        let det = guarded(|| ForceThresholdDetector::new(threshold_n.0, max_gap_s.map(|v| v.0)).py())?;
        Ok(Self { inner: Shared::new(det) })
    }
    /// Scores one sample.
    fn push(&self, py: Python<'_>, t_s: Float, fx: Float, fy: Float) -> PyResult<PyDecision> {
        Ok(PyDecision { inner: self.inner.with(py, |d| d.push(t_s.0, fx.0, fy.0))?.py()? })
    }
    /// Replays whole arrays from a reset detector.
    fn run(
        &self,
        py: Python<'_>,
        t_s: &Bound<'_, PyAny>,
        fx: &Bound<'_, PyAny>,
        fy: &Bound<'_, PyAny>,
    ) -> PyResult<PyRunResult> {
        run_any(py, &self.inner, t_s, fx, fy)
    }
    /// Forgets the stream.
    fn reset(&self, py: Python<'_>) -> PyResult<()> {
        self.inner.with_cleared(py, |d| d.reset())
    }
    /// The threshold, N.
    #[getter]
    fn threshold_n(&self) -> f64 {
        self.inner.read(|d| d.threshold_n())
    }
    fn __repr__(&self) -> String {
        format!("ForceThresholdDetector(threshold_n={})", self.inner.read(|d| d.threshold_n()))
    }
}
