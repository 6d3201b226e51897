//! The feature factorisation: the one place where the Fourier–Bessel features meet the
//! hyperparameters.
//!
//! The ESS matrix is exactly Ψ Ψᵀ with Ψ = Φ·diag(a), Φ the unweighted basis of
//! [`crate::basis`] and a_c = √(σp² w_n) the amplitudes of the Bessel weights
//! ([`crate::kernel::BesselWeights`]). With s = σw² + alpha, K = ΨΨᵀ + sI is solved through the
//! small (2J+1)×(2J+1) matrix A = sI + ΨᵀΨ: the Woodbury identity gives ΨᵀK⁻¹ = A⁻¹Ψᵀ, the
//! matrix determinant lemma log|K| = (M − D) log s + log|A|, and the posterior variance at t* is
//! σw² + tail + s‖L⁻¹ψ*‖² (L the Cholesky factor of A, `tail` the ESS variance the truncated
//! series leaves out).
//!
//! [`FeatureFactor`] holds that factorisation; the GP's features engine ([`crate::gp`]) and the
//! sliding window ([`crate::spectral::SlidingWindow`]) both build and use it.

use crate::basis::basis_row;
use crate::error::{GrainsError, Result};
use crate::kernel::{BesselWeights, Hyper};
use crate::linalg;
use faer::linalg::solvers::{Llt, Solve};
use faer::{Mat, MatMut, MatRef};
use std::f64::consts::PI;

/// Largest feature order J the features accept (l ≳ 0.07).
pub const MAX_FEATURE_ORDER: usize = 400;

/// The Bessel weights of `length_scale`, or the error saying it needs more than
/// [`MAX_FEATURE_ORDER`] terms; `remedy` tells the caller's way out.
pub fn bessel_weights(length_scale: f64, remedy: &str) -> Result<BesselWeights> {
    BesselWeights::new(length_scale, MAX_FEATURE_ORDER).ok_or_else(|| GrainsError::InvalidArgument {
        name: "length_scale",
        reason: format!("{length_scale} needs more than {MAX_FEATURE_ORDER} Fourier-Bessel terms; {remedy}"),
    })
}

/// The amplitudes a_c = √(σp² w_n) of the feature columns (Ψ = Φ·diag(a)); column c is
/// harmonic ⌈c/2⌉.
pub fn amplitudes(h: &Hyper, w: &BesselWeights) -> Vec<f64> {
    (0..2 * w.order() + 1).map(|c| (h.variance * w.w[c.div_ceil(2)]).sqrt()).collect()
}

/// The Cholesky factorisation of A = sI + ΨᵀΨ at one set of hyperparameters, and what the
/// likelihood and the predictions need besides.
#[derive(Debug, Clone)]
pub struct FeatureFactor {
    weights: BesselWeights,
    amp: Vec<f64>,
    /// s = σw² + alpha.
    s: f64,
    noise_level: f64,
    /// The ESS variance beyond the truncated series, σp² (1 − Σ w_n), clipped at 0.
    tail: f64,
    omega: f64,
    llt: Llt<f64>,
    log_det_a: f64,
}

impl FeatureFactor {
    /// Factors A = sI + diag(a) G diag(a) from the Gram matrix G = ΦᵀΦ of the inputs (its
    /// leading D×D block is used, D = 2J+1); returns the factor and the jitter its Cholesky
    /// needed.
    pub fn new(h: &Hyper, alpha: f64, weights: BesselWeights, gram: MatRef<'_, f64>) -> Result<(Self, f64)> {
        let d = 2 * weights.order() + 1;
        let amp = amplitudes(h, &weights);
        let s = h.noise_level + alpha;
        let a = Mat::from_fn(d, d, |i, j| amp[i] * gram[(i, j)] * amp[j] + if i == j { s } else { 0.0 });
        let (llt, jitter) = linalg::cholesky(a)?;
        let log_det_a = linalg::log_det(&llt);
        let tail = h.variance * (1.0 - weights.w.iter().sum::<f64>()).max(0.0);
        let omega = 2.0 * PI / h.periodicity;
        Ok((Self { weights, amp, s, noise_level: h.noise_level, tail, omega, llt, log_det_a }, jitter))
    }

    /// The number of features D = 2J + 1.
    pub fn features(&self) -> usize {
        self.amp.len()
    }
    /// The feature order J.
    pub fn order(&self) -> usize {
        self.weights.order()
    }
    /// The Bessel weights.
    pub fn weights(&self) -> &BesselWeights {
        &self.weights
    }
    /// The amplitudes a.
    pub fn amplitudes(&self) -> &[f64] {
        &self.amp
    }
    /// s = σw² + alpha.
    pub fn s(&self) -> f64 {
        self.s
    }
    /// ω = 2π/T.
    pub fn omega(&self) -> f64 {
        self.omega
    }
    /// The Cholesky factor of A.
    pub fn llt(&self) -> &Llt<f64> {
        &self.llt
    }

    /// β = A⁻¹Ψᵀy from Φᵀy (its leading D entries), a D × 1 column. By the Woodbury identity it
    /// is also Ψᵀα, α = K⁻¹y.
    pub fn solve_beta(&self, phi_y: &[f64]) -> Mat<f64> {
        let mut beta = Mat::from_fn(self.amp.len(), 1, |c, _| self.amp[c] * phi_y[c]);
        self.llt.solve_in_place(beta.as_mut());
        beta
    }

    /// The log marginal likelihood of `m` training points whose quadratic form yᵀK⁻¹y is
    /// `quad`: −½ quad − ½ log|K| − M/2 log 2π, log|K| = (M − D) log s + log|A| (the matrix
    /// determinant lemma).
    pub fn log_marginal_likelihood(&self, quad: f64, m: usize) -> f64 {
        let d = self.amp.len();
        let logdet = (m as f64 - d as f64) * self.s.ln() + self.log_det_a;
        -0.5 * quad - 0.5 * logdet - 0.5 * m as f64 * (2.0 * PI).ln()
    }

    /// Writes the features ψ(t*) = a ⊙ φ(t*) of each input as a column of `rows` (D × len).
    pub fn feature_rows(&self, t_star: &[f64], mut rows: MatMut<'_, f64>) {
        let (amp, order) = (&self.amp, self.weights.order());
        for (j, &tj) in t_star.iter().enumerate() {
            basis_row(tj, self.omega, order, |c, v| rows[(c, j)] = amp[c] * v);
        }
    }

    /// The posterior variance, including the white-noise level, of each column ψ* of `rows`
    /// (filled by [`FeatureFactor::feature_rows`]; solved in place): out_j = σw² + tail +
    /// s‖L⁻¹ψ*_j‖², from k** − ψ*ᵀ(I − sA⁻¹)ψ*.
    pub fn variance_of_rows(&self, mut rows: MatMut<'_, f64>, out: &mut [f64]) {
        linalg::solve_lower_in_place(&self.llt, rows.as_mut());
        let d = self.amp.len();
        for (j, o) in out.iter_mut().enumerate() {
            let vv: f64 = (0..d).map(|c| rows[(c, j)] * rows[(c, j)]).sum();
            *o = self.noise_level + self.tail + self.s * vv;
        }
    }
}
