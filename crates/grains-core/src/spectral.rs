//! The spectral engine's sliding window: the detector's moving window at fixed
//! hyperparameters, solved with the Fourier–Bessel features.
//!
//! [`SlidingWindow`] factors A = sI + ΨᵀΨ once ([`crate::features::FeatureFactor`]) and moves
//! the window by one sample by updating Φᵀy in O(D) (a rotation), instead of rebuilding it in
//! O(M·D).
//!
//! The Fourier basis and its products live in [`crate::basis`]; they are re-exported here, where
//! they were first published.

use crate::error::{check_finite, check_non_negative, GrainsError, Result};
use crate::features::{bessel_weights, FeatureFactor};
use crate::kernel::Hyper;
use faer::Mat;

pub use crate::basis::{basis, basis_row, dot, grid_gram, Grid, PeriodProducts};
/// Samples beyond this multiple of the window's RMS are not updated in and out but recomputed.
const DYNAMIC_RANGE: f64 = 100.0;

/// The detector's moving window at fixed hyperparameters, solved with the features on the inputs
/// 1..M: the Cholesky of A = sI + ΨᵀΨ is computed once, and moving the window by one sample
/// updates Φᵀy in O(D) — with the window re-indexed as 1..M, Σ_k φ(k) y_{k+1} =
/// R⁻¹(Φᵀy − φ(1) y₁ + φ(M+1) y_{M+1}), R the rotation of every harmonic by nω. Every
/// `recompute_every` moves Φᵀy and Σy² are recomputed exactly from the window, which bounds the
/// rounding drift of the updates.
#[derive(Debug, Clone)]
pub struct SlidingWindow {
    hyper: Hyper,
    factor: FeatureFactor,
    /// The window, oldest first, as a ring starting at `head`.
    ring: Vec<f64>,
    head: usize,
    phi_y: Vec<f64>,
    sum_y2: f64,
    /// cos nω, sin nω per harmonic (index n).
    rot: Vec<(f64, f64)>,
    /// φ(M+1), φ(1): the basis at the inputs entering and leaving.
    phi_first: Vec<f64>,
    phi_next: Vec<f64>,
    moves: usize,
    recompute_every: usize,
    scratch: Vec<f64>,
}

impl SlidingWindow {
    /// A window of `y` (its length is M) at fixed hyperparameters `hyper` (periodicity in
    /// samples), with `alpha` added to the diagonal (scikit-learn's `alpha`). `recompute_every`
    /// ≥ 1 moves between exact recomputes.
    pub fn new(hyper: Hyper, alpha: f64, y: &[f64], recompute_every: usize) -> Result<Self> {
        hyper.validate()?;
        check_finite("y", y)?;
        let m = y.len();
        if m < 2 {
            return Err(GrainsError::InvalidArgument {
                name: "y",
                reason: format!("needs at least 2 samples, got {m}"),
            });
        }
        if recompute_every == 0 {
            return Err(GrainsError::InvalidArgument { name: "recompute_every", reason: "must be >= 1".into() });
        }
        check_non_negative("alpha", alpha)?;
        let weights = bessel_weights(hyper.length_scale, "use a larger length scale")?;
        let order = weights.order();
        let d = 2 * order + 1;
        let omega = 2.0 * std::f64::consts::PI / hyper.periodicity;
        let grid = Grid { start: 1.0, step: 1.0, len: m };
        let (gram, _) = grid_gram(&grid, omega, order);
        let (factor, _) = FeatureFactor::new(&hyper, alpha, weights, gram.as_ref())?;
        let rot = (0..=order).map(|n| ((n as f64 * omega).cos(), (n as f64 * omega).sin())).collect();
        let mut phi_first = vec![0.0; d];
        let mut phi_next = vec![0.0; d];
        basis_row(1.0, omega, order, |c, v| phi_first[c] = v);
        basis_row((m + 1) as f64, omega, order, |c, v| phi_next[c] = v);
        let mut w = Self {
            hyper,
            factor,
            ring: y.to_vec(),
            head: 0,
            phi_y: vec![0.0; d],
            sum_y2: 0.0,
            rot,
            phi_first,
            phi_next,
            moves: 0,
            recompute_every,
            scratch: vec![0.0; d],
        };
        w.recompute();
        Ok(w)
    }

    /// The window length M.
    pub fn len(&self) -> usize {
        self.ring.len()
    }
    /// Always false (a window holds at least 2 samples).
    pub fn is_empty(&self) -> bool {
        false
    }
    /// The number of features D = 2J + 1.
    pub fn features(&self) -> usize {
        self.factor.features()
    }
    /// The hyperparameters.
    pub fn hyper(&self) -> Hyper {
        self.hyper
    }
    /// The window's samples, oldest first.
    pub fn window(&self) -> impl Iterator<Item = f64> + '_ {
        self.ring[self.head..].iter().chain(&self.ring[..self.head]).copied()
    }

    /// Φᵀy and Σy² exactly from the window (O(M·D)).
    pub fn recompute(&mut self) {
        let (order, omega) = (self.factor.order(), self.factor.omega());
        let m = self.ring.len();
        self.phi_y.iter_mut().for_each(|v| *v = 0.0);
        let mut sum_y2 = 0.0;
        for k in 0..m {
            let y = self.ring[(self.head + k) % m];
            sum_y2 += y * y;
            let acc = &mut self.phi_y;
            basis_row((k + 1) as f64, omega, order, |c, v| acc[c] += v * y);
        }
        self.sum_y2 = sum_y2;
        self.moves = 0;
    }

    /// Moves the window by one sample: drops the oldest, appends `y` (O(D); an exact recompute
    /// every `recompute_every` moves). A sample more than 100× the window's RMS entering or
    /// leaving, or sums that stop being finite, also trigger an exact recompute: an update
    /// cannot take out a huge value again without losing the small ones' digits. A non-finite
    /// `y` is an error and changes nothing.
    pub fn push(&mut self, y: f64) -> Result<()> {
        if !y.is_finite() {
            return Err(GrainsError::NonFinite { name: "y", index: 0, value: y });
        }
        let m = self.ring.len();
        let old = self.ring[self.head];
        let rms = (self.sum_y2 / m as f64).sqrt();
        let outlier = !rms.is_finite() || old.abs().max(y.abs()) > DYNAMIC_RANGE * rms;
        self.ring[self.head] = y;
        self.head = (self.head + 1) % m;
        self.moves += 1;
        if outlier || self.moves >= self.recompute_every {
            self.recompute();
            return Ok(());
        }
        self.sum_y2 += y * y - old * old;
        // b ← R⁻¹ (b − φ(1) y_old + φ(M+1) y_new)
        let b = &mut self.phi_y;
        for c in 0..b.len() {
            b[c] += self.phi_next[c] * y - self.phi_first[c] * old;
        }
        // The constant column (n = 0) does not rotate.
        for n in 1..self.rot.len() {
            let (cw, sw) = self.rot[n];
            let (bc, bs) = (b[2 * n - 1], b[2 * n]);
            // cos(nω(k−1)) = cos(nωk) cos nω + sin(nωk) sin nω; sin(nω(k−1)) = sin cos − cos sin.
            b[2 * n - 1] = bc * cw + bs * sw;
            b[2 * n] = bs * cw - bc * sw;
        }
        if !(self.sum_y2.is_finite() && self.phi_y.iter().all(|v| v.is_finite())) {
            self.recompute();
        }
        Ok(())
    }

    /// The log marginal likelihood of the current window (O(D²)): yᵀK⁻¹y = (Σy² − (Ψᵀy)ᵀβ)/s
    /// with β = A⁻¹Ψᵀy (Woodbury), the rest by [`FeatureFactor::log_marginal_likelihood`].
    pub fn log_marginal_likelihood(&self) -> f64 {
        let (amp, d) = (self.factor.amplitudes(), self.factor.features());
        let beta = self.factor.solve_beta(&self.phi_y);
        let proj: f64 = (0..d).map(|c| amp[c] * self.phi_y[c] * beta[(c, 0)]).sum();
        let quad = (self.sum_y2 - proj) / self.factor.s();
        self.factor.log_marginal_likelihood(quad, self.ring.len())
    }

    /// Posterior mean at the inputs `t_star` (window inputs are 1..M), written into `mean`
    /// (O(D) per point after an O(D²) solve).
    pub fn predict_mean_into(&mut self, t_star: &[f64], mean: &mut [f64]) -> Result<()> {
        check_finite("t_star", t_star)?;
        crate::error::check_same_len("t_star", t_star.len(), "mean", mean.len())?;
        let (amp, d) = (self.factor.amplitudes(), self.factor.features());
        let beta = self.factor.solve_beta(&self.phi_y);
        // Ψᵀα = β (Woodbury: ΨᵀK⁻¹ = A⁻¹Ψᵀ); mean = ψ(t*)ᵀβ.
        for c in 0..d {
            self.scratch[c] = amp[c] * beta[(c, 0)];
        }
        let (order, omega) = (self.factor.order(), self.factor.omega());
        for (ts, out) in t_star.iter().zip(mean.iter_mut()) {
            let mut acc = 0.0;
            let w = &self.scratch;
            basis_row(*ts, omega, order, |c, v| acc += v * w[c]);
            *out = acc;
        }
        Ok(())
    }

    /// Posterior standard deviation at `t_star` (it does not depend on the data, so it stays
    /// the same while the window moves), including the white-noise level.
    pub fn predict_std_into(&self, t_star: &[f64], std: &mut [f64]) -> Result<()> {
        check_finite("t_star", t_star)?;
        crate::error::check_same_len("t_star", t_star.len(), "std", std.len())?;
        let mut rows = Mat::<f64>::zeros(self.factor.features(), t_star.len());
        self.factor.feature_rows(t_star, rows.as_mut());
        self.factor.variance_of_rows(rows.as_mut(), std);
        for out in std.iter_mut() {
            *out = out.sqrt();
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gp::{Engine, FittedGp, GpConfig};
    use std::f64::consts::PI;

    fn force(i: usize) -> f64 {
        let phase = 2.0 * PI * i as f64 / 61.7;
        3.0 + phase.sin() + 0.3 * (2.0 * phase + 0.4).cos() + 0.05 * ((i as f64 * 12.9898).sin() * 43_758.545_3).fract()
    }

    #[test]
    fn sliding_window_equals_a_rebuild() {
        let (m, h) = (300, Hyper::new(1.3, 0.9, 61.0, 0.01).unwrap());
        let stream: Vec<f64> = (0..m + 700).map(force).collect();
        // No recompute in 700 moves: the updates alone must stay exact.
        let mut w = SlidingWindow::new(h, 1e-10, &stream[..m], 10_000).unwrap();
        let cfg = GpConfig { engine: Engine::Dense, ..GpConfig::new(h).unwrap() };
        let t: Vec<f64> = (1..=m).map(|i| i as f64).collect();
        let t_star: Vec<f64> = (m + 1..m + 40).map(|i| i as f64).collect();
        for (moved, y) in stream[m..].iter().enumerate() {
            w.push(*y).unwrap();
            if (moved + 1) % 100 != 0 {
                continue;
            }
            let win = &stream[moved + 1..moved + 1 + m];
            assert!(w.window().zip(win).all(|(a, b)| a == *b));
            let rebuilt = FittedGp::fit(&cfg, &t, win, false, None).unwrap();
            let lml = w.log_marginal_likelihood();
            let reference = rebuilt.log_marginal_likelihood();
            assert!((lml - reference).abs() <= 1e-9 * reference.abs(), "after {moved}: {lml} vs {reference}");
            let (mr, sr) = rebuilt.predict(&t_star).unwrap();
            let mut mean = vec![0.0; t_star.len()];
            let mut std = vec![0.0; t_star.len()];
            w.predict_mean_into(&t_star, &mut mean).unwrap();
            w.predict_std_into(&t_star, &mut std).unwrap();
            for j in 0..t_star.len() {
                assert!((mean[j] - mr[j]).abs() <= 1e-9 * 4.0, "after {moved}, mean {j}: {} vs {}", mean[j], mr[j]);
                assert!((std[j] - sr[j]).abs() <= 1e-10, "after {moved}, std {j}: {} vs {}", std[j], sr[j]);
            }
        }
    }

    #[test]
    fn sliding_window_recompute_resets_the_drift() {
        let (m, h) = (200, Hyper::new(1.0, 1.5, 61.7, 0.05).unwrap());
        let stream: Vec<f64> = (0..m + 5000).map(force).collect();
        let mut updated = SlidingWindow::new(h, 0.0, &stream[..m], usize::MAX).unwrap();
        let mut periodic = SlidingWindow::new(h, 0.0, &stream[..m], 500).unwrap();
        for y in &stream[m..] {
            updated.push(*y).unwrap();
            periodic.push(*y).unwrap();
        }
        let exact = SlidingWindow::new(h, 0.0, &stream[5000..], 1).unwrap();
        let drift =
            |w: &SlidingWindow| w.phi_y.iter().zip(&exact.phi_y).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        // 5000 pure updates drift a little (linearly); the periodic recompute bounds the drift by
        // what its last 500 moves can add.
        assert!(drift(&updated) < 1e-9, "{}", drift(&updated));
        assert!(drift(&periodic) < 1e-10, "{}", drift(&periodic));
    }

    #[test]
    fn sliding_window_survives_a_huge_sample_entering_and_leaving() {
        let (m, h) = (100, Hyper::new(1.0, 1.5, 61.7, 0.05).unwrap());
        let mut stream: Vec<f64> = (0..m + 300).map(force).collect();
        stream[150] = 1e160; // finite but absurd: its square overflows
        let mut w = SlidingWindow::new(h, 0.0, &stream[..m], usize::MAX).unwrap();
        for y in &stream[m..m + 100] {
            w.push(*y).unwrap();
        }
        assert!(!w.log_marginal_likelihood().is_finite());
        for y in &stream[m + 100..] {
            w.push(*y).unwrap();
        }
        let exact = SlidingWindow::new(h, 0.0, &stream[300..], 1).unwrap();
        let (a, b) = (w.log_marginal_likelihood(), exact.log_marginal_likelihood());
        assert!((a - b).abs() <= 1e-10 * b.abs(), "{a} vs {b}");
        // A finite spike (its square is 1e20): subtracting it again would leave an error of
        // ≈ 1e20·ε in Σy², so it is recomputed instead.
        stream[150] = 1e10;
        let mut w = SlidingWindow::new(h, 0.0, &stream[..m], usize::MAX).unwrap();
        for y in &stream[m..] {
            w.push(*y).unwrap();
        }
        let a = w.log_marginal_likelihood();
        assert!((a - b).abs() <= 1e-10 * b.abs(), "{a} vs {b}");
    }

    #[test]
    fn sliding_window_rejects_bad_input() {
        let h = Hyper::new(1.0, 1.0, 20.0, 0.1).unwrap();
        assert!(SlidingWindow::new(h, 0.0, &[1.0], 10).is_err());
        assert!(SlidingWindow::new(h, 0.0, &[1.0, f64::NAN], 10).is_err());
        assert!(SlidingWindow::new(h, -1.0, &[1.0, 2.0], 10).is_err());
        assert!(SlidingWindow::new(h, 0.0, &[1.0, 2.0], 0).is_err());
        let mut w = SlidingWindow::new(h, 0.0, &[1.0, 2.0, 3.0], 10).unwrap();
        let before = w.log_marginal_likelihood();
        assert!(matches!(w.push(f64::INFINITY), Err(GrainsError::NonFinite { .. })));
        assert_eq!(w.log_marginal_likelihood(), before);
        assert!(w.predict_mean_into(&[1.0, 2.0], &mut [0.0]).is_err());
    }
}
