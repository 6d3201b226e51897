//! A bounded quasi-Newton minimiser for the 4 log-hyperparameters.
//!
//! Projected BFGS with an active set: coordinates at a bound whose gradient pushes outwards are
//! held, the inverse-Hessian model acts on the rest, and an Armijo backtracking line search
//! projects every trial point into the box. A few Newton steps on a finite-difference Hessian
//! (from analytic gradients) then polish the optimum: the LML of the ESS kernel has a flat valley
//! between the variance and the length scale beside a steep period direction, where quasi-Newton
//! steps alone stall. In four dimensions this reaches the same optimum as scipy's L-BFGS-B (what
//! scikit-learn uses) from the same start, and converges tighter.

use crate::error::{GrainsError, Result};
use std::cell::RefCell;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

thread_local! {
    /// The cancel flag of the minimisations run on this thread, if any ([`with_cancel`]).
    static CANCEL: RefCell<Option<Arc<AtomicBool>>> = const { RefCell::new(None) };
}

/// Runs `f` with `flag` as the cancel flag of every minimisation it starts on this thread: once
/// another thread sets the flag, the minimisation stops before its next evaluation with
/// [`GrainsError::Interrupted`]. A single evaluation is not interrupted. The flag is a thread's
/// context rather than an [`Options`] field, so that the options stay `Copy`.
pub fn with_cancel<R>(flag: Arc<AtomicBool>, f: impl FnOnce() -> R) -> R {
    struct Restore(Option<Arc<AtomicBool>>);
    impl Drop for Restore {
        fn drop(&mut self) {
            CANCEL.with(|c| *c.borrow_mut() = self.0.take());
        }
    }
    let _restore = Restore(CANCEL.with(|c| c.borrow_mut().replace(flag)));
    f()
}

fn cancelled() -> bool {
    CANCEL.with(|c| c.borrow().as_ref().is_some_and(|f| f.load(Ordering::Relaxed)))
}

/// Stopping rules.
#[derive(Debug, Clone, Copy)]
pub struct Options {
    /// Most iterations.
    pub max_iter: usize,
    /// Stop when the largest projected gradient component is below `gtol · max(1, |f|)`.
    pub gtol: f64,
    /// Stop when an accepted step changes f by less than `ftol · max(1, |f|)`.
    pub ftol: f64,
    /// Most objective evaluations: more is an error ([`GrainsError::OverBudget`]).
    pub max_evaluations: usize,
    /// Most wall time, s (None: no limit): more is an error ([`GrainsError::OverBudget`]).
    pub time_budget_s: Option<f64>,
}

/// Default of [`Options::max_evaluations`]: above what the iteration limit allows in practice
/// (a fit uses tens to hundreds), and a bound on the pathological fits.
pub const DEFAULT_MAX_EVALUATIONS: usize = 5000;

impl Default for Options {
    fn default() -> Self {
        Self { max_iter: 200, gtol: 1e-10, ftol: 1e-15, max_evaluations: DEFAULT_MAX_EVALUATIONS, time_budget_s: None }
    }
}

/// Counts evaluations and enforces the budget.
struct Budget {
    start: Option<Instant>,
    opts: Options,
}

impl Budget {
    fn new(opts: Options) -> Self {
        Self { start: opts.time_budget_s.map(|_| Instant::now()), opts }
    }

    /// Checks the budget (and the cancel flag) before evaluation number `evaluations + 1`.
    fn check(&self, evaluations: usize) -> Result<()> {
        if cancelled() {
            return Err(GrainsError::Interrupted { evaluations });
        }
        let elapsed_s = self.start.map_or(0.0, |s| s.elapsed().as_secs_f64());
        let over_time = self.opts.time_budget_s.is_some_and(|b| elapsed_s > b);
        if evaluations >= self.opts.max_evaluations || over_time {
            return Err(GrainsError::OverBudget {
                evaluations,
                elapsed_s,
                max_evaluations: self.opts.max_evaluations,
                budget_s: self.opts.time_budget_s,
            });
        }
        Ok(())
    }
}

/// The result of a minimisation.
#[derive(Debug, Clone, Copy)]
pub struct Minimum {
    /// Where the minimum was found.
    pub x: [f64; 4],
    /// The objective there.
    pub f: f64,
    /// Objective evaluations used.
    pub evaluations: usize,
    /// Iterations used.
    pub iterations: usize,
}

fn project(x: [f64; 4], lo: &[f64; 4], hi: &[f64; 4]) -> [f64; 4] {
    let mut y = x;
    for i in 0..4 {
        y[i] = y[i].clamp(lo[i], hi[i]);
    }
    y
}

fn dot(a: &[f64; 4], b: &[f64; 4]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Minimises `f` (returning value and gradient) over the box [lo, hi] from `x0`.
///
/// A non-finite value at a trial point counts as +∞ (the line search backs off); an error from
/// `f` at the start point is returned.
pub fn minimize<F>(mut f: F, x0: [f64; 4], lo: [f64; 4], hi: [f64; 4], opts: Options) -> Result<Minimum>
where
    F: FnMut(&[f64; 4]) -> Result<(f64, [f64; 4])>,
{
    let budget = Budget::new(opts);
    let mut x = project(x0, &lo, &hi);
    let (mut fx, mut g) = f(&x)?;
    let mut evaluations = 1;
    let mut h = identity();
    let mut iterations = 0;
    let mut first = true;
    while iterations < opts.max_iter {
        iterations += 1;
        // Active set: at a bound with the gradient pointing out of the box.
        let mut free = [true; 4];
        for i in 0..4 {
            let at_lo = x[i] <= lo[i] && g[i] > 0.0;
            let at_hi = x[i] >= hi[i] && g[i] < 0.0;
            free[i] = !(at_lo || at_hi || lo[i] == hi[i]);
        }
        let pg_max = (0..4).filter(|&i| free[i]).map(|i| g[i].abs()).fold(0.0, f64::max);
        if pg_max <= opts.gtol * fx.abs().max(1.0) {
            break;
        }
        let mut d = [0.0; 4];
        for i in (0..4).filter(|&i| free[i]) {
            d[i] = -(0..4).filter(|&j| free[j]).map(|j| h[i][j] * g[j]).sum::<f64>();
        }
        if dot(&d, &g) >= 0.0 {
            h = identity();
            for i in 0..4 {
                d[i] = if free[i] { -g[i] } else { 0.0 };
            }
        }
        let mut step = if first { (1.0 / pg_max).min(1.0) } else { 1.0 };
        first = false;
        let mut accepted = None;
        for _ in 0..60 {
            let mut trial = x;
            for i in 0..4 {
                trial[i] += step * d[i];
            }
            let trial = project(trial, &lo, &hi);
            let s: [f64; 4] = std::array::from_fn(|i| trial[i] - x[i]);
            if s.iter().all(|v| *v == 0.0) {
                break;
            }
            budget.check(evaluations)?;
            evaluations += 1;
            if let Ok((ft, gt)) = f(&trial) {
                if ft.is_finite() && gt.iter().all(|v| v.is_finite()) && ft <= fx + 1e-4 * dot(&g, &s) {
                    accepted = Some((trial, ft, gt, s));
                    break;
                }
            }
            step *= 0.5;
        }
        let Some((xn, fnew, gn, s)) = accepted else { break };
        let y: [f64; 4] = std::array::from_fn(|i| gn[i] - g[i]);
        let sy = dot(&s, &y);
        if sy > 1e-12 * dot(&s, &s).sqrt() * dot(&y, &y).sqrt() {
            bfgs_update(&mut h, &s, &y, sy);
        }
        let df = fx - fnew;
        x = xn;
        fx = fnew;
        g = gn;
        if df.abs() <= opts.ftol * fx.abs().max(1.0) {
            break;
        }
    }
    // Newton polish.
    for _ in 0..8 {
        let free: [bool; 4] = std::array::from_fn(|i| {
            !((x[i] <= lo[i] && g[i] > 0.0) || (x[i] >= hi[i] && g[i] < 0.0) || lo[i] == hi[i])
        });
        let pg_max = (0..4).filter(|&i| free[i]).map(|i| g[i].abs()).fold(0.0, f64::max);
        if pg_max <= opts.gtol * fx.abs().max(1.0) {
            break;
        }
        // Forward differences of the gradient, symmetrised.
        let mut hess = [[0.0; 4]; 4];
        let mut ok = true;
        for j in (0..4).filter(|&j| free[j]) {
            let step = 1e-6 * (1.0 + x[j].abs());
            let mut xp = x;
            xp[j] = if x[j] + step <= hi[j] { x[j] + step } else { x[j] - step };
            let hj = xp[j] - x[j];
            budget.check(evaluations)?;
            evaluations += 1;
            match f(&xp) {
                Ok((_, gp)) if gp.iter().all(|v| v.is_finite()) => {
                    for i in 0..4 {
                        hess[i][j] = (gp[i] - g[i]) / hj;
                    }
                }
                _ => ok = false,
            }
        }
        if !ok {
            break;
        }
        for i in 0..4 {
            for j in 0..i {
                let m = 0.5 * (hess[i][j] + hess[j][i]);
                hess[i][j] = m;
                hess[j][i] = m;
            }
        }
        let Some(d) = newton_direction(&hess, &g, &free) else { break };
        let mut step = 1.0;
        let mut accepted = None;
        for _ in 0..30 {
            let trial = project(std::array::from_fn(|i| x[i] + step * d[i]), &lo, &hi);
            let s: [f64; 4] = std::array::from_fn(|i| trial[i] - x[i]);
            budget.check(evaluations)?;
            evaluations += 1;
            // Near the optimum f changes by less than its rounding noise (≈ 1e-11 relative for
            // an LML at M = 500), while the gradient stays accurate: a Newton step is taken when
            // it shrinks the projected gradient without raising f beyond that noise.
            if let Ok((ft, gt)) = f(&trial) {
                let noise = 1e-10 * fx.abs().max(1.0);
                let sufficient = ft <= fx + 1e-4 * dot(&g, &s);
                let flatter =
                    ft <= fx + noise && projected_norm(&trial, &gt, &lo, &hi) < projected_norm(&x, &g, &lo, &hi);
                if ft.is_finite() && gt.iter().all(|v| v.is_finite()) && (sufficient || flatter) {
                    accepted = Some((trial, ft, gt));
                    break;
                }
            }
            step *= 0.5;
        }
        let Some((xn, fnew, gn)) = accepted else { break };
        iterations += 1;
        (x, fx, g) = (xn, fnew, gn);
    }
    Ok(Minimum { x, f: fx, evaluations, iterations })
}

/// The largest gradient component not blocked by a bound.
fn projected_norm(x: &[f64; 4], g: &[f64; 4], lo: &[f64; 4], hi: &[f64; 4]) -> f64 {
    (0..4)
        .filter(|&i| !((x[i] <= lo[i] && g[i] > 0.0) || (x[i] >= hi[i] && g[i] < 0.0) || lo[i] == hi[i]))
        .map(|i| g[i].abs())
        .fold(0.0, f64::max)
}

/// Solves H d = −g on the free coordinates (Cholesky of H + λI, λ raised until it succeeds).
fn newton_direction(h: &[[f64; 4]; 4], g: &[f64; 4], free: &[bool; 4]) -> Option<[f64; 4]> {
    let idx: Vec<usize> = (0..4).filter(|&i| free[i]).collect();
    let n = idx.len();
    if n == 0 {
        return None;
    }
    let scale = idx.iter().map(|&i| h[i][i].abs()).fold(0.0, f64::max).max(1e-300);
    let mut lambda = 0.0;
    for _ in 0..20 {
        // Cholesky of the free block.
        let mut l = [[0.0; 4]; 4];
        let mut ok = true;
        'outer: for a in 0..n {
            for b in 0..=a {
                let mut v = h[idx[a]][idx[b]] + if a == b { lambda } else { 0.0 };
                for k in 0..b {
                    v -= l[a][k] * l[b][k];
                }
                if a == b {
                    if v <= 0.0 || !v.is_finite() {
                        ok = false;
                        break 'outer;
                    }
                    l[a][a] = v.sqrt();
                } else {
                    l[a][b] = v / l[b][b];
                }
            }
        }
        if ok {
            let mut z = [0.0; 4];
            for a in 0..n {
                let mut v = -g[idx[a]];
                for k in 0..a {
                    v -= l[a][k] * z[k];
                }
                z[a] = v / l[a][a];
            }
            let mut w = [0.0; 4];
            for a in (0..n).rev() {
                let mut v = z[a];
                for k in a + 1..n {
                    v -= l[k][a] * w[k];
                }
                w[a] = v / l[a][a];
            }
            let mut d = [0.0; 4];
            for (a, &i) in idx.iter().enumerate() {
                d[i] = w[a];
            }
            return Some(d);
        }
        lambda = if lambda == 0.0 { 1e-10 * scale } else { lambda * 10.0 };
    }
    None
}

fn identity() -> [[f64; 4]; 4] {
    std::array::from_fn(|i| std::array::from_fn(|j| if i == j { 1.0 } else { 0.0 }))
}

/// H ← (I − ρ s yᵀ) H (I − ρ y sᵀ) + ρ s sᵀ, ρ = 1/(yᵀs).
fn bfgs_update(h: &mut [[f64; 4]; 4], s: &[f64; 4], y: &[f64; 4], sy: f64) {
    let rho = 1.0 / sy;
    let hy: [f64; 4] = std::array::from_fn(|i| (0..4).map(|j| h[i][j] * y[j]).sum());
    let yhy = dot(y, &hy);
    for i in 0..4 {
        for j in 0..4 {
            h[i][j] += -rho * (hy[i] * s[j] + s[i] * hy[j]) + (rho * rho * yhy + rho) * s[i] * s[j];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_set_cancel_flag_stops_the_minimisation_before_its_next_evaluation() {
        // The objective sets the flag at its third call, as another thread would on Ctrl-C.
        let flag = Arc::new(AtomicBool::new(false));
        let calls = std::cell::Cell::new(0usize);
        let f = |x: &[f64; 4]| {
            calls.set(calls.get() + 1);
            if calls.get() == 3 {
                flag.store(true, Ordering::Relaxed);
            }
            // Rosenbrock's valley: tens of evaluations to its minimum at (1, 1, 1, 1).
            let mut v = 0.0;
            let mut g = [0.0; 4];
            for i in 0..3 {
                let (a, b) = (x[i + 1] - x[i] * x[i], 1.0 - x[i]);
                v += 100.0 * a * a + b * b;
                g[i] += -400.0 * a * x[i] - 2.0 * b;
                g[i + 1] += 200.0 * a;
            }
            Ok((v, g))
        };
        let r = with_cancel(flag.clone(), || minimize(f, [0.0; 4], [-5.0; 4], [5.0; 4], Options::default()));
        assert!(matches!(r, Err(GrainsError::Interrupted { evaluations: 3 })), "{r:?}");
        assert_eq!(calls.get(), 3);
        // The flag is this call's context only: the same minimisation outside it goes on.
        calls.set(0);
        let m = minimize(f, [0.0; 4], [-5.0; 4], [5.0; 4], Options::default()).unwrap();
        assert!(m.evaluations > 3 && m.f < 1e-8, "{m:?}");
        // An unset flag changes nothing.
        let m = with_cancel(Arc::new(AtomicBool::new(false)), || {
            minimize(
                |x: &[f64; 4]| Ok((x[0] * x[0], [2.0 * x[0], 0.0, 0.0, 0.0])),
                [1.0; 4],
                [-5.0; 4],
                [5.0; 4],
                Options::default(),
            )
        });
        assert!(m.unwrap().x[0].abs() < 1e-8);
    }

    #[test]
    fn finds_the_minimum_of_a_rotated_quadratic_inside_the_box() {
        let c = [0.3, -1.2, 2.0, 0.7];
        let f = |x: &[f64; 4]| {
            let d: [f64; 4] = std::array::from_fn(|i| x[i] - c[i]);
            let v = d[0] * d[0] + 3.0 * d[1] * d[1] + d[0] * d[1] + 10.0 * d[2] * d[2] + 0.1 * d[3] * d[3];
            let g = [2.0 * d[0] + d[1], 6.0 * d[1] + d[0], 20.0 * d[2], 0.2 * d[3]];
            Ok((v, g))
        };
        let m = minimize(f, [0.0; 4], [-5.0; 4], [5.0; 4], Options::default()).unwrap();
        for i in 0..4 {
            assert!((m.x[i] - c[i]).abs() < 1e-8, "{:?}", m.x);
        }
        // With the box cutting the minimum off, the constrained optimum sits on the bound.
        let m = minimize(f, [0.0; 4], [-5.0, -5.0, -5.0, 1.0], [5.0, 5.0, 1.5, 5.0], Options::default()).unwrap();
        assert!((m.x[2] - 1.5).abs() < 1e-12 && (m.x[3] - 1.0).abs() < 1e-12, "{:?}", m.x);
        assert!((m.x[0] - c[0]).abs() < 1e-7 && (m.x[1] - c[1]).abs() < 1e-7);
    }

    #[test]
    fn rosenbrock_in_two_coordinates() {
        let f = |x: &[f64; 4]| {
            let (a, b) = (x[0], x[1]);
            let v = (1.0 - a).powi(2) + 100.0 * (b - a * a).powi(2) + x[2] * x[2] + x[3] * x[3];
            let g = [-2.0 * (1.0 - a) - 400.0 * a * (b - a * a), 200.0 * (b - a * a), 2.0 * x[2], 2.0 * x[3]];
            Ok((v, g))
        };
        let m = minimize(f, [-1.2, 1.0, 0.5, -0.5], [-3.0; 4], [3.0; 4], Options::default()).unwrap();
        assert!((m.x[0] - 1.0).abs() < 1e-6 && (m.x[1] - 1.0).abs() < 1e-6, "{m:?}");
    }
}
