//! The preprocessing stages: [`Zeroing`] against a still period, the [`Stage`] trait, a filter
//! per channel ([`PerChannel`]), composition ([`Chain`]) and the F/T pipeline
//! ([`ForcePipeline`]).

use super::design::butterworth_low_pass;
use super::sos::{InitialState, SosFilter};
use crate::error::{GrainsError, Result};

/// Zeroing against a still period: the first `n_still` samples are averaged per channel, and
/// that offset is subtracted from every later sample. While the still period lasts,
/// [`push`](Self::push) returns `None`.
#[derive(Debug, Clone)]
pub struct Zeroing<const N: usize> {
    n_still: usize,
    sum: [f64; N],
    n_seen: usize,
    offset: Option<[f64; N]>,
}

impl<const N: usize> Zeroing<N> {
    /// A zeroing stage whose still period is the first `n_still` (≥ 1) samples.
    pub fn new(n_still: usize) -> Result<Self> {
        if n_still == 0 {
            return Err(GrainsError::InvalidArgument {
                name: "n_still",
                reason: "must be at least 1 sample; to skip zeroing, leave the stage out".into(),
            });
        }
        Ok(Self { n_still, sum: [0.0; N], n_seen: 0, offset: None })
    }

    /// Length of the still period in samples.
    pub fn n_still(&self) -> usize {
        self.n_still
    }

    /// The per-channel offset, once the still period is over.
    pub fn offset(&self) -> Option<[f64; N]> {
        self.offset
    }

    /// Whether the still period is over.
    pub fn is_ready(&self) -> bool {
        self.offset.is_some()
    }

    /// Still samples yet to come before output starts.
    pub fn remaining_still(&self) -> usize {
        self.n_still.saturating_sub(self.n_seen)
    }

    /// Takes one sample: `None` while it belongs to the still period, else the sample minus
    /// the offset. A non-finite value is an error and leaves the stage unchanged. Does not
    /// allocate.
    pub fn push(&mut self, x: [f64; N]) -> Result<Option<[f64; N]>> {
        if let Some(value) = x.iter().copied().find(|v| !v.is_finite()) {
            return Err(GrainsError::NonFinite { name: "sample", index: self.n_seen, value });
        }
        self.n_seen = self.n_seen.saturating_add(1);
        match self.offset {
            Some(offset) => Ok(Some(std::array::from_fn(|c| x[c] - offset[c]))),
            None => {
                for (s, v) in self.sum.iter_mut().zip(x) {
                    *s += v;
                }
                if self.n_seen == self.n_still {
                    let n = self.n_still as f64;
                    self.offset = Some(self.sum.map(|s| s / n));
                }
                Ok(None)
            }
        }
    }

    /// Forgets the offset: a new still period starts with the next sample.
    pub fn reset(&mut self) {
        self.sum = [0.0; N];
        self.n_seen = 0;
        self.offset = None;
    }
}

/// A preprocessing stage over `N`-channel samples: each sample in gives a sample out, or
/// `None` while the stage is not ready (a zeroing stage during its still period).
pub trait Stage<const N: usize> {
    /// Takes one sample.
    fn push(&mut self, x: [f64; N]) -> Result<Option<[f64; N]>>;
    /// Forgets every sample.
    fn reset(&mut self);
}

impl<const N: usize> Stage<N> for Zeroing<N> {
    fn push(&mut self, x: [f64; N]) -> Result<Option<[f64; N]>> {
        Zeroing::push(self, x)
    }
    fn reset(&mut self) {
        Zeroing::reset(self);
    }
}

impl Stage<1> for SosFilter {
    fn push(&mut self, x: [f64; 1]) -> Result<Option<[f64; 1]>> {
        Ok(Some([self.process(x[0])?]))
    }
    fn reset(&mut self) {
        SosFilter::reset(self);
    }
}

/// The same filter run independently on each of `N` channels.
#[derive(Debug, Clone)]
pub struct PerChannel<const N: usize> {
    filters: [SosFilter; N],
}

impl<const N: usize> PerChannel<N> {
    /// `N` copies of `filter` (with its current state).
    pub fn new(filter: SosFilter) -> Self {
        Self { filters: std::array::from_fn(|_| filter.clone()) }
    }

    /// The filter of each channel.
    pub fn channels(&self) -> &[SosFilter; N] {
        &self.filters
    }

    /// Filters one sample per channel; a non-finite value in any channel is an error and
    /// leaves every channel unchanged.
    pub fn process(&mut self, x: [f64; N]) -> Result<[f64; N]> {
        let index = self.filters.first().map_or(0, SosFilter::samples_seen);
        if let Some(value) = x.iter().copied().find(|v| !v.is_finite()) {
            return Err(GrainsError::NonFinite { name: "sample", index, value });
        }
        Ok(std::array::from_fn(|c| self.filters[c].step(x[c])))
    }

    /// Forgets every sample on every channel.
    pub fn reset(&mut self) {
        self.filters.iter_mut().for_each(SosFilter::reset);
    }
}

impl<const N: usize> Stage<N> for PerChannel<N> {
    fn push(&mut self, x: [f64; N]) -> Result<Option<[f64; N]>> {
        self.process(x).map(Some)
    }
    fn reset(&mut self) {
        PerChannel::reset(self);
    }
}

/// Two stages in a row: `first`'s output is `second`'s input; while `first` is not ready,
/// `second` sees nothing.
#[derive(Debug, Clone)]
pub struct Chain<A, B> {
    /// The stage applied first.
    pub first: A,
    /// The stage applied to `first`'s output.
    pub second: B,
}

impl<A, B> Chain<A, B> {
    /// `first`, then `second`.
    pub fn new(first: A, second: B) -> Self {
        Self { first, second }
    }
}

impl<const N: usize, A: Stage<N>, B: Stage<N>> Stage<N> for Chain<A, B> {
    fn push(&mut self, x: [f64; N]) -> Result<Option<[f64; N]>> {
        match self.first.push(x)? {
            Some(y) => self.second.push(y),
            None => Ok(None),
        }
    }
    fn reset(&mut self) {
        self.first.reset();
        self.second.reset();
    }
}

/// The force-torque preprocessing for (fx, fy): zero against the still period, then low-pass
/// each channel.
pub type ForcePipeline = Chain<Zeroing<2>, PerChannel<2>>;

impl ForcePipeline {
    /// Zeroing over the first `n_still` samples, then a Butterworth low-pass of `order` at
    /// `cutoff_hz` on each of fx and fy. The filters start from zero state: after zeroing
    /// their input is near zero, so there is nothing to ring on.
    pub fn force(n_still: usize, order: usize, cutoff_hz: f64, sample_rate_hz: f64) -> Result<Self> {
        let sos = butterworth_low_pass(order, cutoff_hz, sample_rate_hz)?;
        Ok(Chain::new(Zeroing::new(n_still)?, PerChannel::new(SosFilter::new(sos, InitialState::Zero))))
    }

    /// Takes one (fx, fy) sample in N: `None` during the still period.
    pub fn push_xy(&mut self, fx_n: f64, fy_n: f64) -> Result<Option<(f64, f64)>> {
        Ok(Stage::push(self, [fx_n, fy_n])?.map(|[x, y]| (x, y)))
    }
}
