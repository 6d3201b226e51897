//! GRAINS core: the real-time part of haptic proximity sensing in granular media.
//!
//! * [`spiral`] — the spiral trajectory of the paper (eq:path_xi … eq:T_equation).
//! * [`kernel`] — the ESS + White covariance (eq:periodic_kernel, eq:noise_kernel).
//! * [`gp`] — exact Gaussian-process regression: dense (faer Cholesky) and structured
//!   (Bessel-feature Woodbury) engines, log marginal likelihood and hyperparameter fitting.
//! * [`spectral`] — the Fourier basis of the features: closed-form products on the sample grid,
//!   and the sliding window at fixed hyperparameters.
//! * [`detector`] — the streaming z-score detector (eq:z_scores, eq:grains_eq) and the fixed
//!   force-threshold baseline.
//! * [`live`] — the same detector for the robot loop: refits on a worker thread, `push` never
//!   waits, a model that does not arrive in time is a fail-safe stop.
//! * [`filter`] — composable preprocessing stages: zeroing and a causal Butterworth low-pass.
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
