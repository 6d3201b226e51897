//! The dense linear algebra of the core, on faer: the Cholesky factorisation with bounded jitter
//! escalation, the log-determinant from the factor, and the triangular solves. Both GP engines
//! (the M×M kernel matrix and the (2J+1)×(2J+1) feature matrix) and the sliding window factor
//! through here.

use crate::error::{GrainsError, Result};
use faer::linalg::solvers::Llt;
use faer::{Mat, MatMut, Side};

/// Jitter escalations tried after a failed Cholesky before giving up: 1e-12, 1e-10, 1e-8 and
/// 1e-6 times the mean diagonal. The jitter used is reported ([`crate::gp::FittedGp::jitter`]).
pub const MAX_JITTER_ATTEMPTS: usize = 4;

/// Cholesky with bounded jitter escalation: first as given, then adding
/// 1e-12·mean(diag)·100^k to the diagonal, k = 0..MAX_JITTER_ATTEMPTS; returns the factor and the
/// jitter added.
pub fn cholesky(mut a: Mat<f64>) -> Result<(Llt<f64>, f64)> {
    let n = a.nrows();
    if let Some(bad) = (0..n).map(|i| a[(i, i)]).position(|v| !v.is_finite()) {
        return Err(GrainsError::NonFinite { name: "kernel diagonal", index: bad, value: a[(bad, bad)] });
    }
    let scale = (0..n).map(|i| a[(i, i)]).sum::<f64>() / n as f64;
    let mut added = 0.0;
    let mut last_pivot = 0;
    for attempt in 0..=MAX_JITTER_ATTEMPTS {
        match a.llt(Side::Lower) {
            Ok(llt) => return Ok((llt, added)),
            Err(faer::linalg::solvers::LltError::NonPositivePivot { index }) => last_pivot = index,
        }
        if attempt == MAX_JITTER_ATTEMPTS {
            break;
        }
        let jitter = 1e-12 * scale * 100f64.powi(attempt as i32);
        for i in 0..n {
            a[(i, i)] += jitter - added;
        }
        added = jitter;
    }
    Err(GrainsError::NotPositiveDefinite { pivot: last_pivot, attempts: MAX_JITTER_ATTEMPTS, jitter: added })
}

/// log|A| = 2 Σ log L_ii from the Cholesky factor of A.
pub fn log_det(llt: &Llt<f64>) -> f64 {
    let l = llt.L();
    2.0 * (0..l.nrows()).map(|i| l[(i, i)].ln()).sum::<f64>()
}

/// B ← L⁻¹ B, L the lower factor of `llt` (every column of B solved, in place).
pub fn solve_lower_in_place(llt: &Llt<f64>, b: MatMut<'_, f64>) {
    faer::linalg::triangular_solve::solve_lower_triangular_in_place(llt.L(), b, faer::Par::Seq);
}

/// A column vector holding `v`.
pub fn column(v: &[f64]) -> Mat<f64> {
    Mat::from_fn(v.len(), 1, |i, _| v[i])
}

#[cfg(test)]
mod tests {
    use super::*;
    use faer::linalg::solvers::Solve;

    #[test]
    fn cholesky_solves_and_log_det_match_a_small_example() {
        // A = [[4, 2], [2, 3]]: L = [[2, 0], [1, √2]], |A| = 8.
        let a = Mat::from_fn(2, 2, |i, j| [[4.0, 2.0], [2.0, 3.0]][i][j]);
        let (llt, jitter) = cholesky(a).unwrap();
        assert_eq!(jitter, 0.0);
        assert!((log_det(&llt) - 8f64.ln()).abs() < 1e-15);
        let mut x = column(&[2.0, 1.0]);
        llt.solve_in_place(x.as_mut());
        assert!((x[(0, 0)] - 0.5).abs() < 1e-15 && x[(1, 0)].abs() < 1e-15);
        let mut v = column(&[2.0, 1.0]);
        solve_lower_in_place(&llt, v.as_mut());
        assert!((v[(0, 0)] - 1.0).abs() < 1e-15 && v[(1, 0)].abs() < 1e-15);
    }

    #[test]
    fn singular_matrices_get_jitter_or_a_typed_error() {
        let ones = Mat::from_fn(3, 3, |_, _| 1.0);
        let (_, jitter) = cholesky(ones).unwrap();
        assert!(jitter > 0.0);
        let negative = Mat::from_fn(2, 2, |i, j| if i == j { -1.0 } else { 0.0 });
        assert!(matches!(cholesky(negative), Err(GrainsError::NotPositiveDefinite { attempts: 4, .. })));
        let nan = Mat::from_fn(2, 2, |i, j| if i == j { f64::NAN } else { 0.0 });
        assert!(matches!(cholesky(nan), Err(GrainsError::NonFinite { .. })));
    }
}
