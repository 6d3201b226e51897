//! The one error type of `grains-core`.
//!
//! Every fallible public function returns [`Result<T>`]. Variants that carry numbers carry
//! them as data, so a binding can map each one to its own exception without parsing text.
//! Panics are reserved for programmer bugs; user data never panics.

/// Errors of the GRAINS core.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GrainsError {
    /// An argument is outside its valid range (a non-positive length scale, a window < 2, ...).
    #[error("invalid argument `{name}`: {reason}")]
    InvalidArgument {
        /// The argument's public name.
        name: &'static str,
        /// What is wrong and what would be accepted.
        reason: String,
    },

    /// Two inputs that must have the same length do not.
    #[error("length mismatch: `{a}` has {len_a} elements but `{b}` has {len_b}")]
    LengthMismatch {
        /// Name of the first input.
        a: &'static str,
        /// Its length.
        len_a: usize,
        /// Name of the second input.
        b: &'static str,
        /// Its length.
        len_b: usize,
    },

    /// A data value is NaN or infinite.
    #[error("non-finite value in `{name}` at index {index}: {value}; clean or drop the sample first")]
    NonFinite {
        /// Name of the input.
        name: &'static str,
        /// Position of the offending value.
        index: usize,
        /// The value itself.
        value: f64,
    },

    /// A timestamp is earlier than (or equal to) the previous one.
    #[error(
        "time went backwards at sample {index}: t = {t_s} s after {previous_s} s; \
         timestamps must increase strictly"
    )]
    TimeNotIncreasing {
        /// Sample index.
        index: usize,
        /// The offending timestamp.
        t_s: f64,
        /// The previous timestamp.
        previous_s: f64,
    },

    /// Two consecutive samples are further apart than the configured tolerance.
    #[error(
        "sample gap of {gap_s} s at sample {index} exceeds the tolerance of {max_gap_s} s; \
         samples were dropped (reset the detector, or raise `max_gap_s`)"
    )]
    SampleGap {
        /// Sample index.
        index: usize,
        /// The gap found.
        gap_s: f64,
        /// The tolerance.
        max_gap_s: f64,
    },

    /// The covariance matrix could not be factored even after adding jitter.
    #[error(
        "Cholesky factorisation failed at pivot {pivot} after {attempts} jitter escalations \
         (last jitter {jitter}); the kernel matrix is not positive definite. Try increasing \
         the noise level or its lower bound."
    )]
    NotPositiveDefinite {
        /// The first non-positive pivot of the last attempt.
        pivot: usize,
        /// How many jittered attempts were made.
        attempts: usize,
        /// The largest jitter tried (added to the diagonal).
        jitter: f64,
    },

    /// The live detector's refit thread could not be started.
    #[error("could not start the refit thread: {reason}")]
    Worker {
        /// What the operating system said.
        reason: String,
    },

    /// A live refit started after the samples of its window had been overwritten (the worker
    /// fell more than a horizon behind the stream).
    #[error(
        "the refit of the window before sample {at_sample} started after its samples were \
         overwritten; the machine is too loaded for this window and horizon"
    )]
    RefitTooLate {
        /// The sample count n of the window (samples n−M..n−1).
        at_sample: usize,
    },

    /// The first training window is not stationary (a step or an outlier in it): the detector
    /// does not arm on it.
    #[error(
        "the first training window (before sample {at_sample}) is not stationary: instability \
         {statistic:.3} robust standard deviations, above the limit of {limit}; a step or an outlier \
         in it would be learned as normal (reset and start again where the force is steady)"
    )]
    UnstableWindow {
        /// The sample count n of the window (samples n−M..n−1).
        at_sample: usize,
        /// Its instability.
        statistic: f64,
        /// The limit.
        limit: f64,
    },

    /// A fit went over its budget of optimiser evaluations or wall time.
    #[error(
        "the fit went over its budget after {evaluations} evaluations and {elapsed_s:.3} s \
         (at most {max_evaluations} evaluations, {budget_s:?} s)"
    )]
    OverBudget {
        /// Evaluations used.
        evaluations: usize,
        /// Wall time used, s.
        elapsed_s: f64,
        /// The evaluation budget.
        max_evaluations: usize,
        /// The wall-time budget, s.
        budget_s: Option<f64>,
    },

    /// The caller cancelled the fit ([`crate::optimize::with_cancel`]): Ctrl-C in the bindings.
    #[error("the fit was interrupted after {evaluations} evaluations")]
    Interrupted {
        /// Evaluations used.
        evaluations: usize,
    },

    /// The hyperparameter optimiser produced a non-finite objective or gradient.
    #[error("the log marginal likelihood is not finite at theta = {theta:?}")]
    NonFiniteObjective {
        /// The log-hyperparameters where it happened.
        theta: [f64; 4],
    },
}

/// Result alias of the core.
pub type Result<T> = std::result::Result<T, GrainsError>;

/// Checks that every value of `xs` is finite.
pub(crate) fn check_finite(name: &'static str, xs: &[f64]) -> Result<()> {
    match xs.iter().position(|x| !x.is_finite()) {
        Some(index) => Err(GrainsError::NonFinite { name, index, value: xs[index] }),
        None => Ok(()),
    }
}

/// Checks that a scalar argument is finite and strictly positive.
pub(crate) fn check_positive(name: &'static str, x: f64) -> Result<()> {
    if x.is_finite() && x > 0.0 {
        Ok(())
    } else {
        Err(GrainsError::InvalidArgument { name, reason: format!("must be finite and > 0, got {x}") })
    }
}

/// Checks that a scalar argument is finite and >= 0.
pub(crate) fn check_non_negative(name: &'static str, x: f64) -> Result<()> {
    if x.is_finite() && x >= 0.0 {
        Ok(())
    } else {
        Err(GrainsError::InvalidArgument { name, reason: format!("must be finite and >= 0, got {x}") })
    }
}

/// Checks that two inputs have the same length.
pub(crate) fn check_same_len(a: &'static str, len_a: usize, b: &'static str, len_b: usize) -> Result<()> {
    if len_a == len_b {
        Ok(())
    } else {
        Err(GrainsError::LengthMismatch { a, len_a, b, len_b })
    }
}
