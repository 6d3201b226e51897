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
//! [`SlidingWindow`] uses the same structure for the detector's moving window at fixed
//! hyperparameters: moving the window by one sample updates Φᵀy in O(D) (a rotation), instead of
//! rebuilding it in O(M·D).

use crate::error::{check_finite, GrainsError, Result};
use crate::kernel::{BesselWeights, Hyper};
use faer::linalg::solvers::{Llt, Solve};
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
fn column(c: usize) -> (usize, bool) {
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
    weights: BesselWeights,
    amp: Vec<f64>,
    omega: f64,
    s: f64,
    llt: Llt<f64>,
    log_det_a: f64,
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
        if !(alpha.is_finite() && alpha >= 0.0) {
            return Err(GrainsError::InvalidArgument {
                name: "alpha",
                reason: format!("must be finite and >= 0, got {alpha}"),
            });
        }
        let weights = BesselWeights::new(hyper.length_scale, crate::gp::MAX_FEATURE_ORDER).ok_or_else(|| {
            GrainsError::InvalidArgument {
                name: "length_scale",
                reason: format!(
                    "{} needs more than {} Fourier-Bessel terms; use a larger length scale",
                    hyper.length_scale,
                    crate::gp::MAX_FEATURE_ORDER
                ),
            }
        })?;
        let order = weights.order();
        let d = 2 * order + 1;
        let omega = 2.0 * PI / hyper.periodicity;
        let amp: Vec<f64> = (0..d).map(|c| (hyper.variance * weights.w[column(c).0]).sqrt()).collect();
        let grid = Grid { start: 1.0, step: 1.0, len: m };
        let (gram, _) = grid_gram(&grid, omega, order);
        let s = hyper.noise_level + alpha;
        let a = Mat::from_fn(d, d, |i, j| amp[i] * gram[(i, j)] * amp[j] + if i == j { s } else { 0.0 });
        let (llt, _) = crate::gp::cholesky(a)?;
        let log_det_a = crate::gp::log_det(&llt);
        let rot = (0..=order).map(|n| ((n as f64 * omega).cos(), (n as f64 * omega).sin())).collect();
        let mut phi_first = vec![0.0; d];
        let mut phi_next = vec![0.0; d];
        basis_row(1.0, omega, order, |c, v| phi_first[c] = v);
        basis_row((m + 1) as f64, omega, order, |c, v| phi_next[c] = v);
        let mut w = Self {
            hyper,
            weights,
            amp,
            omega,
            s,
            llt,
            log_det_a,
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
        self.amp.len()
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
        let order = self.weights.order();
        let m = self.ring.len();
        self.phi_y.iter_mut().for_each(|v| *v = 0.0);
        let mut sum_y2 = 0.0;
        for k in 0..m {
            let y = self.ring[(self.head + k) % m];
            sum_y2 += y * y;
            let acc = &mut self.phi_y;
            basis_row((k + 1) as f64, self.omega, order, |c, v| acc[c] += v * y);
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

    /// β = A⁻¹Ψᵀy, written into `beta` (length D).
    fn solve_beta(&self, beta: &mut Mat<f64>) {
        for c in 0..self.amp.len() {
            beta[(c, 0)] = self.amp[c] * self.phi_y[c];
        }
        self.llt.solve_in_place(beta.as_mut());
    }

    /// The log marginal likelihood of the current window (O(D²)):
    /// −½ yᵀK⁻¹y − ½ log|K| − M/2 log 2π, yᵀK⁻¹y = (Σy² − (Ψᵀy)ᵀβ)/s and
    /// log|K| = (M − D) log s + log|A| (Woodbury, the matrix determinant lemma).
    pub fn log_marginal_likelihood(&self) -> f64 {
        let d = self.amp.len();
        let mut beta = Mat::<f64>::zeros(d, 1);
        self.solve_beta(&mut beta);
        let proj: f64 = (0..d).map(|c| self.amp[c] * self.phi_y[c] * beta[(c, 0)]).sum();
        let m = self.ring.len() as f64;
        let quad = (self.sum_y2 - proj) / self.s;
        let logdet = (m - d as f64) * self.s.ln() + self.log_det_a;
        -0.5 * quad - 0.5 * logdet - 0.5 * m * (2.0 * PI).ln()
    }

    /// Posterior mean at the inputs `t_star` (window inputs are 1..M), written into `mean`
    /// (O(D) per point after an O(D²) solve).
    pub fn predict_mean_into(&mut self, t_star: &[f64], mean: &mut [f64]) -> Result<()> {
        check_finite("t_star", t_star)?;
        crate::error::check_same_len("t_star", t_star.len(), "mean", mean.len())?;
        let d = self.amp.len();
        let mut beta = Mat::<f64>::zeros(d, 1);
        self.solve_beta(&mut beta);
        // Ψᵀα = β (Woodbury: ΨᵀK⁻¹ = A⁻¹Ψᵀ); mean = ψ(t*)ᵀβ.
        for c in 0..d {
            self.scratch[c] = self.amp[c] * beta[(c, 0)];
        }
        let order = self.weights.order();
        for (ts, out) in t_star.iter().zip(mean.iter_mut()) {
            let mut acc = 0.0;
            let w = &self.scratch;
            basis_row(*ts, self.omega, order, |c, v| acc += v * w[c]);
            *out = acc;
        }
        Ok(())
    }

    /// Posterior standard deviation at `t_star` (it does not depend on the data, so it stays
    /// the same while the window moves), including the white-noise level.
    pub fn predict_std_into(&self, t_star: &[f64], std: &mut [f64]) -> Result<()> {
        check_finite("t_star", t_star)?;
        crate::error::check_same_len("t_star", t_star.len(), "std", std.len())?;
        let d = self.amp.len();
        let h = &self.hyper;
        let tail = h.variance * (1.0 - self.weights.w.iter().sum::<f64>()).max(0.0);
        let mut rows = Mat::<f64>::zeros(d, t_star.len());
        for (j, ts) in t_star.iter().enumerate() {
            let amp = &self.amp;
            basis_row(*ts, self.omega, self.weights.order(), |c, v| rows[(c, j)] = amp[c] * v);
        }
        faer::linalg::triangular_solve::solve_lower_triangular_in_place(self.llt.L(), rows.as_mut(), faer::Par::Seq);
        for (j, out) in std.iter_mut().enumerate() {
            let vv: f64 = (0..d).map(|c| rows[(c, j)] * rows[(c, j)]).sum();
            *out = (h.noise_level + tail + self.s * vv).sqrt();
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gp::tests::Rng;
    use crate::gp::{Engine, FittedGp, GpConfig};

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
