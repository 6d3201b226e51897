//! The refitter: the refit schedule, the training and test grids, the horizon of predictions and
//! the refit itself, written once for both detectors. [`crate::detector::ProximityDetector`]
//! calls it inline from `push`; [`crate::live::LiveDetector`]'s worker thread owns one.
//!
//! A refit at sample count n fits samples n−M..n−1 as inputs 1..M and predicts inputs
//! M+1..M+M*, which score samples n..n+M*−1. Tuned refits are warm-started from the previous
//! refit's optimum. With fixed hyperparameters (and no `normalize_y`) on the spectral engine the
//! refit does not rebuild the model: a [`SlidingWindow`] is moved from the previous refit's
//! window to this one, O(D) per sample, and predicts the mean in O(M*·D); the posterior std does
//! not depend on the data and is computed once.
//!
//! The first window is checked before the detector arms on it ([`window_instability`]): a step
//! or an outlier in it would be learned as the normal pattern.

use crate::error::{GrainsError, Result};
use crate::gp::{FittedGp, GpConfig};
use crate::kernel::Hyper;
use crate::spectral::SlidingWindow;

/// What a refit found.
#[derive(Debug, Clone, Copy)]
pub struct FitInfo {
    /// The sample index whose arrival triggered the refit (the last training sample + 1).
    pub at_sample: usize,
    /// Hyperparameters of the model.
    pub hyper: Hyper,
    /// Its log marginal likelihood.
    pub log_marginal_likelihood: f64,
    /// LML evaluations the optimiser used.
    pub evaluations: usize,
}

/// The predictions of one refit for samples `first..first + mean.len()` (μ*, σ*), with what the
/// refit found or why it failed (the live worker publishes both through one slot).
#[derive(Debug, Clone)]
pub(crate) struct Horizon {
    pub(crate) first: usize,
    pub(crate) mean: Vec<f64>,
    pub(crate) std: Vec<f64>,
    pub(crate) info: Option<FitInfo>,
    pub(crate) error: Option<GrainsError>,
}

impl Horizon {
    /// An empty horizon of `len` samples.
    pub(crate) fn new(len: usize) -> Self {
        Self { first: 0, mean: vec![0.0; len], std: vec![0.0; len], info: None, error: None }
    }

    /// (μ*, σ*) of sample `k`, if this horizon covers it.
    pub(crate) fn at(&self, k: usize) -> Option<(f64, f64)> {
        let i = k.checked_sub(self.first).filter(|&i| i < self.mean.len())?;
        Some((self.mean[i], self.std[i]))
    }
}

/// When refits are due: once the first window of M samples is in, then every `stride` samples.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Schedule {
    window: usize,
    stride: usize,
}

impl Schedule {
    pub(crate) fn new(window: usize, stride: usize) -> Self {
        Self { window, stride }
    }

    /// Whether a refit is due once `n` samples have reached the model.
    pub(crate) fn is_due(&self, n: usize) -> bool {
        n >= self.window && (n - self.window) % self.stride == 0
    }
}

/// The refit of both detectors: the GP settings, the grids, the warm start and the sliding
/// window.
#[derive(Debug, Clone)]
pub(crate) struct Refitter {
    schedule: Schedule,
    optimize: bool,
    gp: GpConfig,
    /// Fixed hyperparameters (no `normalize_y`) on the spectral engine.
    slides: bool,
    /// Inputs 1..M.
    train_t: Vec<f64>,
    /// Inputs M+1..M+M*.
    test_t: Vec<f64>,
    /// The last refit's hyperparameters: the warm start of the next tuned refit.
    hyper: Hyper,
    /// The sliding window and the sample count n of the window it holds (samples n−M..n−1).
    sliding: Option<(SlidingWindow, usize)>,
    /// The posterior std over the horizon of `sliding` (it does not depend on the data).
    sliding_std: Vec<f64>,
    /// Refuse a first window whose instability exceeds this many robust standard deviations.
    unstable_window_mads: Option<f64>,
    /// A window has passed the stationarity check since the reset.
    armed: bool,
}

/// Default limit of [`window_instability`] for the first window: 10 robust standard deviations.
/// A stationary window scores about 1 when its force pattern dominates and 4–5 when the sensor
/// noise does (the largest of M Gaussian deviations), so 10 leaves a margin of two; a +50 N step
/// or outlier on a pattern of a few newtons scores in the tens to hundreds.
pub const DEFAULT_UNSTABLE_WINDOW_MADS: f64 = 10.0;

/// Widest running median [`window_instability`] takes (samples): 65 s at 62.5 Hz, above every
/// period of the paper's spirals (T = 125–439). The median must span a whole period, or it
/// follows the force pattern and the pattern's own swing reads as a step.
const MAX_MEDIAN_WIDTH: usize = 4095;

/// How far a window is from stationary, in robust standard deviations: the running median over
/// one force period (`period` samples, at most 4095) is the local level of the force;
/// the statistic is the larger of the largest |sample − level| (an outlier) and the range of the
/// level away from the edges (a step or a drift), divided by 1.4826 × the median |sample − level|
/// (the MAD: the pattern's and the noise's robust spread). 0 for fewer than 8 samples; ∞ if
/// the spread is 0 but the window is not constant.
pub fn window_instability(y: &[f64], period: f64) -> f64 {
    let m = y.len();
    if m < 8 {
        return 0.0;
    }
    let w = ((period.round().max(3.0).min(MAX_MEDIAN_WIDTH as f64)) as usize).min(m / 2) | 1;
    let h = w / 2;
    let mut buf = Vec::with_capacity(w);
    let level: Vec<f64> = (0..m)
        .map(|i| {
            buf.clear();
            buf.extend_from_slice(&y[i.saturating_sub(h)..(i + h + 1).min(m)]);
            let mid = buf.len() / 2;
            *buf.select_nth_unstable_by(mid, f64::total_cmp).1
        })
        .collect();
    let mut dev: Vec<f64> = y.iter().zip(&level).map(|(v, l)| (v - l).abs()).collect();
    let largest = dev.iter().copied().fold(0.0, f64::max);
    let mid = m / 2;
    let scale = 1.4826 * *dev.select_nth_unstable_by(mid, f64::total_cmp).1;
    let inner = &level[h..m - h];
    let (lo, hi) = inner.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| (lo.min(v), hi.max(v)));
    let stat = largest.max(hi - lo);
    if scale > 0.0 {
        stat / scale
    } else if stat > 0.0 {
        f64::INFINITY
    } else {
        0.0
    }
}

impl Refitter {
    /// A refitter for window M, horizon M*, refits every `stride` samples, tuned or fixed; the
    /// first window is refused when its [`window_instability`] exceeds `unstable_window_mads`.
    pub(crate) fn new(
        window: usize,
        horizon: usize,
        stride: usize,
        optimize: bool,
        gp: GpConfig,
        unstable_window_mads: Option<f64>,
    ) -> Self {
        Self {
            schedule: Schedule::new(window, stride),
            optimize,
            slides: !optimize && !gp.normalize_y && crate::gp::uses_features(gp.engine, window, &gp.hyper),
            train_t: (1..=window).map(|i| i as f64).collect(),
            test_t: (1..=horizon).map(|i| (window + i) as f64).collect(),
            hyper: gp.hyper,
            sliding: None,
            sliding_std: vec![0.0; horizon],
            unstable_window_mads,
            armed: false,
            gp,
        }
    }

    /// The refit schedule.
    pub(crate) fn schedule(&self) -> Schedule {
        self.schedule
    }

    /// Whether the refits use a sliding window, and it is built.
    #[cfg(test)]
    pub(crate) fn sliding(&self) -> bool {
        self.sliding.is_some()
    }

    /// Forgets the warm start and the sliding window.
    pub(crate) fn reset(&mut self) {
        self.hyper = self.gp.hyper;
        self.sliding = None;
        self.armed = false;
    }

    /// Fits `window` (samples n−M..n−1, oldest first) and predicts samples n..n+M*−1 into `out`
    /// (`out.first` is set to n; on failure its predictions are unspecified).
    pub(crate) fn refit(&mut self, n: usize, window: &[f64], out: &mut Horizon) -> Result<FitInfo> {
        out.first = n;
        if !self.armed {
            if let Some(limit) = self.unstable_window_mads {
                let statistic = window_instability(window, self.gp.hyper.periodicity);
                if statistic.is_nan() || statistic > limit {
                    return Err(GrainsError::UnstableWindow { at_sample: n, statistic, limit });
                }
            }
            self.armed = true;
        }
        if self.slides {
            return self.refit_sliding(n, window, out);
        }
        let warm = self.optimize.then_some(self.hyper);
        let gp = FittedGp::fit(&self.gp, &self.train_t, window, self.optimize, warm)?;
        gp.predict_into(&self.test_t, &mut out.mean, Some(&mut out.std))?;
        self.hyper = gp.hyper();
        Ok(FitInfo {
            at_sample: n,
            hyper: gp.hyper(),
            log_marginal_likelihood: gp.log_marginal_likelihood(),
            evaluations: gp.evaluations(),
        })
    }

    /// The refit from the sliding window: moved on by the samples since its last refit (the
    /// newest of `window`), or rebuilt from `window` when it is missing, behind by more than a
    /// window, or a sample does not go in. Exact recomputes every M moves bound the rounding
    /// drift of the updates.
    fn refit_sliding(&mut self, n: usize, window: &[f64], out: &mut Horizon) -> Result<FitInfo> {
        let m = window.len();
        let moved = match &mut self.sliding {
            Some((w, at)) if *at <= n && n - *at <= m => {
                let fresh = &window[m - (n - *at)..];
                *at = n;
                fresh.iter().all(|&y| w.push(y).is_ok())
            }
            _ => false,
        };
        if !moved {
            self.sliding = None;
            let w = SlidingWindow::new(self.gp.hyper, self.gp.alpha, window, m)?;
            w.predict_std_into(&self.test_t, &mut self.sliding_std)?;
            self.sliding = Some((w, n));
        }
        let (w, _) = self.sliding.as_mut().expect("just built");
        let lml = w.log_marginal_likelihood();
        if !lml.is_finite() {
            return Err(GrainsError::NonFiniteObjective { theta: self.gp.hyper.theta() });
        }
        w.predict_mean_into(&self.test_t, &mut out.mean)?;
        out.std.copy_from_slice(&self.sliding_std);
        Ok(FitInfo { at_sample: n, hyper: self.gp.hyper, log_marginal_likelihood: lml, evaluations: 0 })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gp::Engine;

    fn stream(n: usize) -> Vec<f64> {
        (0..n)
            .map(|i| {
                let phase = 2.0 * std::f64::consts::PI * i as f64 / 61.7;
                3.0 + phase.sin() + 0.05 * ((i as f64 * 12.9898).sin() * 43_758.545_3).fract()
            })
            .collect()
    }

    fn refitter(engine: Engine) -> Refitter {
        let gp = GpConfig { engine, ..GpConfig::new(Hyper::new(1.0, 1.5, 61.7, 0.05).unwrap()).unwrap() };
        Refitter::new(200, 50, 10, false, gp, None)
    }

    #[test]
    fn the_schedule_starts_after_the_first_window_and_repeats_every_stride() {
        let s = Schedule::new(200, 10);
        let due: Vec<usize> = (0..260).filter(|&n| s.is_due(n)).collect();
        assert_eq!(due, vec![200, 210, 220, 230, 240, 250]);
    }

    /// The sliding window follows any sequence of refits: moved on by up to a window it equals a
    /// rebuild to rounding, and further on (a live worker that skipped requests) it is rebuilt.
    #[test]
    fn the_sliding_window_catches_up_or_is_rebuilt() {
        let y = stream(2000);
        let m = 200;
        let mut r = refitter(Engine::Auto);
        assert!(r.slides);
        let mut out = Horizon::new(50);
        for n in [200, 210, 215, 300, 399, 1000, 1001] {
            let info = r.refit(n, &y[n - m..n], &mut out).unwrap();
            assert_eq!((out.first, info.at_sample, info.evaluations), (n, n, 0));
            let mut fresh = refitter(Engine::Auto);
            let mut reference = Horizon::new(50);
            let want = fresh.refit(n, &y[n - m..n], &mut reference).unwrap();
            let rel = (info.log_marginal_likelihood - want.log_marginal_likelihood).abs()
                / want.log_marginal_likelihood.abs();
            assert!(rel <= 1e-10, "n {n}: {info:?} vs {want:?}");
            for j in 0..50 {
                assert!((out.mean[j] - reference.mean[j]).abs() <= 1e-9, "n {n} mean {j}");
                assert_eq!(out.std[j].to_bits(), reference.std[j].to_bits(), "n {n} std {j}");
            }
            if n == 1000 {
                // More than a window on: rebuilt, so exactly the fresh refit.
                assert_eq!(info.log_marginal_likelihood.to_bits(), want.log_marginal_likelihood.to_bits());
            }
        }
        assert!(r.sliding());
        r.reset();
        assert!(!r.sliding());
    }

    #[test]
    fn a_failed_refit_keeps_the_sliding_window_in_step() {
        let mut y = stream(700);
        y[250] = 1e160; // the likelihood of any window holding it overflows
        let m = 200;
        let mut r = refitter(Engine::Auto);
        let mut out = Horizon::new(50);
        r.refit(200, &y[..200], &mut out).unwrap();
        for n in [260, 300, 450] {
            let e = r.refit(n, &y[n - m..n], &mut out);
            assert!(matches!(e, Err(GrainsError::NonFiniteObjective { .. })), "n {n}: {e:?}");
        }
        // Once sample 250 has left the window the refits succeed again, as a fresh one does.
        for n in [451, 460] {
            let info = r.refit(n, &y[n - m..n], &mut out).unwrap();
            let want = refitter(Engine::Auto).refit(n, &y[n - m..n], &mut Horizon::new(50)).unwrap();
            let rel = (info.log_marginal_likelihood - want.log_marginal_likelihood).abs()
                / want.log_marginal_likelihood.abs();
            assert!(rel <= 1e-10, "n {n}: {info:?} vs {want:?}");
        }
    }
}
