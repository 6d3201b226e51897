//! GRAINS core: the real-time part of haptic proximity sensing in granular media.
//!
//! * [`spiral`] — the spiral trajectory of the paper (eq:path_xi … eq:T_equation).
//! * [`kernel`] — the ESS + White covariance (eq:periodic_kernel, eq:noise_kernel) and its
//!   Fourier–Bessel weights.
//! * [`linalg`] — the dense linear algebra: Cholesky with bounded jitter, log-determinant,
//!   triangular solves (faer).
//! * [`basis`] — the Fourier basis of the features and its products (closed form on a grid).
//! * [`features`] — the feature factorisation A = sI + ΨᵀΨ: amplitudes, LML, predictive variance.
//! * [`optimize`] — the bounded quasi-Newton optimiser of the hyperparameters.
//! * [`gp`] — exact Gaussian-process regression: dense (M×M Cholesky) and structured
//!   (features, Woodbury) engines, log marginal likelihood and hyperparameter fitting.
//! * [`spectral`] — the sliding window at fixed hyperparameters (and the basis, re-exported).
//! * [`refit`] — the refit of both detectors: schedule, grids, horizon, warm start, sliding window.
//! * [`detector`] — the streaming z-score detector (eq:force_pattern, eq:z_scores, eq:grains_eq)
//!   and the fixed force-threshold baseline.
//! * [`live`] — the same detector for the robot loop: refits on a worker thread, `push` never
//!   waits, a model that does not arrive in time is a fail-safe stop.
//! * [`filter`] — composable preprocessing stages: zeroing and a causal Butterworth low-pass
//!   (design, runtime filter, stages).
//!
//! Each module imports only modules listed before it here, in this order: error; kernel, linalg;
//! basis; features; optimize; gp; spectral; refit; detector; live (spiral and the filter modules
//! import only error).
//!
//! No Python here: this crate builds and tests with plain `cargo`.

pub mod basis;
pub mod detector;
pub mod error;
pub mod features;
pub mod filter;
pub mod gp;
pub mod kernel;
pub mod linalg;
pub mod live;
pub mod optimize;
pub mod refit;
pub mod spectral;
pub mod spiral;
#[cfg(test)]
pub(crate) mod testing;

pub use error::{GrainsError, Result};
