//! The covariance of the force pattern: ESS (eq:periodic_kernel) + White (eq:noise_kernel).
//!
//! `k(τ) = σp² · exp(−2 sin²(π τ / T) / l²) + σw² · [τ = 0]`, the same model as scikit-learn's
//! `ConstantKernel(σp²) * ExpSineSquared(l, T) + WhiteKernel(σw²)`. Hyperparameters are handled
//! in log space in scikit-learn's order: θ = ln [σp², l, T, σw²].
//!
//! # Fourier–Bessel features
//! With z = 1/l² and φ = 2πτ/T, exp(−2 sin²(φ/2)/l²) = e^{−z} e^{z cos φ}
//! = e^{−z} I₀(z) + 2 Σ_{n≥1} e^{−z} I_n(z) cos(nφ) (the Jacobi–Anger expansion), so the ESS
//! matrix is Ψ Ψᵀ with the features √(σp² w_n) [1 | cos(2πn t/T) | sin(2πn t/T)]. The scaled
//! Bessel weights w_n are computed from ratios by a backward recurrence and normalised by
//! Σ w_n = 1, which cannot overflow; the series is cut where the next weight is below 1e-17.

use crate::error::{check_positive, GrainsError, Result};
use std::f64::consts::PI;

/// Indices into θ (scikit-learn's order).
pub const VARIANCE: usize = 0;
/// Index of the length scale.
pub const LENGTH_SCALE: usize = 1;
/// Index of the periodicity.
pub const PERIODICITY: usize = 2;
/// Index of the white-noise level.
pub const NOISE_LEVEL: usize = 3;
/// Public names of the hyperparameters, in θ order.
pub const NAMES: [&str; 4] = ["variance", "length_scale", "periodicity", "noise_level"];

/// The four hyperparameters of ESS + White.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hyper {
    /// σp², the ESS variance.
    pub variance: f64,
    /// l, the ESS length scale.
    pub length_scale: f64,
    /// T, the ESS period (in the units of the inputs: samples for the detector).
    pub periodicity: f64,
    /// σw², the white-noise variance.
    pub noise_level: f64,
}

impl Hyper {
    /// Checked constructor: every value finite and > 0.
    pub fn new(variance: f64, length_scale: f64, periodicity: f64, noise_level: f64) -> Result<Self> {
        let h = Self { variance, length_scale, periodicity, noise_level };
        h.validate()?;
        Ok(h)
    }

    /// Checks every value is finite and > 0.
    pub fn validate(&self) -> Result<()> {
        for (name, v) in NAMES.iter().zip(self.to_array()) {
            check_positive(name, v)?;
        }
        Ok(())
    }

    /// [σp², l, T, σw²].
    pub fn to_array(&self) -> [f64; 4] {
        [self.variance, self.length_scale, self.periodicity, self.noise_level]
    }

    /// From [σp², l, T, σw²].
    pub fn from_array(a: [f64; 4]) -> Self {
        Self { variance: a[0], length_scale: a[1], periodicity: a[2], noise_level: a[3] }
    }

    /// θ = ln [σp², l, T, σw²].
    pub fn theta(&self) -> [f64; 4] {
        self.to_array().map(f64::ln)
    }

    /// From θ = ln [σp², l, T, σw²]; an error if any value is not finite or not > 0.
    pub fn from_theta(theta: [f64; 4]) -> Result<Self> {
        let h = Self::from_array(theta.map(f64::exp));
        h.validate()?;
        Ok(h)
    }

    /// The ESS part at lag τ.
    pub fn ess(&self, tau: f64) -> f64 {
        let s = (PI * tau / self.periodicity).sin();
        self.variance * (-2.0 * s * s / (self.length_scale * self.length_scale)).exp()
    }

    /// The ESS part at lag τ and its gradient with respect to ln σp², ln l, ln T
    /// (the white term's gradient is σw² on the diagonal and 0 elsewhere).
    pub fn ess_with_grad(&self, tau: f64) -> (f64, [f64; 3]) {
        let arg = PI * tau / self.periodicity;
        let (s, c) = arg.sin_cos();
        let l2 = self.length_scale * self.length_scale;
        let k = self.variance * (-2.0 * s * s / l2).exp();
        // d/d ln l of −2 s²/l² is 4 s²/l²; d/d ln T of −2 sin²(πτ/T)/l² is 4/l² · s c · arg.
        (k, [k, k * 4.0 * s * s / l2, k * 4.0 / l2 * s * c * arg])
    }
}

/// Box bounds on the hyperparameters, in natural units, as scikit-learn's `*_bounds`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds {
    /// Lower bounds [σp², l, T, σw²].
    pub lower: [f64; 4],
    /// Upper bounds [σp², l, T, σw²].
    pub upper: [f64; 4],
}

impl Bounds {
    /// scikit-learn's defaults (1e-5, 1e5) for the variance, length scale and noise level, and
    /// the period bounded to ±`period_fraction` around `periodicity` (the trajectory's T):
    /// unbounded periods let the optimiser jump to 2T or T/3.
    pub fn around_period(periodicity: f64, period_fraction: f64) -> Result<Self> {
        check_positive("periodicity", periodicity)?;
        if !(period_fraction.is_finite() && period_fraction > 0.0 && period_fraction < 1.0) {
            return Err(GrainsError::InvalidArgument {
                name: "period_fraction",
                reason: format!("must be in (0, 1), got {period_fraction}"),
            });
        }
        Ok(Self {
            lower: [1e-5, 1e-5, periodicity * (1.0 - period_fraction), 1e-5],
            upper: [1e5, 1e5, periodicity * (1.0 + period_fraction), 1e5],
        })
    }

    /// Checks 0 < lower ≤ upper < ∞ for every hyperparameter.
    pub fn validate(&self) -> Result<()> {
        for i in 0..4 {
            let (lo, hi) = (self.lower[i], self.upper[i]);
            if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && lo <= hi) {
                return Err(GrainsError::InvalidArgument {
                    name: bound_name(i),
                    reason: format!("needs 0 < low <= high < inf, got ({lo}, {hi})"),
                });
            }
        }
        Ok(())
    }

    /// ln of the bounds.
    pub fn log(&self) -> ([f64; 4], [f64; 4]) {
        (self.lower.map(f64::ln), self.upper.map(f64::ln))
    }

    /// Whether `h` lies inside the bounds.
    pub fn contains(&self, h: &Hyper) -> bool {
        let a = h.to_array();
        (0..4).all(|i| a[i] >= self.lower[i] && a[i] <= self.upper[i])
    }
}

fn bound_name(i: usize) -> &'static str {
    ["variance_bounds", "length_scale_bounds", "periodicity_bounds", "noise_level_bounds"][i]
}

/// Scaled Bessel weights of the Jacobi–Anger expansion of the ESS kernel.
#[derive(Debug, Clone)]
pub struct BesselWeights {
    /// w_0 = e^{−z} I₀(z), w_n = 2 e^{−z} I_n(z), n = 1..=J; Σ w_n = 1 − (tail < 1e-16).
    pub w: Vec<f64>,
    /// d ln w_n / d ln l.
    pub dlog_w_dlog_l: Vec<f64>,
}

/// Relative size of the first dropped weight.
const TAIL: f64 = 1e-17;

impl BesselWeights {
    /// Weights for length scale `l`, truncated after the last weight ≥ 1e-17; `None` if that
    /// needs more than `max_order` terms.
    pub fn new(length_scale: f64, max_order: usize) -> Option<Self> {
        let z = 1.0 / (length_scale * length_scale);
        // Start the backward recurrence well past the truncation point: the weights fall like
        // exp(−n²/2z) for n ≪ z and faster beyond, so n ≈ √(2z·ln 1e17) + margin suffices.
        let start = ((2.0 * z * 40.0).sqrt() + 2.0 * z.min(200.0) + 30.0).ceil() as usize;
        if start > 20 * max_order.max(1) + 200 {
            return None;
        }
        // r[n] = I_n / I_{n−1}, n = 1..=start, from r_n = 1 / (2n/z + r_{n+1}), r_{start+1} = 0.
        let mut r = vec![0.0; start + 2];
        for n in (1..=start).rev() {
            r[n] = 1.0 / (2.0 * n as f64 / z + r[n + 1]);
        }
        // Unnormalised scaled values v_n = I_n/I_0; normalise with v_0 + 2 Σ v_n = e^z I_0^{-1}·…
        let mut v = vec![1.0; start + 1];
        for n in 1..=start {
            v[n] = v[n - 1] * r[n];
        }
        let total: f64 = v[0] + 2.0 * v[1..].iter().sum::<f64>();
        let mut w: Vec<f64> =
            v.iter().enumerate().map(|(n, &x)| if n == 0 { x / total } else { 2.0 * x / total }).collect();
        let keep = w.iter().rposition(|&x| x >= TAIL).map_or(1, |i| i + 1);
        if keep > max_order + 1 {
            return None;
        }
        w.truncate(keep);
        // d ln(e^{−z} I_n)/dz = I_n'/I_n − 1 with I_0' = I_1, I_n' = (I_{n−1} + I_{n+1})/2;
        // dz/d ln l = −2z.
        let dlog_w_dlog_l = (0..keep)
            .map(|n| {
                let ratio = if n == 0 { r[1] } else { 0.5 * (1.0 / r[n] + r[n + 1]) };
                -2.0 * z * (ratio - 1.0)
            })
            .collect();
        Some(Self { w, dlog_w_dlog_l })
    }

    /// The truncation order J (there are 2J + 1 features).
    pub fn order(&self) -> usize {
        self.w.len() - 1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hyper() -> Hyper {
        Hyper::new(2.3, 0.8, 37.0, 0.05).unwrap()
    }

    #[test]
    fn gradients_match_finite_differences() {
        for (l, tau) in [(0.8, 5.3), (0.3, 11.0), (3.0, 90.1), (1.7, 0.4)] {
            let h = Hyper { length_scale: l, ..hyper() };
            let (_, g) = h.ess_with_grad(tau);
            let th = h.theta();
            for (i, gi) in g.iter().enumerate() {
                let step = 1e-6;
                let mut tp = th;
                let mut tm = th;
                tp[i] += step;
                tm[i] -= step;
                let fd =
                    (Hyper::from_theta(tp).unwrap().ess(tau) - Hyper::from_theta(tm).unwrap().ess(tau)) / (2.0 * step);
                assert!((fd - gi).abs() <= 1e-7 * (1.0 + gi.abs()), "l {l} τ {tau} θ{i}: {fd} vs {gi}");
            }
        }
    }

    #[test]
    fn bessel_series_reproduces_the_kernel() {
        for l in [0.2, 0.3, 1.0, 3.0, 50.0] {
            let bw = BesselWeights::new(l, 400).unwrap();
            let h = Hyper { length_scale: l, variance: 1.0, ..hyper() };
            for k in 0..200 {
                let tau = k as f64 * 0.731;
                let phi = 2.0 * PI * tau / h.periodicity;
                let series: f64 = bw.w.iter().enumerate().map(|(n, w)| w * (n as f64 * phi).cos()).sum();
                assert!((series - h.ess(tau)).abs() < 1e-15 * 8.0, "l {l} τ {tau}: {series} vs {}", h.ess(tau));
            }
        }
        assert_eq!(BesselWeights::new(0.3, 400).unwrap().order(), 33); // w_33 ≈ 3e-17
        assert!(BesselWeights::new(0.3, 10).is_none());
    }

    #[test]
    fn truncation_tail_is_below_1e_15_relative_over_the_length_scales() {
        // l from 0.08 (≈ 350 terms) to 1e4, 60 values log-spaced: the kept weights sum to 1
        // within 1e-15, and the series matches the kernel at every lag within 1e-15 of σp².
        for k in 0..60 {
            let l = 0.08 * (1e4f64 / 0.08).powf(k as f64 / 59.0);
            let bw = BesselWeights::new(l, 400).unwrap();
            let total: f64 = bw.w.iter().sum();
            assert!((total - 1.0).abs() <= 1e-15, "l {l}: Σw = {total}");
            let h = Hyper { length_scale: l, variance: 1.0, ..hyper() };
            for j in 0..97 {
                let tau = j as f64 * h.periodicity / 96.0;
                let phi = 2.0 * PI * tau / h.periodicity;
                let series: f64 = bw.w.iter().enumerate().map(|(n, w)| w * (n as f64 * phi).cos()).sum();
                assert!((series - h.ess(tau)).abs() <= 1e-15, "l {l} τ {tau}: {series} vs {}", h.ess(tau));
            }
        }
    }

    #[test]
    fn bessel_weight_gradient_matches_finite_differences() {
        for l in [0.3, 1.0, 3.0] {
            let bw = BesselWeights::new(l, 400).unwrap();
            let e: f64 = 1e-6;
            let up = BesselWeights::new(l * e.exp(), 400).unwrap();
            let dn = BesselWeights::new(l * (-e).exp(), 400).unwrap();
            for n in 0..bw.order().min(up.order()).min(dn.order()) {
                if bw.w[n] < 1e-10 {
                    continue;
                }
                let fd = (up.w[n].ln() - dn.w[n].ln()) / (2.0 * e);
                assert!(
                    (fd - bw.dlog_w_dlog_l[n]).abs() < 1e-6 * (1.0 + fd.abs()),
                    "l {l} n {n}: {fd} vs {}",
                    bw.dlog_w_dlog_l[n]
                );
            }
        }
    }

    #[test]
    fn bad_hyperparameters_are_errors() {
        assert!(Hyper::new(0.0, 1.0, 1.0, 1.0).is_err());
        assert!(Hyper::new(1.0, -1.0, 1.0, 1.0).is_err());
        assert!(Hyper::new(1.0, 1.0, f64::INFINITY, 1.0).is_err());
        assert!(Hyper::new(1.0, 1.0, 1.0, f64::NAN).is_err());
        assert!(Bounds::around_period(100.0, 1.5).is_err());
        let mut b = Bounds::around_period(100.0, 0.1).unwrap();
        b.lower[1] = 10.0;
        b.upper[1] = 1.0;
        assert!(b.validate().is_err());
    }
}
