//! Preprocessing stages: zeroing against a still period and a causal Butterworth low-pass.
//!
//! Each stage is its own type and none is applied unless a caller builds one: the detector sees
//! raw forces by default. Stages share the [`Stage`] trait (an `N`-channel sample in, an
//! `N`-channel sample or "not ready" out) and compose with [`Chain`]; the F/T pipeline of the
//! paper's set-up is [`ForcePipeline`] = zero, then low-pass each of (fx, fy).
//!
//! * [`butterworth_low_pass`] designs the filter as second-order sections ([`Sos`]), the same
//!   design as `scipy.signal.butter(order, cutoff_hz, btype="low", fs=sample_rate_hz,
//!   output="sos")`: the analog prototype's poles, the bilinear transform with prewarping, and
//!   scipy's "nearest" pairing of poles and zeros into sections, in scipy's section order.
//! * [`SosFilter`] runs any such design one sample at a time, direct form II transposed per
//!   section, with the same arithmetic as `scipy.signal.sosfilt` (zero initial state by
//!   default; optionally the steady state of `scipy.signal.sosfilt_zi` scaled by the first
//!   sample). [`ButterworthLowPass`] is the design and its state in one value.
//! * [`Zeroing`] averages the first `n_still` samples per channel and subtracts that offset
//!   from every later sample.
//!
//! The per-sample paths do not allocate: all state is reserved when a stage is built. A
//! non-finite input is a typed error and leaves the stage's state as it was (an IIR state that
//! has seen a NaN would return NaN for ever).
//!
//! The module is split by responsibility: the design (`design.rs`), the runtime filter
//! (`sos.rs`) and the stages (`stages.rs`); every type is re-exported here.

mod design;
mod sos;
mod stages;

pub use design::{butterworth_low_pass, Sos, MAX_ORDER};
pub use sos::{ButterworthLowPass, InitialState, SosFilter};
pub use stages::{Chain, ForcePipeline, PerChannel, Stage, Zeroing};

#[cfg(test)]
mod tests;
