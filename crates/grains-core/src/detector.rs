//! The streaming proximity detector (eq:force_pattern, eq:z_scores, eq:grains_eq) and the fixed
//! force-threshold baseline of Jia et al. 2022.
//!
//! # Schedule
//! Samples are numbered 0, 1, … as they are pushed. Once samples 0..M−1 have arrived, a GP is
//! fitted on them as inputs t = 1..M and predicts inputs M+1..M+M*, which score samples
//! M..M+M*−1. Every `stride` samples after that it is refitted on the latest M samples (again
//! as inputs 1..M) and its predictions take over from the next sample. With stride = M* (the
//! default) this is the paper's sliding window.
//!
//! # Decisions
//! z = (f − μ*)/σ* (eq:z_scores) with f = √(fx² + fy²) (eq:force_pattern); an alarm when
//! z ≥ z̄ (eq:grains_eq, one-sided: jamming raises the force), latched until [`reset`].
//! A hard force limit that does not depend on the GP is checked on every sample as well.
//!
//! No preprocessing is applied unless a [`ForcePipeline`] is given
//! ([`ProximityDetector::with_preprocess`]).
//!
//! The per-sample path does not allocate; the push that completes a stride refits
//! synchronously (≈ 2 ms tuned at M = 2000; see the crate's benchmarks), so `push` and `run` are
//! deterministic. The robot loop uses [`crate::live::LiveDetector`], the same detector with its
//! refits on a worker thread. `stride = 1` refits (warm-started, tuned) after every sample.
//!
//! [`reset`]: ProximityDetector::reset

use crate::error::{check_positive, GrainsError, Result};
use crate::filter::ForcePipeline;
use crate::gp::GpConfig;
use crate::kernel::Hyper;
use crate::refit::{Horizon, Refitter};

pub use crate::refit::FitInfo;

/// eq:force_pattern: the magnitude |f| = √(fx² + fy²) of the horizontal force, N — the signal
/// the GP models.
pub fn force_pattern(fx: f64, fy: f64) -> f64 {
    fx.hypot(fy) // eq:force_pattern
}

/// eq:z_scores: z = (f − μ*)/σ*, how many predicted standard deviations the force is above its
/// predicted mean (NaN if σ* is 0 and f = μ*).
pub fn z_score(force: f64, mean: f64, std: f64) -> f64 {
    (force - mean) / std // eq:z_scores
}

/// What the detector says about one sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum State {
    /// No prediction covers this sample yet (the first window is filling).
    WarmingUp,
    /// The sample is within the normal force pattern.
    Clear,
    /// An object is near: stop (latched until reset).
    Proximity,
}

impl State {
    /// The name used in the Python API.
    pub fn as_str(&self) -> &'static str {
        match self {
            State::WarmingUp => "warming_up",
            State::Clear => "clear",
            State::Proximity => "proximity",
        }
    }
}

/// Why an alarm was raised.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AlarmReason {
    /// z ≥ z̄.
    ZScore,
    /// The force magnitude reached the hard force limit (or the baseline's threshold).
    ForceLimit,
    /// No model covers the sample (refits failed until the horizon ran out): a fail-safe stop.
    ModelFault,
    /// z ≤ −z̄ with two-sided monitoring: the force dropped far below its pattern.
    ForceDrop,
    /// A sample came more than `max_gap_s` after the previous one (a fault).
    Gap,
    /// A sample was rejected (non-finite, or time not increasing) after the stream began (a fault).
    BadSample,
    /// The raw force repeated exactly (zeros included) for `dead_samples` samples (a fault).
    DeadSensor,
    /// The raw |f| spread less than `stuck_spread_n` over `stuck_samples` samples (a fault).
    StuckSensor,
    /// The first training window is not stationary: the detector did not arm (a fault).
    UnstableWindow,
}

impl AlarmReason {
    /// The name used in the Python API.
    pub fn as_str(&self) -> &'static str {
        match self {
            AlarmReason::ZScore => "z_score",
            AlarmReason::ForceLimit => "force_limit",
            AlarmReason::ModelFault => "model_fault",
            AlarmReason::ForceDrop => "force_drop",
            AlarmReason::Gap => "gap",
            AlarmReason::BadSample => "bad_sample",
            AlarmReason::DeadSensor => "dead_sensor",
            AlarmReason::StuckSensor => "stuck_sensor",
            AlarmReason::UnstableWindow => "unstable_window",
        }
    }

    /// Whether this is a fault (of the sensor, the stream or the model), not a detection (the
    /// z-score, a force drop or the force limit).
    pub fn is_fault(&self) -> bool {
        !matches!(self, AlarmReason::ZScore | AlarmReason::ForceLimit | AlarmReason::ForceDrop)
    }
}

/// The decision for one sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Decision {
    /// Warming up, clear or proximity.
    pub state: State,
    /// The sample's index in the stream.
    pub index: usize,
    /// |f| = √(fx² + fy²), N.
    pub force_n: f64,
    /// z-score (NaN where no prediction covers the sample).
    pub z: f64,
    /// Predicted mean μ* (NaN where none).
    pub mean: f64,
    /// Predicted standard deviation σ* (NaN where none).
    pub std: f64,
    /// The sample at which the (latched) alarm was raised, and why.
    pub alarm: Option<(usize, AlarmReason)>,
    /// A refit due at this sample failed (the reason is in
    /// [`ProximityDetector::last_refit_error`]); the previous model stays in use until its horizon
    /// ends, and the refit is retried at every sample.
    pub refit_failed: bool,
}

impl Decision {
    /// Whether the latched stop is a fault rather than a detection ([`AlarmReason::is_fault`]).
    pub fn fault(&self) -> bool {
        self.alarm.is_some_and(|(_, r)| r.is_fault())
    }
}

/// Validates timestamps and force values at the boundary.
#[derive(Debug, Clone)]
pub(crate) struct StreamCheck {
    max_gap_s: Option<f64>,
    last_t: Option<f64>,
    pub(crate) index: usize,
}

impl StreamCheck {
    pub(crate) fn new(max_gap_s: Option<f64>) -> Result<Self> {
        if let Some(g) = max_gap_s {
            check_positive("max_gap_s", g)?;
        }
        Ok(Self { max_gap_s, last_t: None, index: 0 })
    }

    /// Checks a sample without changing any state; returns |f|. `gaps`: whether to check the
    /// gap (off once the detector has stopped, so that the stream after a gap is accepted).
    pub(crate) fn check(&self, t_s: f64, fx: f64, fy: f64, gaps: bool) -> Result<f64> {
        let index = self.index;
        for (name, value) in [("t_s", t_s), ("fx", fx), ("fy", fy)] {
            if !value.is_finite() {
                return Err(GrainsError::NonFinite { name, index, value });
            }
        }
        if let Some(previous_s) = self.last_t {
            if t_s <= previous_s {
                return Err(GrainsError::TimeNotIncreasing { index, t_s, previous_s });
            }
            if let Some(max_gap_s) = self.max_gap_s.filter(|_| gaps) {
                if t_s - previous_s > max_gap_s {
                    return Err(GrainsError::SampleGap { index, gap_s: t_s - previous_s, max_gap_s });
                }
            }
        }
        Ok(force_pattern(fx, fy))
    }

    pub(crate) fn accept(&mut self, t_s: f64) {
        self.last_t = Some(t_s);
        self.index += 1;
    }

    /// [`StreamCheck::check`] with the gap check on while `alarm` is clear; a rejected sample
    /// after the stream has begun latches its fault ([`AlarmReason::Gap`],
    /// [`AlarmReason::BadSample`]) into `alarm` unless one is latched already.
    pub(crate) fn check_latching(
        &self,
        t_s: f64,
        fx: f64,
        fy: f64,
        alarm: &mut Option<(usize, AlarmReason)>,
    ) -> Result<f64> {
        self.check(t_s, fx, fy, alarm.is_none()).inspect_err(|e| {
            if alarm.is_none() {
                *alarm = self.fault_of(e);
            }
        })
    }

    /// The fault a rejected sample latches: none before the stream has begun.
    fn fault_of(&self, e: &GrainsError) -> Option<(usize, AlarmReason)> {
        if self.index == 0 {
            return None;
        }
        match e {
            GrainsError::SampleGap { .. } => Some((self.index, AlarmReason::Gap)),
            GrainsError::NonFinite { .. } | GrainsError::TimeNotIncreasing { .. } => {
                Some((self.index, AlarmReason::BadSample))
            }
            _ => None,
        }
    }
}

/// The sensor-health checks on the raw samples, independent of the GP: a dead sensor (the same
/// (fx, fy) repeated) and a stuck one (|f| spreads less than a floor). Allocated once; O(K) per
/// sample, no allocation.
#[derive(Debug, Clone)]
pub(crate) struct Health {
    dead_samples: Option<usize>,
    last_xy: Option<(f64, f64)>,
    repeats: usize,
    stuck_spread_n: Option<f64>,
    /// The latest raw |f|, sample i at i % len.
    recent: Vec<f64>,
    seen: usize,
}

impl Health {
    fn new(cfg: &DetectorConfig) -> Self {
        let k = if cfg.stuck_spread_n.is_some() { cfg.stuck_samples } else { 0 };
        Self {
            dead_samples: cfg.dead_samples,
            last_xy: None,
            repeats: 0,
            stuck_spread_n: cfg.stuck_spread_n,
            recent: vec![0.0; k],
            seen: 0,
        }
    }

    fn reset(&mut self) {
        (self.last_xy, self.repeats, self.seen) = (None, 0, 0);
    }

    /// Takes in one accepted raw sample; the fault it shows, if any.
    fn push(&mut self, fx: f64, fy: f64, raw: f64) -> Option<AlarmReason> {
        self.repeats = if self.last_xy == Some((fx, fy)) { self.repeats + 1 } else { 1 };
        self.last_xy = Some((fx, fy));
        let mut fault = None;
        if self.dead_samples.is_some_and(|k| self.repeats >= k) {
            fault = Some(AlarmReason::DeadSensor);
        }
        if let Some(floor) = self.stuck_spread_n {
            let k = self.recent.len();
            self.recent[self.seen % k] = raw;
            self.seen += 1;
            if fault.is_none() && self.seen >= k {
                let (lo, hi) =
                    self.recent.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| (lo.min(v), hi.max(v)));
                if hi - lo < floor {
                    fault = Some(AlarmReason::StuckSensor);
                }
            }
        }
        fault
    }
}

/// The part of `push` that does not depend on how refits run (shared by [`ProximityDetector`]
/// and [`crate::live::LiveDetector`]): validation, the hard force limit, preprocessing, and the
/// decision from a prediction.
#[derive(Debug, Clone)]
pub(crate) struct Front {
    pub(crate) check: StreamCheck,
    pub(crate) pre: Option<ForcePipeline>,
    pub(crate) alarm: Option<(usize, AlarmReason)>,
    threshold: f64,
    two_sided: bool,
    force_limit_n: Option<f64>,
    health: Health,
    /// Start-up samples to keep out of the window, and those kept out so far.
    lead_in: usize,
    led_in: usize,
}

impl Front {
    pub(crate) fn new(cfg: &DetectorConfig) -> Result<Self> {
        Ok(Self {
            check: StreamCheck::new(cfg.max_gap_s)?,
            pre: None,
            alarm: None,
            threshold: cfg.threshold,
            two_sided: cfg.two_sided,
            force_limit_n: cfg.force_limit_n,
            health: Health::new(cfg),
            lead_in: cfg.lead_in,
            led_in: 0,
        })
    }

    pub(crate) fn reset(&mut self) {
        self.check = StreamCheck { max_gap_s: self.check.max_gap_s, last_t: None, index: 0 };
        self.health.reset();
        self.led_in = 0;
        if let Some(p) = &mut self.pre {
            crate::filter::Stage::reset(p);
        }
        self.alarm = None;
    }

    /// Checks a sample: its index and raw force magnitude. A rejected sample changes nothing but
    /// the latched alarm: after the stream has begun it is a fault ([`AlarmReason::Gap`],
    /// [`AlarmReason::BadSample`]).
    pub(crate) fn validate(&mut self, t_s: f64, fx: f64, fy: f64) -> Result<(usize, f64)> {
        let raw = self.check.check_latching(t_s, fx, fy, &mut self.alarm)?;
        Ok((self.check.index, raw))
    }

    /// Latches `reason` at `index` unless an alarm is latched already.
    pub(crate) fn latch(&mut self, index: usize, reason: AlarmReason) {
        if self.alarm.is_none() {
            self.alarm = Some((index, reason));
        }
    }

    /// After a failed refit whose error is `error`: if the first window was refused
    /// ([`GrainsError::UnstableWindow`]), the detector does not arm on it, so latch
    /// [`AlarmReason::UnstableWindow`] at `index`. Returns whether it was refused.
    pub(crate) fn latch_refused_window(&mut self, index: usize, error: Option<&GrainsError>) -> bool {
        let refused = matches!(error, Some(GrainsError::UnstableWindow { .. }));
        if refused {
            self.latch(index, AlarmReason::UnstableWindow);
        }
        refused
    }

    /// Applies the hard force limit (to the raw force) and the preprocessing. `None`: a sample
    /// of the still period or the lead-in, already accepted; [`Front::still`] is its decision.
    pub(crate) fn admit(&mut self, t_s: f64, fx: f64, fy: f64, index: usize, raw: f64) -> Result<Option<f64>> {
        if self.alarm.is_none() && self.force_limit_n.is_some_and(|lim| raw >= lim) {
            self.alarm = Some((index, AlarmReason::ForceLimit));
        }
        if let Some(fault) = self.health.push(fx, fy, raw) {
            self.latch(index, fault);
        }
        let processed = match &mut self.pre {
            None => Some((fx, fy)),
            Some(p) => p.push_xy(fx, fy)?,
        };
        match processed {
            Some((px, py)) if self.led_in >= self.lead_in => Ok(Some(force_pattern(px, py))),
            Some(_) => {
                self.led_in += 1;
                self.check.accept(t_s);
                Ok(None)
            }
            None => {
                self.check.accept(t_s);
                Ok(None)
            }
        }
    }

    /// The decision for a sample of the still period.
    pub(crate) fn still(&self, index: usize, raw: f64, refit_failed: bool) -> Decision {
        let state = if self.alarm.is_some() { State::Proximity } else { State::WarmingUp };
        let (z, mean, std) = (f64::NAN, f64::NAN, f64::NAN);
        Decision { state, index, force_n: raw, z, mean, std, alarm: self.alarm, refit_failed }
    }

    /// Scores `force` against `prediction` (μ*, σ*); a sample without one while `must_cover`
    /// is a fault (fail-safe stop). Accepts the sample.
    pub(crate) fn decide(
        &mut self,
        t_s: f64,
        index: usize,
        force: f64,
        prediction: Option<(f64, f64)>,
        must_cover: bool,
        refit_failed: bool,
    ) -> Decision {
        let (mut z, mut mean, mut std) = (f64::NAN, f64::NAN, f64::NAN);
        if let Some((m, s)) = prediction {
            (mean, std) = (m, s);
            z = z_score(force, mean, std);
        }
        if self.alarm.is_none() {
            if z >= self.threshold {
                self.alarm = Some((index, AlarmReason::ZScore)); // eq:grains_eq
            } else if self.two_sided && z <= -self.threshold {
                self.alarm = Some((index, AlarmReason::ForceDrop));
            } else if z.is_nan() && must_cover {
                self.alarm = Some((index, AlarmReason::ModelFault));
            }
        }
        let state = if self.alarm.is_some() {
            State::Proximity
        } else if z.is_nan() {
            State::WarmingUp
        } else {
            State::Clear
        };
        self.check.accept(t_s);
        Decision { state, index, force_n: force, z, mean, std, alarm: self.alarm, refit_failed }
    }
}

/// Settings of a [`ProximityDetector`].
#[derive(Debug, Clone, Copy)]
pub struct DetectorConfig {
    /// z̄ of eq:grains_eq.
    pub threshold: f64,
    /// M, the training window, in samples.
    pub window: usize,
    /// M*, the prediction horizon, in samples.
    pub horizon: usize,
    /// The refit stride: samples between refits (≤ horizon).
    pub stride: usize,
    /// Re-optimise the hyperparameters at every refit (warm-started), or keep them fixed.
    pub optimize: bool,
    /// The GP: initial/fixed hyperparameters (periodicity in samples), bounds, engine.
    pub gp: GpConfig,
    /// Largest accepted time between samples, s (None: no check).
    pub max_gap_s: Option<f64>,
    /// Hard force limit, N, independent of the GP (None: off).
    pub force_limit_n: Option<f64>,
    /// Dead sensor: this many consecutive identical raw (fx, fy) samples are a fault (None: off).
    pub dead_samples: Option<usize>,
    /// Stuck sensor: a spread (max − min) of the raw |f| below this over the last
    /// `stuck_samples` samples is a fault, N (None: off).
    pub stuck_spread_n: Option<f64>,
    /// The samples the stuck-sensor check looks at.
    pub stuck_samples: usize,
    /// The first training window is refused (the detector does not arm) when its instability
    /// ([`crate::refit::window_instability`]) exceeds this many robust standard deviations
    /// (None: off).
    pub unstable_window_mads: Option<f64>,
    /// Start-up samples kept out of the window: the first `lead_in` samples (after the
    /// preprocessing's still period, if any) are checked like every sample (gap, force limit,
    /// sensor health) and answered [`State::WarmingUp`], but the first window begins after
    /// them. A probe that starts to move from rest drags a wedge that is still forming, a ramp
    /// the pattern never shows again; learnt, it reads as an outlier to the first window's
    /// stationarity check. 0: the paper's detector, which learns from the first sample.
    pub lead_in: usize,
    /// Stop on z ≤ −z̄ as well ([`AlarmReason::ForceDrop`]).
    pub two_sided: bool,
    /// Wall-time budget of one tuned refit, s (None: none); over it the refit fails and the
    /// previous model stays in use until its horizon ends.
    pub refit_budget_s: Option<f64>,
}

/// Largest window M and horizon M* accepted (27 minutes at 62.5 Hz).
pub const MAX_WINDOW: usize = 100_000;
/// Default window M.
pub const DEFAULT_WINDOW: usize = 2000;
/// Default horizon M*.
pub const DEFAULT_HORIZON: usize = 1000;
/// Default largest time between samples, s: 2.5 periods at 62.5 Hz, so one dropped sample is
/// tolerated and two are not. The GP's inputs are sample counts, so each dropped sample shifts
/// the predicted pattern by one sample against the measured one.
pub const DEFAULT_MAX_GAP_S: f64 = 0.04;
/// Default hard force limit, N (the Robotiq FT 300's range).
pub const DEFAULT_FORCE_LIMIT_N: f64 = 300.0;
/// Default of `dead_samples`: 125 samples (2 s at 62.5 Hz, as the stuck check). A live FT 300
/// has a signal noise of about 0.1 N per axis at a resolution of 0.01 N, so even two consecutive
/// identical (fx, fy) pairs are rare and 125 in a row do not happen; a stalled driver repeating its
/// last frame, or a disconnected sensor reading 0, do. (Shorter would also stop on the noiseless
/// rest period of the simulated rigs, which holds one value for about half a second.)
pub const DEFAULT_DEAD_SAMPLES: usize = 125;
/// Default of `stuck_spread_n`: 0.01 N, a tenth of the FT 300's noise (≈ 0.1 N): the spread of a
/// live sensor over `stuck_samples` samples is several times its noise (≈ 0.5 N), and the force
/// pattern of a moving probe adds its own amplitude, so only a frozen or saturated reading
/// spreads less.
pub const DEFAULT_STUCK_SPREAD_N: f64 = 0.01;
/// Default of `stuck_samples`: 125 samples, 2 s at 62.5 Hz (about two force periods of the
/// paper's spiral).
pub const DEFAULT_STUCK_SAMPLES: usize = 125;
/// Default of `unstable_window_mads`: see [`crate::refit::DEFAULT_UNSTABLE_WINDOW_MADS`].
pub const DEFAULT_UNSTABLE_WINDOW_MADS: f64 = crate::refit::DEFAULT_UNSTABLE_WINDOW_MADS;
/// Default of `refit_budget_s`: 10 s. A tuned refit takes ≈ 2 ms at M = 2000 on the spectral
/// engine and up to a second or two for a dense one on a loaded machine; the budget must stay far
/// above that, or a loaded machine would change the results of the (deterministic) synchronous
/// detector. It bounds a synchronous push to seconds instead of a minute; the live mode's horizon
/// (its default slack, horizon − stride = 500 samples, is 8 s) decides before it anyway.
pub const DEFAULT_REFIT_BUDGET_S: f64 = 10.0;
/// Smallest lower bound of the length scale the detector accepts (below it the feature
/// expansion needs hundreds of terms and a refit takes seconds).
pub const MIN_LENGTH_SCALE_BOUND: f64 = 1e-2;

/// Default lower bound of the length scale in the detector. Below it the ESS kernel correlates
/// nothing but exact period multiples (e^{-2/l²} < e^{-50}): it models noise, not a pattern, and
/// its Fourier–Bessel expansion needs hundreds of terms, so a refit on a window the kernel
/// cannot explain (a jam already in progress) would take seconds instead of milliseconds.
pub const DEFAULT_MIN_LENGTH_SCALE: f64 = 0.2;

impl DetectorConfig {
    /// The paper's settings: M = 2000, M* = 1000, stride M*, optimisation on.
    pub fn new(threshold: f64, hyper: Hyper) -> Result<Self> {
        Ok(Self {
            threshold,
            window: DEFAULT_WINDOW,
            horizon: DEFAULT_HORIZON,
            stride: DEFAULT_HORIZON,
            optimize: true,
            gp: {
                let mut gp = GpConfig::new(hyper)?;
                gp.bounds.lower[crate::kernel::LENGTH_SCALE] = DEFAULT_MIN_LENGTH_SCALE;
                gp
            },
            max_gap_s: Some(DEFAULT_MAX_GAP_S),
            force_limit_n: Some(DEFAULT_FORCE_LIMIT_N),
            dead_samples: Some(DEFAULT_DEAD_SAMPLES),
            stuck_spread_n: Some(DEFAULT_STUCK_SPREAD_N),
            stuck_samples: DEFAULT_STUCK_SAMPLES,
            unstable_window_mads: Some(DEFAULT_UNSTABLE_WINDOW_MADS),
            lead_in: 0,
            two_sided: false,
            refit_budget_s: Some(DEFAULT_REFIT_BUDGET_S),
        })
    }

    /// The GP settings the refits use: `gp` with the refit budget.
    pub(crate) fn refit_gp(&self) -> GpConfig {
        let mut gp = self.gp;
        gp.options.time_budget_s = self.refit_budget_s;
        gp
    }

    /// Checks every setting.
    pub fn validate(&self) -> Result<()> {
        if !self.threshold.is_finite() {
            return Err(GrainsError::InvalidArgument {
                name: "threshold",
                reason: format!("must be finite, got {}", self.threshold),
            });
        }
        if self.window < 2 {
            return Err(GrainsError::InvalidArgument {
                name: "window",
                reason: format!("must be >= 2 samples, got {}", self.window),
            });
        }
        if self.window > MAX_WINDOW {
            return Err(GrainsError::InvalidArgument {
                name: "window",
                reason: format!("must be <= {MAX_WINDOW} samples, got {}", self.window),
            });
        }
        if self.horizon < 1 || self.horizon > MAX_WINDOW {
            return Err(GrainsError::InvalidArgument {
                name: "horizon",
                reason: format!("must be in 1..={MAX_WINDOW} samples, got {}", self.horizon),
            });
        }
        if self.stride < 1 || self.stride > self.horizon {
            return Err(GrainsError::InvalidArgument {
                name: "stride",
                reason: format!(
                    "must be in 1..=horizon ({}), got {}: a longer stride leaves samples with no prediction",
                    self.horizon, self.stride
                ),
            });
        }
        if let Some(g) = self.max_gap_s {
            check_positive("max_gap_s", g)?;
        }
        if let Some(f) = self.force_limit_n {
            check_positive("force_limit_n", f)?;
        }
        if let Some(k) = self.dead_samples {
            check_count("dead_samples", k, 2)?;
        }
        if let Some(f) = self.stuck_spread_n {
            check_positive("stuck_spread_n", f)?;
            check_count("stuck_samples", self.stuck_samples, 2)?;
        }
        if let Some(k) = self.unstable_window_mads {
            check_positive("unstable_window_mads", k)?;
        }
        check_count("lead_in", self.lead_in, 0)?;
        if let Some(b) = self.refit_budget_s {
            check_positive("refit_budget_s", b)?;
        }
        let lo = self.gp.bounds.lower[crate::kernel::LENGTH_SCALE];
        if lo.is_nan() || lo < MIN_LENGTH_SCALE_BOUND {
            return Err(GrainsError::InvalidArgument {
                name: "length_scale_bounds",
                reason: format!(
                    "the detector needs a lower bound >= {MIN_LENGTH_SCALE_BOUND}, got {lo}: smaller length scales \
                     model noise, not a pattern, and make refits take seconds"
                ),
            });
        }
        self.gp.validate()
    }
}

/// Checks a count of samples: in `min..=MAX_WINDOW`.
fn check_count(name: &'static str, k: usize, min: usize) -> Result<()> {
    if (min..=MAX_WINDOW).contains(&k) {
        Ok(())
    } else {
        Err(GrainsError::InvalidArgument { name, reason: format!("must be in {min}..={MAX_WINDOW} samples, got {k}") })
    }
}

/// The GRAINS streaming detector.
#[derive(Debug, Clone)]
pub struct ProximityDetector {
    cfg: DetectorConfig,
    front: Front,
    /// The modelled samples: the latest M are `samples[end − M..end]`, contiguous.
    samples: Recent,
    refitter: Refitter,
    horizon: Option<Horizon>,
    spare: Horizon,
    modeled: usize,
    last_refit_error: Option<GrainsError>,
    refit_pending: bool,
    last_fit: Option<FitInfo>,
    refits: usize,
}

/// The latest M samples, contiguous, in a buffer of 2M: when it is full the newest M − 1 move to
/// the front (O(1) per sample on average, and no copy at a refit).
#[derive(Debug, Clone)]
struct Recent {
    buf: Vec<f64>,
    end: usize,
    m: usize,
}

impl Recent {
    fn new(m: usize) -> Self {
        Self { buf: vec![0.0; 2 * m], end: 0, m }
    }

    fn push(&mut self, y: f64) {
        if self.end == self.buf.len() {
            let keep = self.m - 1;
            self.buf.copy_within(self.end - keep..self.end, 0);
            self.end = keep;
        }
        self.buf[self.end] = y;
        self.end += 1;
    }

    /// The latest M samples, oldest first (at least M must have been pushed).
    fn window(&self) -> &[f64] {
        &self.buf[self.end - self.m..self.end]
    }

    fn clear(&mut self) {
        self.end = 0;
    }
}

impl ProximityDetector {
    /// A detector with the given settings.
    pub fn new(cfg: DetectorConfig) -> Result<Self> {
        cfg.validate()?;
        Ok(Self {
            front: Front::new(&cfg)?,
            samples: Recent::new(cfg.window),
            refitter: Refitter::new(
                cfg.window,
                cfg.horizon,
                cfg.stride,
                cfg.optimize,
                cfg.refit_gp(),
                cfg.unstable_window_mads,
            ),
            horizon: None,
            spare: Horizon::new(cfg.horizon),
            modeled: 0,
            last_refit_error: None,
            refit_pending: false,
            last_fit: None,
            refits: 0,
            cfg,
        })
    }

    /// The same detector with a preprocessing stage (zeroing, then a low-pass per channel)
    /// applied to every sample before scoring. Samples of its still period return
    /// [`State::WarmingUp`] and do not enter the window; the schedule counts the samples after it.
    pub fn with_preprocess(mut self, pre: ForcePipeline) -> Self {
        self.front.pre = Some(pre);
        self
    }

    /// The preprocessing stage, if any.
    pub fn preprocess(&self) -> Option<&ForcePipeline> {
        self.front.pre.as_ref()
    }

    /// The settings.
    pub fn config(&self) -> &DetectorConfig {
        &self.cfg
    }
    /// Samples accepted so far.
    pub fn samples_seen(&self) -> usize {
        self.front.check.index
    }
    /// The latched alarm, if any.
    pub fn alarm(&self) -> Option<(usize, AlarmReason)> {
        self.front.alarm
    }
    /// Refits done since the last reset.
    pub fn refits(&self) -> usize {
        self.refits
    }
    /// What the last refit found.
    pub fn last_fit(&self) -> Option<FitInfo> {
        self.last_fit
    }
    /// Why the last failed refit failed (kept until reset, so that an intermittent failure stays
    /// visible).
    pub fn last_refit_error(&self) -> Option<&GrainsError> {
        self.last_refit_error.as_ref()
    }

    /// Whether the refits move a sliding window (fixed hyperparameters on the spectral engine)
    /// and it is built.
    #[cfg(test)]
    pub(crate) fn uses_sliding_window(&self) -> bool {
        self.refitter.sliding()
    }

    /// Forgets every sample, model and alarm (the settings stay).
    pub fn reset(&mut self) {
        self.front.reset();
        self.samples.clear();
        self.refitter.reset();
        self.horizon = None;
        self.modeled = 0;
        self.last_refit_error = None;
        self.refit_pending = false;
        self.last_fit = None;
        self.refits = 0;
    }

    /// Scores one sample (time in s, horizontal force in N). A rejected sample (non-finite,
    /// time not increasing, gap too long) is a typed error and changes nothing; every accepted
    /// sample gets a decision. If a refit fails, the decision says so (`refit_failed`), the
    /// previous predictions stay in use and the refit is retried at every sample — except one
    /// over its time or evaluation budget, which waits for the next scheduled refit (a retry
    /// would spend the budget again at every push); if the predictions run out first, the
    /// detector stops with [`AlarmReason::ModelFault`] (fail-safe).
    pub fn push(&mut self, t_s: f64, fx: f64, fy: f64) -> Result<Decision> {
        let (index, raw) = self.front.validate(t_s, fx, fy)?;
        // k counts the samples that reach the model (all of them without preprocessing; those
        // after the still period with it).
        let k = self.modeled;
        let mut refit_failed = false;
        if self.refit_pending {
            // Retry a failed refit on the latest window before scoring.
            refit_failed = self.try_refit(k).is_err();
        }
        let Some(force) = self.front.admit(t_s, fx, fy, index, raw)? else {
            return Ok(self.front.still(index, raw, refit_failed));
        };
        let prediction = self.horizon.as_ref().and_then(|h| h.at(k));
        // Past the first window every sample must be covered: otherwise a fault, so stop.
        let mut d = self.front.decide(t_s, index, force, prediction, k >= self.cfg.window, refit_failed);
        self.samples.push(force);
        self.modeled += 1;
        let n = self.modeled;
        if self.refitter.schedule().is_due(n) && self.try_refit(n).is_err() {
            d.refit_failed = true;
            if self.front.latch_refused_window(index, self.last_refit_error.as_ref()) {
                (d.alarm, d.state) = (self.front.alarm, State::Proximity);
            }
        }
        Ok(d)
    }

    /// Refits on the latest window; on failure keeps the model, records the error and marks the
    /// refit pending (retried at the next sample; a refused first window is not retried, it is
    /// a latched stop; a refit over its budget waits for the schedule).
    fn try_refit(&mut self, n: usize) -> Result<()> {
        let r = self.refit(n);
        match &r {
            Ok(()) => self.refit_pending = false,
            Err(e) => {
                self.refit_pending = !matches!(e, GrainsError::UnstableWindow { .. } | GrainsError::OverBudget { .. });
                self.last_refit_error = Some(e.clone());
            }
        }
        r
    }

    /// Fits on samples n−M..n−1 as inputs 1..M and predicts samples n..n+M*−1 (into the
    /// spare horizon, so that a failure leaves the current model in use), then makes the
    /// predictions current.
    fn refit(&mut self, n: usize) -> Result<()> {
        let info = self.refitter.refit(n, self.samples.window(), &mut self.spare)?;
        match &mut self.horizon {
            Some(h) => std::mem::swap(h, &mut self.spare),
            None => self.horizon = Some(self.spare.clone()),
        }
        self.refit_pending = false;
        self.refits += 1;
        self.last_fit = Some(info);
        Ok(())
    }
}

/// The result of replaying a stream.
#[derive(Debug, Clone, Default)]
pub struct RunResult {
    /// |f| per sample.
    pub force_n: Vec<f64>,
    /// z per sample (NaN where no prediction exists).
    pub z: Vec<f64>,
    /// μ* per sample (NaN where none).
    pub mean: Vec<f64>,
    /// σ* per sample (NaN where none).
    pub std: Vec<f64>,
    /// The first alarm sample and why, if any.
    pub stop: Option<(usize, AlarmReason)>,
}

/// Anything that scores a stream one sample at a time.
pub trait Detector {
    /// Scores one sample.
    fn push(&mut self, t_s: f64, fx: f64, fy: f64) -> Result<Decision>;
    /// Forgets the stream.
    fn reset(&mut self);

    /// Replays whole arrays from a reset detector; every sample is scored (the alarm latches
    /// but scoring goes on, so the trace is complete). The detector is left after the last
    /// sample.
    fn run(&mut self, t_s: &[f64], fx: &[f64], fy: &[f64]) -> Result<RunResult> {
        crate::error::check_same_len("t_s", t_s.len(), "fx", fx.len())?;
        crate::error::check_same_len("t_s", t_s.len(), "fy", fy.len())?;
        self.reset();
        let n = t_s.len();
        let mut out = RunResult {
            force_n: Vec::with_capacity(n),
            z: Vec::with_capacity(n),
            mean: Vec::with_capacity(n),
            std: Vec::with_capacity(n),
            stop: None,
        };
        for i in 0..n {
            let d = self.push(t_s[i], fx[i], fy[i])?;
            out.force_n.push(d.force_n);
            out.z.push(d.z);
            out.mean.push(d.mean);
            out.std.push(d.std);
            out.stop = d.alarm;
        }
        Ok(out)
    }
}

impl Detector for ProximityDetector {
    fn push(&mut self, t_s: f64, fx: f64, fy: f64) -> Result<Decision> {
        ProximityDetector::push(self, t_s, fx, fy)
    }
    fn reset(&mut self) {
        ProximityDetector::reset(self)
    }
}

/// The baseline: stop when |f| reaches a fixed threshold (Jia et al. 2022; the paper uses 15 N).
#[derive(Debug, Clone)]
pub struct ForceThresholdDetector {
    threshold_n: f64,
    check: StreamCheck,
    alarm: Option<(usize, AlarmReason)>,
}

impl ForceThresholdDetector {
    /// A baseline detector with threshold `threshold_n` (N) and the given gap tolerance.
    pub fn new(threshold_n: f64, max_gap_s: Option<f64>) -> Result<Self> {
        check_positive("threshold_n", threshold_n)?;
        Ok(Self { threshold_n, check: StreamCheck::new(max_gap_s)?, alarm: None })
    }

    /// The threshold, N.
    pub fn threshold_n(&self) -> f64 {
        self.threshold_n
    }

    /// Scores one sample: proximity once |f| ≥ threshold (latched).
    ///
    /// A rejected sample after the stream has begun is a latched fault, as in
    /// [`ProximityDetector`].
    pub fn push(&mut self, t_s: f64, fx: f64, fy: f64) -> Result<Decision> {
        let force = self.check.check_latching(t_s, fx, fy, &mut self.alarm)?;
        let index = self.check.index;
        if self.alarm.is_none() && force >= self.threshold_n {
            self.alarm = Some((index, AlarmReason::ForceLimit));
        }
        self.check.accept(t_s);
        let state = if self.alarm.is_some() { State::Proximity } else { State::Clear };
        Ok(Decision {
            state,
            index,
            force_n: force,
            z: f64::NAN,
            mean: f64::NAN,
            std: f64::NAN,
            alarm: self.alarm,
            refit_failed: false,
        })
    }

    /// Forgets the stream.
    pub fn reset(&mut self) {
        self.check = StreamCheck { max_gap_s: self.check.max_gap_s, last_t: None, index: 0 };
        self.alarm = None;
    }
}

impl Detector for ForceThresholdDetector {
    fn push(&mut self, t_s: f64, fx: f64, fy: f64) -> Result<Decision> {
        ForceThresholdDetector::push(self, t_s, fx, fy)
    }
    fn reset(&mut self) {
        ForceThresholdDetector::reset(self)
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::testing::Rng;
    use std::f64::consts::PI;

    /// A periodic force stream (period `p` samples) with noise, and a ramp from `ramp_at`.
    pub(crate) fn stream(n: usize, p: f64, ramp_at: usize, slope: f64, seed: u64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let mut rng = Rng::new(seed);
        let t: Vec<f64> = (0..n).map(|i| i as f64 / 62.5).collect();
        let mut fx = Vec::with_capacity(n);
        let mut fy = Vec::with_capacity(n);
        for i in 0..n {
            let phase = 2.0 * PI * i as f64 / p;
            let mag = 2.0
                + 0.5 * phase.sin()
                + 0.2 * (2.0 * phase).cos()
                + 0.05 * rng.normal()
                + if i >= ramp_at { slope * (i - ramp_at) as f64 } else { 0.0 };
            // The force turns with the probe: direction changes, magnitude carries the pattern.
            fx.push(mag * phase.cos());
            fy.push(mag * phase.sin());
        }
        (t, fx, fy)
    }

    fn cfg(optimize: bool) -> DetectorConfig {
        let mut c = DetectorConfig::new(4.0, Hyper::new(0.3, 1.0, 80.0, 0.01).unwrap()).unwrap();
        c.window = 400;
        c.horizon = 200;
        c.stride = 200;
        c.optimize = optimize;
        c
    }

    #[test]
    fn alarms_after_the_ramp_and_not_before() {
        for optimize in [false, true] {
            let (t, fx, fy) = stream(1500, 80.0, 1000, 0.01, 5);
            let mut d = ProximityDetector::new(cfg(optimize)).unwrap();
            let r = d.run(&t, &fx, &fy).unwrap();
            let (stop, reason) = r.stop.expect("an alarm");
            assert_eq!(reason, AlarmReason::ZScore);
            assert!(stop >= 1000, "optimize {optimize}: false alarm at {stop}");
            assert!(stop < 1000 + 60, "optimize {optimize}: late alarm at {stop}");
            assert!(r.z[..400].iter().all(|z| z.is_nan()) && r.z[400..].iter().all(|z| z.is_finite()));
        }
    }

    #[test]
    fn stride_one_refits_after_every_sample() {
        let mut c = cfg(true);
        c.stride = 1;
        let (t, fx, fy) = stream(800, 80.0, 650, 0.02, 3);
        let mut d = ProximityDetector::new(c).unwrap();
        let r = d.run(&t, &fx, &fy).unwrap();
        assert_eq!(d.refits(), 800 - 400 + 1);
        assert_eq!(d.last_fit().unwrap().at_sample, 800);
        assert!(r.z[400..].iter().all(|z| z.is_finite()));
        let (stop, reason) = r.stop.expect("an alarm");
        assert_eq!(reason, AlarmReason::ZScore);
        assert!((650..650 + 80).contains(&stop), "{stop}");
    }

    #[test]
    fn fixed_hyperparameter_refits_from_the_sliding_window_equal_full_refits() {
        let mut c = cfg(false);
        c.stride = 7;
        let (t, fx, fy) = stream(1300, 80.0, 1100, 0.01, 21);
        let mut sliding = ProximityDetector::new(c).unwrap();
        let a = sliding.run(&t, &fx, &fy).unwrap();
        assert!(sliding.refitter.sliding());
        c.gp.engine = crate::gp::Engine::Dense;
        let mut full = ProximityDetector::new(c).unwrap();
        let b = full.run(&t, &fx, &fy).unwrap();
        assert!(!full.refitter.sliding());
        assert_eq!(sliding.refits(), full.refits());
        for i in 400..t.len() {
            assert!((a.mean[i] - b.mean[i]).abs() <= 1e-8 * 3.0, "mean {i}: {} vs {}", a.mean[i], b.mean[i]);
            assert!((a.std[i] - b.std[i]).abs() <= 1e-10, "std {i}: {} vs {}", a.std[i], b.std[i]);
        }
        assert_eq!(a.stop, b.stop);
        let (la, lb) = (sliding.last_fit().unwrap(), full.last_fit().unwrap());
        let rel = (la.log_marginal_likelihood - lb.log_marginal_likelihood).abs() / lb.log_marginal_likelihood.abs();
        assert!(rel <= 1e-9, "{la:?} vs {lb:?}");
    }

    #[test]
    fn push_by_push_equals_run() {
        let (t, fx, fy) = stream(1100, 80.0, 900, 0.02, 9);
        let mut a = ProximityDetector::new(cfg(true)).unwrap();
        let r = a.run(&t, &fx, &fy).unwrap();
        let mut b = ProximityDetector::new(cfg(true)).unwrap();
        for i in 0..t.len() {
            let d = b.push(t[i], fx[i], fy[i]).unwrap();
            assert!(d.z.to_bits() == r.z[i].to_bits() && d.std.to_bits() == r.std[i].to_bits(), "sample {i}");
        }
        assert_eq!(b.alarm(), r.stop);
    }

    #[test]
    fn rejected_samples_change_nothing_but_latch_a_fault() {
        let mut d = ProximityDetector::new(cfg(false)).unwrap();
        // Before the stream has begun a rejected sample only raises.
        assert!(matches!(d.push(f64::NAN, 1.0, 0.0), Err(GrainsError::NonFinite { name: "t_s", .. })));
        assert!(d.alarm().is_none());
        d.push(0.0, 1.0, 0.0).unwrap();
        d.push(0.016, 1.1, 0.0).unwrap();
        assert!(matches!(d.push(0.5, 1.0, 0.0), Err(GrainsError::SampleGap { .. })));
        assert_eq!(d.alarm(), Some((2, AlarmReason::Gap)));
        assert!(matches!(d.push(0.010, 1.0, 0.0), Err(GrainsError::TimeNotIncreasing { index: 2, .. })));
        assert!(matches!(d.push(0.032, f64::NAN, 0.0), Err(GrainsError::NonFinite { name: "fx", .. })));
        assert_eq!(d.samples_seen(), 2);
        // Later samples (after the gap, too) return the latched stop.
        for t in [0.032, 0.6, 0.616] {
            let dec = d.push(t, 1.0, 0.0).unwrap();
            assert_eq!((dec.state, dec.alarm, dec.fault()), (State::Proximity, Some((2, AlarmReason::Gap)), true));
        }
        d.reset();
        d.push(0.0, 1.0, 0.0).unwrap();
        assert!(d.push(f64::INFINITY, 1.0, 0.0).is_err());
        assert_eq!(d.alarm(), Some((1, AlarmReason::BadSample)));
        assert_eq!(d.push(0.016, 1.0, 0.0).unwrap().state, State::Proximity);
    }

    #[test]
    fn preprocessing_is_applied_only_when_given() {
        let (t, fx, fy) = stream(1500, 80.0, 1000, 0.01, 5);
        // A constant sensor offset: with zeroing over a still period the detector sees the
        // same stream as without the offset, shifted by the still period.
        let still = 50;
        let mut tt: Vec<f64> = (0..still).map(|i| i as f64 / 62.5).collect();
        let mut xx = vec![3.0; still];
        let mut yy = vec![-1.0; still];
        tt.extend(t.iter().map(|v| v + still as f64 / 62.5));
        xx.extend(fx.iter().map(|v| v + 3.0));
        yy.extend(fy.iter().map(|v| v - 1.0));
        let pipe = ForcePipeline::force(still, 2, 20.0, 62.5).unwrap();
        // The still period is noiseless (a constant reading): a dead sensor, were the check on.
        let mut c = cfg(false);
        (c.dead_samples, c.stuck_spread_n) = (None, None);
        let mut with = ProximityDetector::new(c).unwrap().with_preprocess(pipe);
        let r = with.run(&tt, &xx, &yy).unwrap();
        assert!(r.z[..still + 400].iter().all(|z| z.is_nan()));
        let (stop, _) = r.stop.expect("an alarm");
        assert!(stop >= still + 1000 && stop < still + 1000 + 80, "{stop}");
        // Without it, the offset stream is scored as given.
        let mut without = ProximityDetector::new(cfg(false)).unwrap();
        let r2 = without.run(&tt, &xx, &yy).unwrap();
        assert!(r2.z[400].is_finite());
    }

    #[test]
    fn a_failed_refit_is_reported_retried_and_fails_safe() {
        let mut c = cfg(false);
        (c.window, c.horizon, c.stride, c.threshold, c.force_limit_n) = (10, 5, 5, 1e300, None);
        let mut d = ProximityDetector::new(c).unwrap();
        let mut decisions = Vec::new();
        for i in 0..40 {
            // One absurd but finite sample: the likelihood of any window holding it overflows.
            let f = if i == 12 { 1e160 } else { 1.0 + 0.1 * (i as f64).sin() };
            decisions.push(d.push(i as f64 / 62.5, f, 0.0).expect("accepted samples always get a decision"));
        }
        assert!(!decisions[9].refit_failed && d.refits() >= 1);
        // The refit due after sample 14 fails, and so do the retries while sample 12 is in the
        // window (samples 15..=22); the old horizon covers samples 10..=14 only.
        assert!(decisions[14].refit_failed && decisions[15].refit_failed);
        assert!(matches!(d.last_refit_error(), Some(GrainsError::NonFiniteObjective { .. })));
        assert_eq!(decisions[15].alarm, Some((15, AlarmReason::ModelFault)));
        assert_eq!(decisions[15].state, State::Proximity);
        // Once sample 12 has left the window the retry succeeds and scoring resumes; the
        // fail-safe alarm stays latched.
        assert!(!decisions[30].refit_failed && decisions[30].z.is_finite());
        assert_eq!(decisions[39].state, State::Proximity);
        d.reset();
        assert!(d.last_refit_error().is_none() && d.alarm().is_none());
    }

    /// Runs `cfg` on the stream with sample `i` replaced by `edit(i, fx, fy)`.
    fn run_edited(c: DetectorConfig, n: usize, edit: impl Fn(usize, f64, f64) -> (f64, f64)) -> RunResult {
        let (t, mut fx, mut fy) = stream(n, 80.0, usize::MAX, 0.0, 11);
        for i in 0..n {
            (fx[i], fy[i]) = edit(i, fx[i], fy[i]);
        }
        ProximityDetector::new(c).unwrap().run(&t, &fx, &fy).unwrap()
    }

    #[test]
    fn a_clean_stream_trips_no_check() {
        let r = run_edited(cfg(true), 1200, |_, x, y| (x, y));
        assert_eq!(r.stop, None);
    }

    #[test]
    fn a_dead_sensor_is_a_latched_fault() {
        // Frozen at its last value from sample 600, or at exactly 0.
        let frozen = run_edited(cfg(true), 1000, |i, x, y| if i >= 600 { (1.25, -0.5) } else { (x, y) });
        assert_eq!(frozen.stop, Some((600 + DEFAULT_DEAD_SAMPLES - 1, AlarmReason::DeadSensor)));
        let zero = run_edited(cfg(true), 1000, |i, x, y| if i >= 100 { (0.0, 0.0) } else { (x, y) });
        assert_eq!(zero.stop, Some((100 + DEFAULT_DEAD_SAMPLES - 1, AlarmReason::DeadSensor)));
        assert!(AlarmReason::DeadSensor.is_fault() && !AlarmReason::ZScore.is_fault());
    }

    #[test]
    fn a_stuck_sensor_is_a_latched_fault() {
        // |f| held at 2 N to within 1 mN while the direction still turns (not a repeated value).
        let stuck = run_edited(cfg(true), 1000, |i, x, y| {
            let (a, m) = (i as f64 * 0.1, 2.0 + 1e-3 * (i as f64 * 0.7).sin());
            if i >= 100 {
                (m * a.cos(), m * a.sin())
            } else {
                (x, y)
            }
        });
        assert_eq!(stuck.stop, Some((100 + DEFAULT_STUCK_SAMPLES - 1, AlarmReason::StuckSensor)));
        // Off: no alarm from it (the GP scores the flat force, a drop, which one-sided misses).
        let mut c = cfg(true);
        (c.stuck_spread_n, c.dead_samples) = (None, None);
        let r = run_edited(c, 300, |i, _, _| (2.0 + 1e-4 * i as f64, 0.0));
        assert_eq!(r.stop, None);
    }

    #[test]
    fn a_first_window_with_a_step_or_an_outlier_does_not_arm() {
        for (what, edit) in [
            (
                "step",
                Box::new(|i: usize, x: f64, y: f64| if i >= 200 { (x + 50.0, y) } else { (x, y) })
                    as Box<dyn Fn(usize, f64, f64) -> (f64, f64)>,
            ),
            ("outlier", Box::new(|i: usize, x: f64, y: f64| if i == 250 { (x + 50.0, y) } else { (x, y) })),
        ] {
            let mut d = ProximityDetector::new(cfg(true)).unwrap();
            let (t, fx, fy) = stream(900, 80.0, usize::MAX, 0.0, 11);
            let mut decisions = Vec::new();
            for i in 0..t.len() {
                let (x, y) = edit(i, fx[i], fy[i]);
                decisions.push(d.push(t[i], x, y).unwrap());
            }
            assert_eq!(d.alarm(), Some((399, AlarmReason::UnstableWindow)), "{what}");
            assert!(decisions[..399].iter().all(|d| d.state == State::WarmingUp), "{what}");
            assert!(decisions[399..].iter().all(|d| d.state == State::Proximity && d.fault()), "{what}");
            assert!(matches!(d.last_refit_error(), Some(GrainsError::UnstableWindow { .. })), "{what}");
            assert!(d.last_fit().is_none_or(|f| f.at_sample > 400), "{what}: armed on it");
        }
        // A stationary window scores far below the limit.
        let (_, fx, fy) = stream(400, 80.0, usize::MAX, 0.0, 11);
        let f: Vec<f64> = fx.iter().zip(&fy).map(|(x, y)| force_pattern(*x, *y)).collect();
        let s = crate::refit::window_instability(&f, 80.0);
        assert!(s < DEFAULT_UNSTABLE_WINDOW_MADS / 2.0, "{s}");
    }

    #[test]
    fn a_lead_in_keeps_the_start_up_ramp_out_of_the_first_window() {
        // A smooth drag (1.5 N, a pattern of ±0.06 N and 0.03 N of noise, as in the test bed's
        // sand) from a probe starting from rest: from 0 N to the pattern over 6 samples.
        let ramp = |i: usize, x: f64, y: f64| {
            let k = (i as f64 / 6.0).min(1.0);
            (k * x, k * y)
        };
        let mut rng = Rng::new(11);
        let (mut t, mut fx, mut fy) = (vec![], vec![], vec![]);
        for i in 0..900 {
            let phase = 2.0 * PI * i as f64 / 80.0;
            let mag = 1.5 + 0.06 * phase.sin() + 0.03 * rng.normal();
            t.push(i as f64 / 62.5);
            fx.push(mag * phase.cos());
            fy.push(mag * phase.sin());
        }
        let run = |lead_in: usize| {
            let mut c = cfg(true);
            c.lead_in = lead_in;
            let mut d = ProximityDetector::new(c).unwrap();
            let decisions: Vec<Decision> = (0..t.len())
                .map(|i| {
                    let (x, y) = ramp(i, fx[i], fy[i]);
                    d.push(t[i], x, y).unwrap()
                })
                .collect();
            (d, decisions)
        };
        // Learnt, the ramp is an outlier to the stationarity check: the detector does not arm.
        let (d, _) = run(0);
        assert_eq!(d.alarm(), Some((399, AlarmReason::UnstableWindow)));
        // Kept out, the first window is the pattern: it arms 16 samples later and stays clear.
        let (d, decisions) = run(16);
        assert_eq!(d.alarm(), None);
        // (the schedule counts the 884 samples after the lead-in: fits at 400, 600 and 800)
        assert_eq!((d.refits(), d.last_fit().map(|f| f.at_sample)), (3, Some(800)));
        assert!(decisions[..416].iter().all(|d| d.state == State::WarmingUp && d.z.is_nan()));
        assert!(decisions[416..].iter().all(|d| d.state == State::Clear));
        // The lead-in still checks every sample: a force at the limit inside it stops.
        let mut c = cfg(true);
        c.lead_in = 16;
        let mut d = ProximityDetector::new(c).unwrap();
        d.push(0.0, 1.0, 0.0).unwrap();
        assert_eq!(d.push(0.016, 400.0, 0.0).unwrap().alarm, Some((1, AlarmReason::ForceLimit)));
        // and reset starts it again
        d.reset();
        assert_eq!(d.push(0.0, 1.0, 0.0).unwrap().state, State::WarmingUp);
        let mut c = cfg(true);
        c.lead_in = MAX_WINDOW + 1;
        assert!(ProximityDetector::new(c).is_err());
    }

    #[test]
    fn two_sided_monitoring_stops_on_a_force_drop() {
        let drop = |i: usize, x: f64, y: f64| if i >= 700 { (0.2 * x, 0.2 * y) } else { (x, y) };
        assert_eq!(run_edited(cfg(false), 900, drop).stop, None);
        let mut c = cfg(false);
        c.two_sided = true;
        let (at, reason) = run_edited(c, 900, drop).stop.expect("a stop");
        assert_eq!(reason, AlarmReason::ForceDrop);
        assert!((700..705).contains(&at), "{at}");
        assert!(!reason.is_fault());
    }

    #[test]
    fn a_refit_over_its_budget_keeps_the_model_and_the_horizon_decides() {
        let mut c = cfg(true);
        c.refit_budget_s = Some(1e-9);
        let (t, fx, fy) = stream(700, 80.0, usize::MAX, 0.0, 3);
        let mut d = ProximityDetector::new(c).unwrap();
        let r = d.run(&t, &fx, &fy).unwrap();
        assert!(matches!(d.last_refit_error(), Some(GrainsError::OverBudget { .. })));
        assert_eq!(d.refits(), 0);
        assert_eq!(r.stop, Some((400, AlarmReason::ModelFault)));
        // An over-budget refit is tried again at the next scheduled refit (samples 400 and
        // 600 of 700, stride 200), not at every sample, where each retry would spend the
        // budget again.
        let mut d = ProximityDetector::new(c).unwrap();
        let failed: Vec<usize> = (0..t.len()).filter(|&i| d.push(t[i], fx[i], fy[i]).unwrap().refit_failed).collect();
        assert_eq!(failed, vec![399, 599], "{failed:?}");
        // An evaluation budget as well.
        let mut c = cfg(true);
        c.gp.options.max_evaluations = 2;
        let mut d = ProximityDetector::new(c).unwrap();
        d.run(&t, &fx, &fy).unwrap();
        assert!(matches!(d.last_refit_error(), Some(GrainsError::OverBudget { max_evaluations: 2, .. })));
    }

    #[test]
    fn hyperparameter_bounds_and_checks_are_validated() {
        let bad: [fn(&mut DetectorConfig); 9] = [
            |c| c.gp.bounds.lower[crate::kernel::LENGTH_SCALE] = 1e-5,
            |c| c.gp.bounds.upper[crate::kernel::VARIANCE] = 1e300,
            |c| c.gp.bounds.lower[crate::kernel::NOISE_LEVEL] = 1e-20,
            |c| c.refit_budget_s = Some(0.0),
            |c| c.dead_samples = Some(1),
            |c| c.stuck_samples = MAX_WINDOW + 1,
            |c| c.stuck_spread_n = Some(f64::NAN),
            |c| c.unstable_window_mads = Some(-1.0),
            |c| c.gp.options.max_evaluations = 0,
        ];
        for (i, f) in bad.iter().enumerate() {
            let mut c = cfg(true);
            f(&mut c);
            assert!(matches!(ProximityDetector::new(c), Err(GrainsError::InvalidArgument { .. })), "case {i}");
        }
    }

    #[test]
    fn bad_settings_are_errors() {
        let mut c = cfg(true);
        c.window = 1;
        assert!(ProximityDetector::new(c).is_err());
        let mut c = cfg(true);
        c.stride = c.horizon + 1;
        assert!(ProximityDetector::new(c).is_err());
        let mut c = cfg(true);
        c.window = MAX_WINDOW + 1;
        assert!(ProximityDetector::new(c).is_err());
        assert!(ForceThresholdDetector::new(-1.0, None).is_err());
    }

    #[test]
    fn the_recent_samples_stay_contiguous_across_the_wrap() {
        let mut r = Recent::new(3);
        for i in 0..20 {
            r.push(i as f64);
            if i >= 2 {
                let want = [(i - 2) as f64, (i - 1) as f64, i as f64];
                assert_eq!(r.window(), &want, "after {i}");
            }
        }
        r.clear();
        (0..3).for_each(|i| r.push(10.0 + i as f64));
        assert_eq!(r.window(), &[10.0, 11.0, 12.0]);
    }

    #[test]
    fn baseline_stops_at_the_threshold() {
        let mut b = ForceThresholdDetector::new(15.0, None).unwrap();
        let t = [0.0, 0.016, 0.032, 0.048];
        let fx = [3.0, 9.0, 12.0, 1.0];
        let fy = [4.0, 12.0, 9.0, 1.0];
        let r = b.run(&t, &fx, &fy).unwrap();
        assert_eq!(r.stop, Some((1, AlarmReason::ForceLimit)));
        assert_eq!(r.force_n, vec![5.0, 15.0, 15.0, 2f64.sqrt()]);
    }
}
