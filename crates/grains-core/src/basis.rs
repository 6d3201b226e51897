//! The Fourier basis of the Fourier–Bessel features and its products, on any inputs and in
//! closed form on a regular grid.
//!
//! The features of [`crate::kernel::BesselWeights`] are Ψ = Φ·diag(a): Φ holds the unweighted
//! basis [1 | cos(nωt) | sin(nωt)], n = 1..J, ω = 2π/T, and a_c = √(σp² w_n) holds the
//! hyperparameters σp² and l. Φ depends only on the inputs and the period, so the products the
//! GP needs — G = ΦᵀΦ, G_t = Φᵀdiag(t − t̄)Φ (for the period gradient) and Φᵀy — are computed
//! once per period and reused while σp², l and σw² change: each of those evaluations costs
//! O(D³) in the (2J+1)-dimensional feature space plus two matrix–vector products.
//!
//! On a regular grid t_k = t₀ + kΔ (the detector's inputs 1..M) the Gram matrices have closed
//! forms: every entry is a sum of Σ_k cos(mθ_k), Σ_k sin(mθ_k) and their t-weighted versions,
//! m = 0..2J, and with u_k = k − (M−1)/2 those are the Dirichlet kernel
//! D(δ) = Σ_k e^{iδu_k} = sin(Mδ/2)/sin(δ/2) and its derivative, δ = mωΔ. Frequencies that
//! alias onto the grid (sin(δ/2) small, where the closed form cancels) are summed directly.
//!
//! Only the inputs and the period enter here: the hyperparameters' part (the amplitudes a and the
//! factorisation of sI + ΨᵀΨ) is [`crate::features`].

use faer::{Mat, MatRef};
use std::f64::consts::PI;

/// A regular grid t_k = t₀ + kΔ, k = 0..M−1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grid {
    /// t₀.
    pub start: f64,
    /// Δ > 0.
    pub step: f64,
    /// M.
    pub len: usize,
}

impl Grid {
    /// The grid `t` lies on (every point within 1e-12 of the span), or `None`.
    pub fn detect(t: &[f64]) -> Option<Self> {
        let m = t.len();
        if m < 2 {
            return None;
        }
        let (start, end) = (t[0], t[m - 1]);
        let step = (end - start) / (m - 1) as f64;
        if !(step > 0.0 && step.is_finite()) {
            return None;
        }
        let tol = 1e-12 * start.abs().max(end.abs()).max(step);
        t.iter().enumerate().all(|(k, &tk)| (tk - (start + k as f64 * step)).abs() <= tol).then_some(Self {
            start,
            step,
            len: m,
        })
    }

    /// The mean input t̄.
    pub fn mean(&self) -> f64 {
        self.start + 0.5 * (self.len - 1) as f64 * self.step
    }
}

/// Where the closed form is replaced by a direct sum: |M·sin(δ/2)| below this. D′ is a
/// difference of two terms of size ≈ M|x|/2 (x = δ/2 off the nearest multiple of π) whose
/// result is ≈ M³|x|³/6, so below M|x| ≈ 1 it would lose digits; above, at most a factor ≈ 3.
const ALIAS_GUARD: f64 = 2.0;

/// Σ_k cos(θ_k), Σ_k sin(θ_k), Σ_k (t_k − t̄) cos(θ_k), Σ_k (t_k − t̄) sin(θ_k) with θ_k = ν t_k
/// over the grid.
fn trig_sums(g: &Grid, nu: f64) -> [f64; 4] {
    let m = g.len as f64;
    if nu == 0.0 {
        return [m, 0.0, 0.0, 0.0]; // Σ (t_k − t̄) = 0
    }
    let t_bar = g.mean();
    let delta = nu * g.step;
    let half = 0.5 * delta;
    let sh = half.sin();
    if (m * sh).abs() < ALIAS_GUARD {
        // Near (or at) an alias of frequency 0: sum directly, symmetric in u_k for accuracy.
        let mut s = [0.0; 4];
        for k in 0..g.len {
            let u = k as f64 - 0.5 * (m - 1.0);
            let (sn, cs) = (nu * (t_bar + u * g.step)).sin_cos();
            s[0] += cs;
            s[1] += sn;
            s[2] += u * g.step * cs;
            s[3] += u * g.step * sn;
        }
        return s;
    }
    // D(δ) = sin(Mδ/2)/sin(δ/2); D'(δ) = [(M/2) cos(Mδ/2) sin(δ/2) − ½ sin(Mδ/2) cos(δ/2)] / sin²(δ/2).
    let (sm, cm) = (m * half).sin_cos();
    let ch = half.cos();
    let d = sm / sh;
    let dd = (0.5 * m * cm * sh - 0.5 * sm * ch) / (sh * sh);
    let (sp, cp) = (nu * t_bar).sin_cos();
    // Σ e^{i(φ + δu)} = e^{iφ} D;  Σ Δu e^{i(φ + δu)} = Δ e^{iφ} (−i D')  (u symmetric about 0).
    [cp * d, sp * d, g.step * dd * sp, -g.step * dd * cp]
}

/// Column c of the basis: (harmonic n, is-sine).
pub(crate) fn column(c: usize) -> (usize, bool) {
    if c == 0 {
        (0, false)
    } else {
        (c.div_ceil(2), c % 2 == 0)
    }
}

/// Fills G = ΦᵀΦ and G_t = Φᵀdiag(t − t̄)Φ (d × d, d = 2J+1) in closed form on a grid.
pub fn grid_gram(g: &Grid, omega: f64, order: usize) -> (Mat<f64>, Mat<f64>) {
    let d = 2 * order + 1;
    // sums[m] for m = 0..=2J.
    let sums: Vec<[f64; 4]> = (0..=2 * order).map(|m| trig_sums(g, m as f64 * omega)).collect();
    // C_{±m} = C_m, S_{−m} = −S_m (and the same for the weighted sums).
    let c = |m: isize, w: usize| sums[m.unsigned_abs()][w];
    let s = |m: isize, w: usize| m.signum() as f64 * sums[m.unsigned_abs()][w + 1];
    let mut g0 = Mat::<f64>::zeros(d, d);
    let mut gt = Mat::<f64>::zeros(d, d);
    for c1 in 0..d {
        let (n1, s1) = column(c1);
        for c2 in 0..=c1 {
            let (n2, s2) = column(c2);
            let (p, q) = (n1 as isize - n2 as isize, (n1 + n2) as isize);
            for (w, out) in [(0usize, &mut g0), (2usize, &mut gt)] {
                // Product-to-sum identities.
                let v = match (s1, s2) {
                    (false, false) => 0.5 * (c(p, w) + c(q, w)),
                    (true, true) => 0.5 * (c(p, w) - c(q, w)),
                    (true, false) => 0.5 * (s(q, w) + s(p, w)),
                    (false, true) => 0.5 * (s(q, w) - s(p, w)),
                };
                out[(c1, c2)] = v;
                out[(c2, c1)] = v;
            }
        }
    }
    (g0, gt)
}

/// Writes the unweighted basis of one input through `put(column, value)`: 1, cos(nωt), sin(nωt)
/// for n = 1..=order, by rotation (re-anchored with an exact sin_cos every 8th order).
pub fn basis_row(t: f64, omega: f64, order: usize, mut put: impl FnMut(usize, f64)) {
    put(0, 1.0);
    let (s1, c1) = (omega * t).sin_cos();
    let (mut cn, mut sn) = (1.0, 0.0);
    for n in 1..=order {
        if n % 8 == 0 {
            (sn, cn) = (n as f64 * omega * t).sin_cos();
        } else {
            (cn, sn) = (cn * c1 - sn * s1, sn * c1 + cn * s1);
        }
        put(2 * n - 1, cn);
        put(2 * n, sn);
    }
}

/// Rows between exact re-anchors of the grid recurrence (its rounding error grows linearly).
const ANCHOR_EVERY: usize = 32;
/// Harmonics between exact re-anchors of the harmonic recurrence.
const ANCHOR_HARMONIC: usize = 16;

/// cos(νt_k), sin(νt_k) for every input into `c`, `s`: on a grid by the rotation
/// e^{iν(t+Δ)} = e^{iνt} e^{iνΔ} down the rows (re-anchored every 32 rows), else by sin_cos.
fn exact_column(t: &[f64], grid: Option<&Grid>, nu: f64, c: &mut [f64], s: &mut [f64]) {
    match grid {
        Some(g) => {
            let (sd, cd) = (nu * g.step).sin_cos();
            let (mut cv, mut sv) = (0.0, 0.0);
            for k in 0..t.len() {
                if k % ANCHOR_EVERY == 0 {
                    (sv, cv) = (nu * (g.start + k as f64 * g.step)).sin_cos();
                } else {
                    (cv, sv) = (cv * cd - sv * sd, sv * cd + cv * sd);
                }
                c[k] = cv;
                s[k] = sv;
            }
        }
        None => {
            for k in 0..t.len() {
                (s[k], c[k]) = (nu * t[k]).sin_cos();
            }
        }
    }
}

/// The unweighted basis Φ of the inputs, M × (2J+1), column-major. Column n follows from
/// column n−1 elementwise, e^{inωt} = e^{i(n−1)ωt} e^{iωt} (independent per row, so it
/// vectorises), re-anchored exactly every 16 harmonics.
pub fn basis(t: &[f64], grid: Option<&Grid>, omega: f64, order: usize) -> Vec<f64> {
    let m = t.len();
    let d = 2 * order + 1;
    let mut phi = vec![0.0; m * d];
    phi[..m].fill(1.0);
    if order == 0 {
        return phi;
    }
    let (_, rest) = phi.split_at_mut(m);
    let (first, mut rest) = rest.split_at_mut(2 * m);
    let (c1, s1) = first.split_at_mut(m);
    exact_column(t, grid, omega, c1, s1);
    let (c1, s1): (&[f64], &[f64]) = (c1, s1);
    let (mut prev_c, mut prev_s): (&[f64], &[f64]) = (c1, s1);
    for n in 2..=order {
        let (pair, tail) = rest.split_at_mut(2 * m);
        let (cn, sn) = pair.split_at_mut(m);
        if n % ANCHOR_HARMONIC == 0 {
            exact_column(t, grid, n as f64 * omega, cn, sn);
        } else {
            for k in 0..m {
                cn[k] = prev_c[k] * c1[k] - prev_s[k] * s1[k];
                sn[k] = prev_s[k] * c1[k] + prev_c[k] * s1[k];
            }
        }
        (prev_c, prev_s) = (cn, sn);
        rest = tail;
    }
    phi
}

/// The per-period products of one data set: Φ, ΦᵀΦ, Φᵀdiag(t − t̄)Φ and Φᵀy, for orders up to
/// `order` (a smaller order uses the leading block).
#[derive(Debug, Clone)]
pub struct PeriodProducts {
    /// The period these products belong to.
    pub periodicity: f64,
    /// The largest order held.
    pub order: usize,
    /// Φ, M × (2·order + 1), column-major.
    pub phi: Vec<f64>,
    /// ΦᵀΦ.
    pub gram: Mat<f64>,
    /// Φᵀdiag(t − t̄)Φ.
    pub gram_t: Mat<f64>,
    /// Φᵀy.
    pub phi_y: Vec<f64>,
}

impl PeriodProducts {
    /// Builds the products at period `periodicity` up to `order`; closed-form Gram matrices when
    /// `grid` is given (the inputs lie on it), explicit products otherwise.
    pub fn new(t: &[f64], t_centred: &[f64], y: &[f64], grid: Option<&Grid>, periodicity: f64, order: usize) -> Self {
        let omega = 2.0 * PI / periodicity;
        let m = t.len();
        let d = 2 * order + 1;
        let phi_vec = basis(t, grid, omega, order);
        let phi = MatRef::from_column_major_slice(&phi_vec, m, d);
        let (gram, gram_t) = match grid {
            Some(g) => grid_gram(g, omega, order),
            None => {
                let phi_t = Mat::from_fn(m, d, |i, c| t_centred[i] * phi[(i, c)]);
                (phi.transpose() * phi, phi.transpose() * &phi_t)
            }
        };
        let phi_y = (0..d).map(|c| dot(&phi_vec[c * m..(c + 1) * m], y)).collect();
        Self { periodicity, order, phi: phi_vec, gram, gram_t, phi_y }
    }

    /// The leading `d` columns of Φ.
    pub fn phi(&self, d: usize) -> MatRef<'_, f64> {
        let m = self.phi.len() / (2 * self.order + 1);
        MatRef::from_column_major_slice(&self.phi[..m * d], m, d)
    }
}

/// Σ a_k b_k with four running sums (so that the compiler can vectorise it).
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0; 4];
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for i in 0..4 {
            acc[i] += x[i] * y[i];
        }
    }
    let tail: f64 = ra.iter().zip(rb).map(|(x, y)| x * y).sum();
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::Rng;

    fn explicit_gram(t: &[f64], omega: f64, order: usize) -> (Mat<f64>, Mat<f64>) {
        let m = t.len();
        let d = 2 * order + 1;
        let t_bar = t.iter().sum::<f64>() / m as f64;
        let phi = Mat::from_fn(m, d, |i, c| {
            let (n, sine) = column(c);
            let a = n as f64 * omega * t[i];
            if sine {
                a.sin()
            } else {
                a.cos()
            }
        });
        let phi_t = Mat::from_fn(m, d, |i, c| (t[i] - t_bar) * phi[(i, c)]);
        (phi.transpose() * &phi, phi.transpose() * &phi_t)
    }

    #[test]
    fn closed_form_gram_equals_the_explicit_products() {
        // Ordinary periods, aliasing ones (T = 9.3 puts 9ω near 2π; T = 2 and T = 1 alias
        // exactly on the integer grid), a period longer than the window, a shifted grid.
        for (start, step, m, period, order) in [
            (1.0, 1.0, 2000, 438.6, 12),
            (1.0, 1.0, 300, 43.9, 30),
            (1.0, 1.0, 40, 9.3, 20),
            (1.0, 1.0, 101, 2.0, 6),
            (1.0, 1.0, 64, 1.0, 4),
            (1.0, 1.0, 150, 400.0, 10),
            (-3.5, 0.25, 500, 17.0, 25),
        ] {
            let t: Vec<f64> = (0..m).map(|k| start + k as f64 * step).collect();
            let g = Grid::detect(&t).expect("a grid");
            let omega = 2.0 * PI / period;
            let (g0, gt) = grid_gram(&g, omega, order);
            let (e0, et) = explicit_gram(&t, omega, order);
            let tol0 = 1e-12 * m as f64;
            let tolt = 1e-12 * m as f64 * m as f64 * step;
            for i in 0..2 * order + 1 {
                for j in 0..2 * order + 1 {
                    assert!(
                        (g0[(i, j)] - e0[(i, j)]).abs() <= tol0,
                        "T {period} G[{i},{j}]: {} vs {}",
                        g0[(i, j)],
                        e0[(i, j)]
                    );
                    assert!(
                        (gt[(i, j)] - et[(i, j)]).abs() <= tolt,
                        "T {period} Gt[{i},{j}]: {} vs {}",
                        gt[(i, j)],
                        et[(i, j)]
                    );
                }
            }
        }
    }

    #[test]
    fn basis_recurrences_match_direct_evaluation() {
        let mut rng = Rng::new(3);
        let grid_t: Vec<f64> = (1..=3000).map(|k| k as f64).collect();
        let mut free_t: Vec<f64> = (0..500).map(|_| rng.uniform() * 1000.0).collect();
        free_t.sort_by(f64::total_cmp);
        for (t, grid) in [(&grid_t, Grid::detect(&grid_t)), (&free_t, None)] {
            let (omega, order) = (2.0 * PI / 123.4, 40);
            let phi = basis(t, grid.as_ref(), omega, order);
            let m = t.len();
            for (k, &tk) in t.iter().enumerate() {
                for c in 0..2 * order + 1 {
                    let (n, sine) = column(c);
                    let a = n as f64 * omega * tk;
                    let exact = if sine { a.sin() } else { a.cos() };
                    // The reference itself is only as good as its rounded argument (≈ ε|a|).
                    let tol = 4.0 * f64::EPSILON * a.abs() + 1e-13;
                    assert!((phi[c * m + k] - exact).abs() < tol, "k {k} c {c}: {} vs {exact}", phi[c * m + k]);
                }
            }
        }
    }

    #[test]
    fn grids_are_detected_exactly() {
        assert_eq!(Grid::detect(&[1.0, 2.0, 3.0]), Some(Grid { start: 1.0, step: 1.0, len: 3 }));
        assert!(Grid::detect(&[1.0, 2.0, 3.5]).is_none());
        assert!(Grid::detect(&[3.0, 2.0, 1.0]).is_none());
        assert!(Grid::detect(&[1.0, 1.0]).is_none());
        assert!(Grid::detect(&[1.0]).is_none());
        let g = Grid::detect(&[0.5, 0.75, 1.0, 1.25]).unwrap();
        assert_eq!((g.step, g.mean()), (0.25, 0.875));
    }
}
