//! The runtime filter: [`SosFilter`] runs second-order sections one sample at a time, as
//! `scipy.signal.sosfilt`; [`ButterworthLowPass`] is a design and its running state in one value.

use std::f64::consts::PI;

use super::design::{butterworth_low_pass, Sos};
use crate::error::{check_finite, GrainsError, Result};

/// How a [`SosFilter`] starts after construction or [`SosFilter::reset`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum InitialState {
    /// All delay registers zero, as `scipy.signal.sosfilt(sos, x)`. A signal with a bias
    /// then shows the filter's step response at the start.
    #[default]
    Zero,
    /// The steady state for a constant input equal to the first sample, as
    /// `scipy.signal.sosfilt(sos, x, zi=sosfilt_zi(sos) * x[0])`: a biased signal starts
    /// without ringing.
    SteadyState,
}

/// A causal filter over second-order sections, one sample at a time (direct form II
/// transposed per section, the recursion of `scipy.signal.sosfilt`).
#[derive(Debug, Clone)]
pub struct SosFilter {
    sos: Sos,
    /// Two delay registers per section.
    state: Vec<[f64; 2]>,
    /// `sosfilt_zi`: the registers' steady state for a unit input.
    zi_unit: Vec<[f64; 2]>,
    initial: InitialState,
    /// Samples processed since construction or the last reset.
    n_seen: usize,
}

impl SosFilter {
    /// A filter running `sos` from `initial`.
    pub fn new(sos: Sos, initial: InitialState) -> Self {
        let zi_unit = sos.steady_state_unit();
        let state = vec![[0.0; 2]; sos.len()];
        Self { sos, state, zi_unit, initial, n_seen: 0 }
    }

    /// The design being run.
    pub fn sos(&self) -> &Sos {
        &self.sos
    }

    /// How the filter starts after a reset.
    pub fn initial_state(&self) -> InitialState {
        self.initial
    }

    /// Samples processed since construction or the last [`reset`](Self::reset).
    pub fn samples_seen(&self) -> usize {
        self.n_seen
    }

    /// The delay registers, `[z0, z1]` per section (scipy's `zf`).
    pub fn state(&self) -> &[[f64; 2]] {
        &self.state
    }

    /// Filters one sample. A non-finite `x` is an error and leaves the state unchanged.
    /// Does not allocate.
    pub fn process(&mut self, x: f64) -> Result<f64> {
        if !x.is_finite() {
            return Err(GrainsError::NonFinite { name: "x", index: self.n_seen, value: x });
        }
        Ok(self.step(x))
    }

    /// One step without the finiteness check (callers have checked).
    #[inline]
    pub(super) fn step(&mut self, x: f64) -> f64 {
        if self.n_seen == 0 && self.initial == InitialState::SteadyState {
            for (zi, unit) in self.state.iter_mut().zip(&self.zi_unit) {
                *zi = [unit[0] * x, unit[1] * x];
            }
        }
        self.n_seen += 1;
        let mut x_cur = x;
        for (s, zi) in self.sos.sections().iter().zip(self.state.iter_mut()) {
            // scipy/signal/_sosfilt.pyx, the same operations in the same order:
            //   y  = b0·x + z0
            //   z0 = b1·x − a1·y + z1
            //   z1 = b2·x − a2·y
            let x_new = s[0] * x_cur + zi[0];
            zi[0] = s[1] * x_cur - s[4] * x_new + zi[1];
            zi[1] = s[2] * x_cur - s[5] * x_new;
            x_cur = x_new;
        }
        x_cur
    }

    /// Filters `xs` into `out` (equal lengths), continuing from the current state; the same
    /// as calling [`process`](Self::process) on each sample. The input is checked first: on
    /// an error nothing is filtered and the state is unchanged. Does not allocate.
    pub fn filter_into(&mut self, xs: &[f64], out: &mut [f64]) -> Result<()> {
        crate::error::check_same_len("xs", xs.len(), "out", out.len())?;
        check_finite("xs", xs)?;
        for (y, &x) in out.iter_mut().zip(xs) {
            *y = self.step(x);
        }
        Ok(())
    }

    /// Filters `xs` in place, continuing from the current state (see
    /// [`filter_into`](Self::filter_into)).
    pub fn filter_in_place(&mut self, xs: &mut [f64]) -> Result<()> {
        check_finite("xs", xs)?;
        for x in xs.iter_mut() {
            *x = self.step(*x);
        }
        Ok(())
    }

    /// Filters `xs` into a new vector, continuing from the current state.
    pub fn filter(&mut self, xs: &[f64]) -> Result<Vec<f64>> {
        let mut out = xs.to_vec();
        self.filter_in_place(&mut out)?;
        Ok(out)
    }

    /// Forgets every sample: the next one starts from the initial state again.
    pub fn reset(&mut self) {
        self.state.iter_mut().for_each(|zi| *zi = [0.0; 2]);
        self.n_seen = 0;
    }
}

/// A Butterworth low-pass and its running state: [`butterworth_low_pass`] run by a
/// [`SosFilter`], keeping the design's parameters.
#[derive(Debug, Clone)]
pub struct ButterworthLowPass {
    order: usize,
    cutoff_hz: f64,
    sample_rate_hz: f64,
    filter: SosFilter,
}

impl ButterworthLowPass {
    /// A filter of `order` (1..=16) with its −3 dB point at `cutoff_hz`
    /// (`0 < cutoff_hz < sample_rate_hz / 2`), starting from zero state.
    pub fn new(order: usize, cutoff_hz: f64, sample_rate_hz: f64) -> Result<Self> {
        let sos = butterworth_low_pass(order, cutoff_hz, sample_rate_hz)?;
        Ok(Self { order, cutoff_hz, sample_rate_hz, filter: SosFilter::new(sos, InitialState::Zero) })
    }

    /// The same filter starting from `initial` (after construction and every reset).
    pub fn with_initial_state(mut self, initial: InitialState) -> Self {
        self.filter.initial = initial;
        self.filter.reset();
        self
    }

    /// The order.
    pub fn order(&self) -> usize {
        self.order
    }

    /// The −3 dB frequency in Hz.
    pub fn cutoff_hz(&self) -> f64 {
        self.cutoff_hz
    }

    /// The sample rate in Hz.
    pub fn sample_rate_hz(&self) -> f64 {
        self.sample_rate_hz
    }

    /// The design, in scipy's layout.
    pub fn sos(&self) -> &Sos {
        self.filter.sos()
    }

    /// The magnitude response at `freq_hz`.
    pub fn gain_at_hz(&self, freq_hz: f64) -> f64 {
        self.filter.sos().gain(2.0 * PI * freq_hz / self.sample_rate_hz)
    }

    /// The running filter.
    pub fn filter_state(&self) -> &SosFilter {
        &self.filter
    }

    /// Filters one sample (see [`SosFilter::process`]).
    pub fn process(&mut self, x: f64) -> Result<f64> {
        self.filter.process(x)
    }

    /// Filters `xs` into `out` (see [`SosFilter::filter_into`]).
    pub fn filter_into(&mut self, xs: &[f64], out: &mut [f64]) -> Result<()> {
        self.filter.filter_into(xs, out)
    }

    /// Filters `xs` in place (see [`SosFilter::filter_in_place`]).
    pub fn filter_in_place(&mut self, xs: &mut [f64]) -> Result<()> {
        self.filter.filter_in_place(xs)
    }

    /// Filters `xs` into a new vector (see [`SosFilter::filter`]).
    pub fn filter(&mut self, xs: &[f64]) -> Result<Vec<f64>> {
        self.filter.filter(xs)
    }

    /// Forgets every sample.
    pub fn reset(&mut self) {
        self.filter.reset();
    }
}
