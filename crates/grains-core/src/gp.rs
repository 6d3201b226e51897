//! Exact Gaussian-process regression with the ESS + White kernel (eq:gpr_posterior).
//!
//! Two engines compute the same quantities:
//! * [`Engine::Dense`] — the textbook algorithm (Rasmussen & Williams, Alg. 2.1) on the
//!   Cholesky ([`crate::linalg`]) of the M×M matrix K + σ²I: O(M³) per fit. The reference.
//! * [`Engine::Features`] — the spectral engine: the ESS matrix is exactly Ψ Ψᵀ with 2J+1
//!   Fourier–Bessel features (see [`crate::kernel`]), so K = ΨΨᵀ + sI is solved by the Woodbury
//!   identity and the determinant lemma on the (2J+1)×(2J+1) matrix A = sI + ΨᵀΨ. J follows from
//!   the length scale so that the dropped tail of the series is below 1e-16 of σp² (33 at
//!   l = 0.3, 14 at l = 1, 8 at l = 3). Ψ = Φ·diag(a) with Φ the unweighted cos/sin basis, which
//!   depends on the inputs and the period only: the products ΦᵀΦ, Φᵀdiag(t − t̄)Φ and Φᵀy are
//!   built once per period and reused while σp², l and σw² change ([`crate::basis`]); on a
//!   regular grid (the detector's inputs 1..M) the two Gram matrices have closed forms, O(J²),
//!   elsewhere they cost O(M·J²). Each evaluation then costs O(J³) plus two O(M·J) products
//!   (the residual y − Ψβ is formed explicitly, so yᵀα and αᵀα do not cancel).
//! * [`Engine::Auto`] picks Features when 2J+1 ≤ M/2, else Dense.
//!
//! Conventions follow scikit-learn's `GaussianProcessRegressor` so results can be compared
//! directly: zero prior mean, `alpha` added to the training diagonal (default 1e-10),
//! `normalize_y` (subtract the mean, divide by the standard deviation of y, and scale the
//! predictions back), and a predictive standard deviation that includes the white-noise level.

use crate::basis::{Grid, PeriodProducts};
use crate::error::{check_finite, check_non_negative, check_same_len, GrainsError, Result};
use crate::features::{bessel_weights, FeatureFactor};
use crate::kernel::{BesselWeights, Bounds, Hyper};
use crate::linalg::{self, cholesky, log_det};
use crate::optimize::{self, Options};
use faer::linalg::solvers::{Llt, Solve};
use faer::Mat;
use std::f64::consts::PI;

pub use crate::features::MAX_FEATURE_ORDER;
pub use crate::linalg::MAX_JITTER_ATTEMPTS;

/// Which algorithm solves the GP.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Engine {
    /// Features when they are cheaper (2J+1 ≤ M/2), else Dense.
    #[default]
    Auto,
    /// The M×M Cholesky.
    Dense,
    /// The Fourier–Bessel features and the Woodbury identity.
    Features,
}

/// Largest feature matrix (M × (2J+1) values) the Features engine builds: 160 MB each.
pub const MAX_FEATURE_CELLS: usize = 20_000_000;
/// Test points the dense engine predicts per block (bounds the M × block cross-covariance).
const PREDICT_BLOCK: usize = 512;
/// Most training points the dense engine accepts (its M×M matrices take 8·M² bytes each).
pub const MAX_DENSE_POINTS: usize = 20_000;
/// Smallest lower bound of the variance, length scale and noise level accepted.
pub const MIN_HYPER_BOUND: f64 = 1e-12;
/// Largest upper bound of the variance, length scale and noise level accepted.
pub const MAX_HYPER_BOUND: f64 = 1e12;
/// scikit-learn's default `alpha`.
pub const DEFAULT_ALPHA: f64 = 1e-10;

/// Settings of a GP.
#[derive(Debug, Clone, Copy)]
pub struct GpConfig {
    /// Initial (or, without optimisation, fixed) hyperparameters.
    pub hyper: Hyper,
    /// Bounds for the optimiser.
    pub bounds: Bounds,
    /// Added to the training diagonal (scikit-learn's `alpha`).
    pub alpha: f64,
    /// scikit-learn's `normalize_y`.
    pub normalize_y: bool,
    /// The algorithm.
    pub engine: Engine,
    /// Optimiser stopping rules.
    pub options: Options,
}

impl GpConfig {
    /// A configuration with the period bounded to ±10 % around the initial periodicity and
    /// scikit-learn's other defaults.
    pub fn new(hyper: Hyper) -> Result<Self> {
        hyper.validate()?;
        Ok(Self {
            hyper,
            bounds: Bounds::around_period(hyper.periodicity, 0.1)?,
            alpha: DEFAULT_ALPHA,
            normalize_y: false,
            engine: Engine::Auto,
            options: Options::default(),
        })
    }

    /// Checks every setting.
    pub fn validate(&self) -> Result<()> {
        self.hyper.validate()?;
        self.bounds.validate()?;
        check_non_negative("alpha", self.alpha)?;
        if self.options.max_iter == 0 {
            return Err(GrainsError::InvalidArgument { name: "max_iter", reason: "must be >= 1".into() });
        }
        if self.options.max_evaluations == 0 {
            return Err(GrainsError::InvalidArgument { name: "max_evaluations", reason: "must be >= 1".into() });
        }
        if let Some(b) = self.options.time_budget_s {
            crate::error::check_positive("time_budget_s", b)?;
        }
        // Sane ranges: beyond them the likelihood loses its precision and the optimiser wanders
        // (a variance bound of 1e300 took 15 s).
        for i in [crate::kernel::VARIANCE, crate::kernel::LENGTH_SCALE, crate::kernel::NOISE_LEVEL] {
            let (lo, hi) = (self.bounds.lower[i], self.bounds.upper[i]);
            if !(lo >= MIN_HYPER_BOUND && hi <= MAX_HYPER_BOUND) {
                return Err(GrainsError::InvalidArgument {
                    name: ["variance_bounds", "length_scale_bounds", "periodicity_bounds", "noise_level_bounds"][i],
                    reason: format!("must lie within [{MIN_HYPER_BOUND:e}, {MAX_HYPER_BOUND:e}], got ({lo}, {hi})"),
                });
            }
        }
        Ok(())
    }
}

/// The factorisation a fitted model predicts from.
#[derive(Debug, Clone)]
enum Solver {
    Dense {
        /// Lower Cholesky factor of K + (σw² + alpha) I.
        llt: Llt<f64>,
        /// α = K⁻¹ y.
        alpha: Vec<f64>,
    },
    Features {
        /// A = sI + ΨᵀΨ, factored.
        factor: FeatureFactor,
        /// Ψᵀ α.
        psi_alpha: Vec<f64>,
    },
}

/// A GP fitted to one window of data.
#[derive(Debug, Clone)]
pub struct FittedGp {
    t: Vec<f64>,
    y: Vec<f64>,
    y_mean: f64,
    y_std: f64,
    hyper: Hyper,
    alpha: f64,
    solver: Solver,
    lml: f64,
    evaluations: usize,
    jitter: f64,
}

/// Normalises y as scikit-learn does; returns (y', mean, std).
fn normalize(y: &[f64], on: bool) -> (Vec<f64>, f64, f64) {
    if !on {
        return (y.to_vec(), 0.0, 1.0);
    }
    let n = y.len() as f64;
    let mean = y.iter().sum::<f64>() / n;
    let var = y.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / n;
    // scikit-learn's _handle_zeros_in_scale on the scalar std of a 1-D y: exactly 0 becomes 1.
    let std = if var == 0.0 { 1.0 } else { var.sqrt() };
    (y.iter().map(|v| (v - mean) / std).collect(), mean, std)
}

/// Checks training inputs.
fn check_data(t: &[f64], y: &[f64]) -> Result<()> {
    check_same_len("t", t.len(), "y", y.len())?;
    if t.len() < 2 {
        return Err(GrainsError::InvalidArgument {
            name: "t",
            reason: format!("needs at least 2 training points, got {}", t.len()),
        });
    }
    check_finite("t", t)?;
    check_finite("y", y)
}

/// What one likelihood evaluation produces.
struct Evaluation {
    lml: f64,
    grad: [f64; 4],
    solver: Solver,
    jitter: f64,
}

/// Dense engine: LML, optional gradient, and the factorisation.
fn eval_dense(t: &[f64], y: &[f64], h: &Hyper, alpha: f64, want_grad: bool) -> Result<Evaluation> {
    let n = t.len();
    if n > MAX_DENSE_POINTS {
        return Err(GrainsError::InvalidArgument {
            name: "t",
            reason: format!(
                "{n} training points need the dense engine (length scale {}), which takes at most \
                 {MAX_DENSE_POINTS}; use a shorter window or a larger length scale",
                h.length_scale
            ),
        });
    }
    // Alg. 2.1, line 2: L = cholesky(K + σ² I)
    let k = Mat::from_fn(n, n, |i, j| h.ess(t[i] - t[j]) + if i == j { h.noise_level + alpha } else { 0.0 });
    let (llt, jitter) = cholesky(k)?;
    // line 3: α = Lᵀ \ (L \ y)
    let mut a = linalg::column(y);
    llt.solve_in_place(a.as_mut());
    let alpha_vec: Vec<f64> = (0..n).map(|i| a[(i, 0)]).collect();
    // line 7: log p(y|X) = −½ yᵀα − Σ log L_ii − n/2 log 2π
    let quad: f64 = y.iter().zip(&alpha_vec).map(|(a, b)| a * b).sum();
    let lml = -0.5 * quad - 0.5 * log_det(&llt) - 0.5 * n as f64 * (2.0 * PI).ln();
    let mut grad = [0.0; 4];
    if want_grad {
        // ∂/∂θ = ½ tr((ααᵀ − K⁻¹) ∂K/∂θ)  (R&W eq. 5.9)
        let mut kinv = Mat::<f64>::identity(n, n);
        llt.solve_in_place(kinv.as_mut());
        for j in 0..n {
            for i in 0..n {
                let w = alpha_vec[i] * alpha_vec[j] - kinv[(i, j)];
                let (_, dk) = h.ess_with_grad(t[i] - t[j]);
                grad[0] += w * dk[0];
                grad[1] += w * dk[1];
                grad[2] += w * dk[2];
                if i == j {
                    grad[3] += w * h.noise_level;
                }
            }
        }
        grad = grad.map(|g| 0.5 * g);
    }
    Ok(Evaluation { lml, grad, solver: Solver::Dense { llt, alpha: alpha_vec }, jitter })
}

/// What the likelihood evaluations of one data set share: whether the inputs lie on a regular
/// grid, the centred inputs, and the per-period products of the Fourier basis, rebuilt only when
/// the period changes (or more harmonics are needed).
struct Workspace<'a> {
    t: &'a [f64],
    y: &'a [f64],
    grid: Option<Grid>,
    t_centred: Vec<f64>,
    products: Option<PeriodProducts>,
}

impl<'a> Workspace<'a> {
    fn new(t: &'a [f64], y: &'a [f64]) -> Self {
        let grid = Grid::detect(t);
        // The centre of the closed-form G_t on a grid, so that both halves of the period
        // gradient use the same one.
        let t_bar = grid.map_or_else(|| t.iter().sum::<f64>() / t.len() as f64, |g| g.mean());
        Self { t, y, grid, t_centred: t.iter().map(|v| v - t_bar).collect(), products: None }
    }

    /// The products at this period with at least `order` harmonics.
    fn products(&mut self, periodicity: f64, order: usize) -> (&PeriodProducts, &[f64]) {
        let fresh = self.products.as_ref().is_some_and(|p| p.periodicity == periodicity && p.order >= order);
        if !fresh {
            // A little headroom: the optimiser moves the length scale, and with it J, by small steps.
            let order = (order + 2).min(MAX_FEATURE_ORDER).max(order);
            self.products =
                Some(PeriodProducts::new(self.t, &self.t_centred, self.y, self.grid.as_ref(), periodicity, order));
        }
        (self.products.as_ref().expect("just built"), &self.t_centred)
    }
}

/// Features engine: LML, optional gradient, and the factorisation, from the cached products.
fn eval_features(
    ws: &mut Workspace<'_>,
    h: &Hyper,
    alpha: f64,
    weights: BesselWeights,
    want_grad: bool,
) -> Result<Evaluation> {
    let (m, y) = (ws.t.len(), ws.y);
    let order = weights.order();
    let d = 2 * order + 1;
    let (p, t_centred) = ws.products(h.periodicity, order);
    // A = sI + ΨᵀΨ = sI + diag(a) ΦᵀΦ diag(a)
    let (factor, jitter) = FeatureFactor::new(h, alpha, weights, p.gram.as_ref())?;
    let (amp, s, llt) = (factor.amplitudes(), factor.s(), factor.llt());
    // β = A⁻¹Ψᵀy, and Ψᵀα = β (Woodbury: ΨᵀK⁻¹ = A⁻¹Ψᵀ).
    let beta = factor.solve_beta(&p.phi_y);
    let psi_alpha: Vec<f64> = (0..d).map(|c| beta[(c, 0)]).collect();
    // The residual r = y − Ψβ = s·α, formed explicitly (no cancellation in yᵀα or αᵀα).
    let u = Mat::from_fn(d, 1, |c, _| amp[c] * psi_alpha[c]);
    let phi = p.phi(d);
    let fit = phi * &u;
    let r: Vec<f64> = (0..m).map(|i| y[i] - fit[(i, 0)]).collect();
    let rr: f64 = r.iter().map(|v| v * v).sum();
    let bb: f64 = psi_alpha.iter().map(|v| v * v).sum();
    // yᵀα = (r + Ψβ)ᵀr / s = ‖r‖²/s + ‖β‖²
    let quad = rr / s + bb;
    let lml = factor.log_marginal_likelihood(quad, m);
    let mut grad = [0.0; 4];
    if want_grad {
        let mut ainv = Mat::<f64>::identity(d, d);
        llt.solve_in_place(ainv.as_mut());
        // ΨᵀK⁻¹Ψ = I − sA⁻¹, so tr(K⁻¹ Ψ diag(g) Ψᵀ) = Σ g_c (1 − s A⁻¹_cc).
        let g_of_col = |c: usize| factor.weights().dlog_w_dlog_l[c.div_ceil(2)];
        let (mut tr_var, mut q_len, mut tr_len) = (0.0, 0.0, 0.0);
        for c in 0..d {
            let diag = 1.0 - s * ainv[(c, c)];
            tr_var += diag;
            q_len += g_of_col(c) * psi_alpha[c] * psi_alpha[c];
            tr_len += g_of_col(c) * diag;
        }
        grad[0] = 0.5 * (bb - tr_var);
        grad[1] = 0.5 * (q_len - tr_len);
        // ∂K/∂ln T = X + Xᵀ, X = Ψ_t E Ψᵀ, Ψ_t = diag(t − t̄) Ψ; E[sin_n, cos_n] = nω,
        // E[cos_n, sin_n] = −nω (from τ sin(nωτ) with τ = t_i − t_j).
        // Ψ_tᵀα = diag(a) Φᵀ diag(t − t̄) r / s.
        let tr_col = Mat::from_fn(m, 1, |i, _| t_centred[i] * r[i]);
        let v = phi.transpose() * &tr_col;
        let pta: Vec<f64> = (0..d).map(|c| amp[c] * v[(c, 0)] / s).collect();
        // Q = ΨᵀK⁻¹Ψ_t = A⁻¹ΨᵀΨ_t; only the (cos_n, sin_n) and (sin_n, cos_n) entries are needed.
        let wt = |k: usize, q: usize| amp[k] * p.gram_t[(k, q)] * amp[q];
        let q_at = |row: usize, colm: usize| (0..d).map(|k| ainv[(row, k)] * wt(k, colm)).sum::<f64>();
        let omega = 2.0 * PI / h.periodicity;
        let (mut quad_t, mut tr_t) = (0.0, 0.0);
        for n in 1..=order {
            let (cn, sn) = (2 * n - 1, 2 * n);
            let e = n as f64 * omega;
            quad_t += e * (pta[sn] * psi_alpha[cn] - pta[cn] * psi_alpha[sn]);
            tr_t += e * (q_at(cn, sn) - q_at(sn, cn));
        }
        grad[2] = quad_t - tr_t;
        // ∂K/∂ln σw² = σw² I: ½ σw² (αᵀα − tr K⁻¹), αᵀα = ‖r‖²/s², tr K⁻¹ = (M − D)/s + tr A⁻¹.
        let tr_ainv: f64 = (0..d).map(|c| ainv[(c, c)]).sum();
        grad[3] = 0.5 * h.noise_level * (rr / (s * s) - ((m as f64 - d as f64) / s + tr_ainv));
    }
    Ok(Evaluation { lml, grad, solver: Solver::Features { factor, psi_alpha }, jitter })
}

/// The engine actually used for `m` training points at this length scale.
fn resolve(engine: Engine, m: usize, h: &Hyper) -> Result<Option<BesselWeights>> {
    match engine {
        Engine::Dense => Ok(None),
        Engine::Features => {
            let w = bessel_weights(h.length_scale, "use engine='dense' or 'auto'")?;
            if m.saturating_mul(2 * w.order() + 1) > MAX_FEATURE_CELLS {
                return Err(GrainsError::InvalidArgument {
                    name: "t",
                    reason: format!(
                        "{m} training points × {} features exceed {MAX_FEATURE_CELLS} values; use a shorter window",
                        2 * w.order() + 1
                    ),
                });
            }
            Ok(Some(w))
        }
        Engine::Auto => Ok(BesselWeights::new(h.length_scale, MAX_FEATURE_ORDER).filter(|w| {
            let d = 2 * w.order() + 1;
            2 * d <= m && m.saturating_mul(d) <= MAX_FEATURE_CELLS
        })),
    }
}

/// Whether `engine` solves `m` points at these hyperparameters with the features.
pub(crate) fn uses_features(engine: Engine, m: usize, h: &Hyper) -> bool {
    matches!(resolve(engine, m, h), Ok(Some(_)))
}

fn evaluate(ws: &mut Workspace<'_>, h: &Hyper, alpha: f64, engine: Engine, want_grad: bool) -> Result<Evaluation> {
    match resolve(engine, ws.t.len(), h)? {
        Some(w) => eval_features(ws, h, alpha, w, want_grad),
        None => eval_dense(ws.t, ws.y, h, alpha, want_grad),
    }
}

/// The log marginal likelihood of (t, y) under `h` and, if asked, its gradient with respect to
/// θ = ln [σp², l, T, σw²]. `y` is used as given (normalise it first for `normalize_y`).
pub fn log_marginal_likelihood(
    t: &[f64],
    y: &[f64],
    h: &Hyper,
    alpha: f64,
    engine: Engine,
    want_grad: bool,
) -> Result<(f64, Option<[f64; 4]>)> {
    check_data(t, y)?;
    h.validate()?;
    let e = evaluate(&mut Workspace::new(t, y), h, alpha, engine, want_grad)?;
    Ok((e.lml, want_grad.then_some(e.grad)))
}

impl FittedGp {
    /// Fits on (t, y). With `optimize`, maximises the LML over θ within the bounds starting
    /// from `config.hyper` (or `warm_start` if given), as scikit-learn's `fit` with one start.
    pub fn fit(config: &GpConfig, t: &[f64], y: &[f64], optimize: bool, warm_start: Option<Hyper>) -> Result<Self> {
        config.validate()?;
        check_data(t, y)?;
        let (yn, y_mean, y_std) = normalize(y, config.normalize_y);
        let mut hyper = warm_start.unwrap_or(config.hyper);
        hyper.validate()?;
        let mut evaluations = 0;
        let mut ws = Workspace::new(t, &yn);
        if optimize {
            let (lo, hi) = config.bounds.log();
            let objective = |theta: &[f64; 4]| -> Result<(f64, [f64; 4])> {
                let h = Hyper::from_theta(*theta)?;
                let e = evaluate(&mut ws, &h, config.alpha, config.engine, true)?;
                Ok((-e.lml, e.grad.map(|g| -g)))
            };
            let min = optimize::minimize(objective, hyper.theta(), lo, hi, config.options)?;
            evaluations = min.evaluations;
            if !min.f.is_finite() {
                return Err(GrainsError::NonFiniteObjective { theta: min.x });
            }
            hyper = Hyper::from_theta(min.x)?;
        }
        let e = evaluate(&mut ws, &hyper, config.alpha, config.engine, false)?;
        if !e.lml.is_finite() {
            return Err(GrainsError::NonFiniteObjective { theta: hyper.theta() });
        }
        Ok(Self {
            t: t.to_vec(),
            y: yn,
            y_mean,
            y_std,
            hyper,
            alpha: config.alpha,
            solver: e.solver,
            lml: e.lml,
            evaluations,
            jitter: e.jitter,
        })
    }

    /// The fitted hyperparameters.
    pub fn hyper(&self) -> Hyper {
        self.hyper
    }
    /// The log marginal likelihood at the fitted hyperparameters (of the normalised y).
    pub fn log_marginal_likelihood(&self) -> f64 {
        self.lml
    }
    /// LML evaluations the optimiser used (0 without optimisation).
    pub fn evaluations(&self) -> usize {
        self.evaluations
    }
    /// Jitter added to the diagonal of the final factorisation (0 when none was needed).
    pub fn jitter(&self) -> f64 {
        self.jitter
    }
    /// Whether the Features engine was used.
    pub fn uses_features(&self) -> bool {
        matches!(self.solver, Solver::Features { .. })
    }
    /// Training inputs.
    pub fn train_t(&self) -> &[f64] {
        &self.t
    }
    /// The LML of the training data at other hyperparameters, with the same engine choice.
    pub fn log_marginal_likelihood_at(
        &self,
        h: &Hyper,
        engine: Engine,
        want_grad: bool,
    ) -> Result<(f64, Option<[f64; 4]>)> {
        log_marginal_likelihood(&self.t, &self.y, h, self.alpha, engine, want_grad)
    }

    /// Posterior mean and (if `std` is given) standard deviation at `t_star`, written into the
    /// output slices (which must have `t_star`'s length).
    pub fn predict_into(&self, t_star: &[f64], mean: &mut [f64], mut std: Option<&mut [f64]>) -> Result<()> {
        check_finite("t_star", t_star)?;
        check_same_len("t_star", t_star.len(), "mean", mean.len())?;
        if let Some(s) = std.as_deref() {
            check_same_len("t_star", t_star.len(), "std", s.len())?;
        }
        let h = &self.hyper;
        let prior_var = h.variance + h.noise_level;
        match &self.solver {
            Solver::Dense { llt, alpha } => {
                let n = self.t.len();
                // Blocks of test points keep the n × block cross-covariance small.
                for start in (0..t_star.len()).step_by(PREDICT_BLOCK) {
                    let ts = &t_star[start..(start + PREDICT_BLOCK).min(t_star.len())];
                    // K(t*, t), one column per test point.
                    let kt = Mat::from_fn(n, ts.len(), |i, j| h.ess(ts[j] - self.t[i]));
                    for (j, m) in mean[start..start + ts.len()].iter_mut().enumerate() {
                        *m = (0..n).map(|i| kt[(i, j)] * alpha[i]).sum();
                    }
                    if let Some(out) = std.as_deref_mut() {
                        // v = L \ k*, var = k** − vᵀv (clipped at 0, as scikit-learn).
                        let mut v = kt;
                        linalg::solve_lower_in_place(llt, v.as_mut());
                        for (j, o) in out[start..start + ts.len()].iter_mut().enumerate() {
                            let vv: f64 = (0..n).map(|i| v[(i, j)] * v[(i, j)]).sum();
                            *o = (prior_var - vv).max(0.0);
                        }
                    }
                }
            }
            Solver::Features { factor, psi_alpha } => {
                let d = psi_alpha.len();
                // Blocks of test points: ψ* as the columns of a D × block matrix, one
                // triangular solve per block.
                let mut rows = Mat::<f64>::zeros(d, PREDICT_BLOCK.min(t_star.len()));
                for start in (0..t_star.len()).step_by(PREDICT_BLOCK) {
                    let ts = &t_star[start..(start + PREDICT_BLOCK).min(t_star.len())];
                    factor.feature_rows(ts, rows.subcols_mut(0, ts.len()));
                    for j in 0..ts.len() {
                        mean[start + j] = (0..d).map(|c| rows[(c, j)] * psi_alpha[c]).sum();
                    }
                    if let Some(out) = std.as_deref_mut() {
                        factor.variance_of_rows(rows.subcols_mut(0, ts.len()), &mut out[start..start + ts.len()]);
                    }
                }
            }
        }
        for m in mean.iter_mut() {
            *m = *m * self.y_std + self.y_mean;
        }
        if let Some(out) = std {
            for o in out.iter_mut() {
                *o = (*o * self.y_std * self.y_std).sqrt();
            }
        }
        Ok(())
    }

    /// Posterior mean and standard deviation at `t_star`.
    pub fn predict(&self, t_star: &[f64]) -> Result<(Vec<f64>, Vec<f64>)> {
        let mut mean = vec![0.0; t_star.len()];
        let mut std = vec![0.0; t_star.len()];
        self.predict_into(t_star, &mut mean, Some(&mut std))?;
        Ok((mean, std))
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    pub(crate) use crate::testing::Rng;

    fn data(m: usize, period: f64, seed: u64) -> (Vec<f64>, Vec<f64>) {
        let mut rng = Rng::new(seed);
        let t: Vec<f64> = (1..=m).map(|i| i as f64).collect();
        let y = t
            .iter()
            .map(|ti| 3.0 + (2.0 * PI * ti / period).sin() + 0.4 * (4.0 * PI * ti / period).cos() + 0.1 * rng.normal())
            .collect();
        (t, y)
    }

    #[test]
    fn engines_agree_on_lml_gradient_and_prediction() {
        for (m, l, seed) in [(60, 1.0, 1), (300, 0.3, 2), (500, 3.0, 3), (200, 0.7, 4)] {
            let (t, y) = data(m, 37.3, seed);
            let h = Hyper::new(1.7, l, 37.0, 0.02).unwrap();
            let (ld, gd) = log_marginal_likelihood(&t, &y, &h, 1e-10, Engine::Dense, true).unwrap();
            let (lf, gf) = log_marginal_likelihood(&t, &y, &h, 1e-10, Engine::Features, true).unwrap();
            assert!((ld - lf).abs() < 1e-9 * ld.abs(), "m {m} l {l}: {ld} vs {lf}");
            let (gd, gf) = (gd.unwrap(), gf.unwrap());
            for i in 0..4 {
                assert!((gd[i] - gf[i]).abs() < 1e-7 * (1.0 + gd[i].abs()), "m {m} l {l} θ{i}: {gd:?} vs {gf:?}");
            }
            let mut cfg = GpConfig::new(h).unwrap();
            cfg.engine = Engine::Dense;
            let dense = FittedGp::fit(&cfg, &t, &y, false, None).unwrap();
            cfg.engine = Engine::Features;
            let feat = FittedGp::fit(&cfg, &t, &y, false, None).unwrap();
            let ts: Vec<f64> = (0..50).map(|i| m as f64 + 1.0 + i as f64 * 1.5).collect();
            let (md, sd) = dense.predict(&ts).unwrap();
            let (mf, sf) = feat.predict(&ts).unwrap();
            for j in 0..ts.len() {
                assert!((md[j] - mf[j]).abs() < 1e-8 * 3.0, "mean {j}");
                assert!((sd[j] - sf[j]).abs() < 1e-9, "std {j}: {} vs {}", sd[j], sf[j]);
            }
        }
    }

    /// Each gradient component within `rel` of the reference, with an absolute floor of 1e-9
    /// times the size of the terms it is the difference of (the traces are O(M), the largest
    /// component sets the quadratic terms): an ill-conditioned K cannot give a component that
    /// nearly cancels to more digits in either engine.
    fn gradient_close(g: &[f64; 4], reference: &[f64; 4], rel: f64, m: usize) -> bool {
        let scale = reference.iter().fold(m as f64, |a, v| a.max(v.abs()));
        (0..4).all(|i| (g[i] - reference[i]).abs() <= rel * reference[i].abs() + 1e-9 * scale)
    }

    #[test]
    fn spectral_engine_equals_dense_on_random_hyperparameters() {
        let mut rng = Rng::new(2026);
        let log_uniform = |rng: &mut Rng, lo: f64, hi: f64| (lo.ln() + rng.uniform() * (hi / lo).ln()).exp();
        for case in 0..60 {
            let m = 40 + (rng.uniform() * 360.0) as usize;
            let period = log_uniform(&mut rng, 5.0, 300.0);
            let h = Hyper::new(
                log_uniform(&mut rng, 1e-2, 1e2),
                log_uniform(&mut rng, 0.25, 10.0),
                period * (0.9 + 0.2 * rng.uniform()),
                log_uniform(&mut rng, 1e-4, 1.0),
            )
            .unwrap();
            let (mut t, y) = data(m, period, 100 + case);
            if case % 4 == 3 {
                // Irregular inputs: the explicit products instead of the closed forms.
                for v in t.iter_mut() {
                    *v += 0.4 * rng.uniform();
                }
            }
            let (ld, gd) = log_marginal_likelihood(&t, &y, &h, 1e-10, Engine::Dense, true).unwrap();
            let (lf, gf) = log_marginal_likelihood(&t, &y, &h, 1e-10, Engine::Features, true).unwrap();
            assert!((ld - lf).abs() <= 1e-9 * ld.abs(), "case {case} {h:?} M {m}: {ld} vs {lf}");
            let (gd, gf) = (gd.unwrap(), gf.unwrap());
            assert!(gradient_close(&gf, &gd, 1e-6, m), "case {case} {h:?} M {m}: {gf:?} vs {gd:?}");
            let mut cfg = GpConfig::new(h).unwrap();
            cfg.engine = Engine::Dense;
            let dense = FittedGp::fit(&cfg, &t, &y, false, None).unwrap();
            cfg.engine = Engine::Features;
            let feat = FittedGp::fit(&cfg, &t, &y, false, None).unwrap();
            let ts: Vec<f64> = (0..30).map(|i| m as f64 + 0.5 + i as f64 * 3.7).collect();
            let (md, sd) = dense.predict(&ts).unwrap();
            let (mf, sf) = feat.predict(&ts).unwrap();
            let scale = y.iter().fold(0.0f64, |a, v| a.max(v.abs()));
            for j in 0..ts.len() {
                assert!((md[j] - mf[j]).abs() <= 1e-8 * scale, "case {case} mean {j}: {} vs {}", md[j], mf[j]);
                assert!((sd[j] - sf[j]).abs() <= 1e-10 * sd[j].max(1.0), "case {case} std {j}: {} vs {}", sd[j], sf[j]);
            }
        }
    }

    #[test]
    fn lml_gradient_matches_finite_differences() {
        let (t, y) = data(150, 23.0, 7);
        let h = Hyper::new(0.9, 0.8, 23.5, 0.05).unwrap();
        for engine in [Engine::Dense, Engine::Features] {
            let (_, g) = log_marginal_likelihood(&t, &y, &h, 1e-10, engine, true).unwrap();
            let g = g.unwrap();
            for i in 0..4 {
                let e = 1e-5;
                let mut tp = h.theta();
                let mut tm = h.theta();
                tp[i] += e;
                tm[i] -= e;
                let fp =
                    log_marginal_likelihood(&t, &y, &Hyper::from_theta(tp).unwrap(), 1e-10, engine, false).unwrap().0;
                let fm =
                    log_marginal_likelihood(&t, &y, &Hyper::from_theta(tm).unwrap(), 1e-10, engine, false).unwrap().0;
                let fd = (fp - fm) / (2.0 * e);
                assert!((fd - g[i]).abs() < 1e-5 * (1.0 + g[i].abs()), "{engine:?} θ{i}: fd {fd} vs {}", g[i]);
            }
        }
    }

    #[test]
    fn optimisation_increases_the_likelihood_and_respects_bounds() {
        let (t, y) = data(400, 41.0, 11);
        let h = Hyper::new(1.0, 1.0, 40.0, 0.1).unwrap();
        let cfg = GpConfig { normalize_y: true, ..GpConfig::new(h).unwrap() };
        let fixed = FittedGp::fit(&cfg, &t, &y, false, None).unwrap();
        let tuned = FittedGp::fit(&cfg, &t, &y, true, None).unwrap();
        assert!(tuned.log_marginal_likelihood() > fixed.log_marginal_likelihood());
        assert!(cfg.bounds.contains(&tuned.hyper()));
        assert!((tuned.hyper().periodicity - 41.0).abs() < 0.5, "{:?}", tuned.hyper());
        // Warm start from the optimum stays there.
        let again = FittedGp::fit(&cfg, &t, &y, true, Some(tuned.hyper())).unwrap();
        assert!(
            (again.log_marginal_likelihood() - tuned.log_marginal_likelihood()).abs()
                < 1e-8 * tuned.log_marginal_likelihood().abs()
        );
    }

    #[test]
    fn bad_data_is_an_error_not_a_panic() {
        let h = Hyper::new(1.0, 1.0, 10.0, 0.1).unwrap();
        let cfg = GpConfig::new(h).unwrap();
        assert!(matches!(
            FittedGp::fit(&cfg, &[1.0, 2.0], &[1.0], false, None),
            Err(GrainsError::LengthMismatch { .. })
        ));
        assert!(matches!(
            FittedGp::fit(&cfg, &[1.0, 2.0], &[1.0, f64::NAN], false, None),
            Err(GrainsError::NonFinite { index: 1, .. })
        ));
        assert!(FittedGp::fit(&cfg, &[1.0], &[1.0], false, None).is_err());
        let big: Vec<f64> = (0..MAX_DENSE_POINTS + 1).map(|i| i as f64).collect();
        let dense = GpConfig { engine: Engine::Dense, ..cfg };
        assert!(matches!(FittedGp::fit(&dense, &big, &big, false, None), Err(GrainsError::InvalidArgument { .. })));
        // Duplicate inputs with no noise at all: singular, factored after jitter or a typed error.
        let h0 = Hyper { noise_level: 1e-300, ..h };
        let cfg0 = GpConfig { hyper: h0, alpha: 0.0, engine: Engine::Dense, ..cfg };
        match FittedGp::fit(&cfg0, &[1.0, 1.0, 1.0], &[1.0, 1.0, 1.0], false, None) {
            Ok(_) | Err(GrainsError::NotPositiveDefinite { .. }) => {}
            Err(e) => panic!("unexpected {e}"),
        }
    }
}

#[cfg(test)]
mod property_tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        /// L·Lᵀ reconstructs the kernel matrix the Cholesky factored, for arbitrary inputs and
        /// hyperparameters (tolerance scaled by size, as faer's own tests).
        #[test]
        fn cholesky_reconstructs_the_kernel_matrix(
            n in 2usize..40,
            variance in 1e-3f64..1e3,
            length_scale in 0.1f64..10.0,
            periodicity in 2.0f64..200.0,
            noise in 1e-4f64..10.0,
            seed in any::<u64>(),
        ) {
            let mut rng = tests::Rng::new(seed);
            let t: Vec<f64> = (0..n).map(|_| rng.uniform() * 500.0).collect();
            let h = Hyper::new(variance, length_scale, periodicity, noise).unwrap();
            let k = Mat::from_fn(n, n, |i, j| h.ess(t[i] - t[j]) + if i == j { noise } else { 0.0 });
            let (llt, _) = crate::linalg::cholesky(k.clone()).unwrap();
            let l = llt.L();
            let rebuilt = l * l.transpose();
            let tol = f64::EPSILON * 8.0 * n as f64 * (variance + noise);
            for i in 0..n {
                for j in 0..n {
                    prop_assert!((rebuilt[(i, j)] - k[(i, j)]).abs() <= tol, "({i},{j}): {} vs {}", rebuilt[(i, j)], k[(i, j)]);
                }
            }
        }
    }
}
