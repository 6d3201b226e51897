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

use std::f64::consts::PI;

use crate::error::{check_finite, check_positive, GrainsError, Result};

/// The highest Butterworth order accepted by [`butterworth_low_pass`].
pub const MAX_ORDER: usize = 16;

// ---------------------------------------------------------------------------------------------
// Second-order sections
// ---------------------------------------------------------------------------------------------

/// A digital filter as a cascade of second-order sections, in scipy's layout: each row is
/// `[b0, b1, b2, a0, a1, a2]` with `a0 == 1`, and the transfer function is the product of
/// `(b0 + b1 z⁻¹ + b2 z⁻²) / (1 + a1 z⁻¹ + a2 z⁻²)` over the rows.
#[derive(Debug, Clone, PartialEq)]
pub struct Sos {
    sections: Vec<[f64; 6]>,
}

impl Sos {
    /// Wraps sections given in scipy's layout (for instance the `sos` output of any
    /// `scipy.signal` design). Every coefficient must be finite and every `a0` must be 1, as
    /// `scipy.signal.sosfilt` requires.
    pub fn from_sections(sections: Vec<[f64; 6]>) -> Result<Self> {
        if sections.is_empty() {
            return Err(GrainsError::InvalidArgument { name: "sos", reason: "needs at least one section".into() });
        }
        for (index, row) in sections.iter().enumerate() {
            check_finite("sos", row).map_err(|_| GrainsError::InvalidArgument {
                name: "sos",
                reason: format!("section {index} has a non-finite coefficient: {row:?}"),
            })?;
            if row[3] != 1.0 {
                return Err(GrainsError::InvalidArgument {
                    name: "sos",
                    reason: format!("section {index} has a0 = {}; divide the section by a0 so that a0 = 1", row[3]),
                });
            }
        }
        Ok(Self { sections })
    }

    /// The sections, `[b0, b1, b2, a0, a1, a2]` each.
    pub fn sections(&self) -> &[[f64; 6]] {
        &self.sections
    }

    /// Number of sections.
    pub fn len(&self) -> usize {
        self.sections.len()
    }

    /// Always false: a design has at least one section.
    pub fn is_empty(&self) -> bool {
        self.sections.is_empty()
    }

    /// The complex frequency response `H(e^{iω})` at `omega` radians per sample, as
    /// `(re, im)` (ω = 2π f / fs; ω = 0 is DC, ω = π is Nyquist).
    pub fn frequency_response(&self, omega: f64) -> (f64, f64) {
        // z⁻¹ = e^{-iω}, z⁻² = e^{-2iω}.
        let z1 = C64::new(omega.cos(), -omega.sin());
        let z2 = z1 * z1;
        let mut h = C64::new(1.0, 0.0);
        for s in &self.sections {
            let num = C64::new(s[0], 0.0) + z1 * s[1] + z2 * s[2];
            let den = C64::new(s[3], 0.0) + z1 * s[4] + z2 * s[5];
            h = h * num / den;
        }
        (h.re, h.im)
    }

    /// The magnitude `|H(e^{iω})|` at `omega` radians per sample.
    pub fn gain(&self, omega: f64) -> f64 {
        let (re, im) = self.frequency_response(omega);
        re.hypot(im)
    }

    /// The steady state of each section's two delay registers for a unit constant input, as
    /// `scipy.signal.sosfilt_zi` computes it: section `s` sees the DC gain of sections
    /// `0..s` as its input, and its registers hold what a constant input leaves there.
    pub fn steady_state_unit(&self) -> Vec<[f64; 2]> {
        let mut scale = 1.0;
        self.sections
            .iter()
            .map(|s| {
                let (b0, b1, b2, a1, a2) = (s[0], s[1], s[2], s[4], s[5]);
                // Constant input u = 1 and output g = H_s(1) = Σb / Σa; the DF-II-T updates
                // below (see `SosFilter::process`) at their fixed point give
                // z1 = b2 − a2·g and z0 = b1 − a1·g + z1 (and y = b0 + z0 = g).
                let g = (b0 + b1 + b2) / (1.0 + a1 + a2);
                let z1 = b2 - a2 * g;
                let z0 = b1 - a1 * g + z1;
                let zi = [scale * z0, scale * z1];
                scale *= g;
                zi
            })
            .collect()
    }
}

// ---------------------------------------------------------------------------------------------
// Butterworth design (scipy.signal.butter → iirfilter → buttap, lp2lp_zpk, bilinear_zpk,
// zpk2sos with pairing="nearest")
// ---------------------------------------------------------------------------------------------

/// Designs a digital Butterworth low-pass of `order` (1..=16) with its −3 dB point at
/// `cutoff_hz` for data sampled at `sample_rate_hz`; `0 < cutoff_hz < sample_rate_hz / 2`.
///
/// The result equals `scipy.signal.butter(order, cutoff_hz, btype="low", fs=sample_rate_hz,
/// output="sos")` section by section to round-off (the tests check 1e-12).
pub fn butterworth_low_pass(order: usize, cutoff_hz: f64, sample_rate_hz: f64) -> Result<Sos> {
    if !(1..=MAX_ORDER).contains(&order) {
        return Err(GrainsError::InvalidArgument {
            name: "order",
            reason: format!("must be between 1 and {MAX_ORDER}, got {order}"),
        });
    }
    check_positive("sample_rate_hz", sample_rate_hz)?;
    check_positive("cutoff_hz", cutoff_hz)?;
    let nyquist_hz = sample_rate_hz / 2.0;
    // iirfilter: Wn = 2·fc/fs, which must lie in (0, 1).
    let wn = 2.0 * cutoff_hz / sample_rate_hz;
    if wn >= 1.0 {
        return Err(GrainsError::InvalidArgument {
            name: "cutoff_hz",
            reason: format!(
                "must be below the Nyquist frequency {nyquist_hz} Hz (half of sample_rate_hz = \
                 {sample_rate_hz} Hz), got {cutoff_hz} Hz; lower the cutoff or raise the rate"
            ),
        });
    }

    // buttap: no zeros, poles p_m = −exp(iπm / (2N)) for m = −N+1, −N+3, …, N−1, gain 1.
    let n = order as f64;
    let analog: Vec<C64> = (0..order)
        .map(|j| {
            let m = (2 * j) as f64 - (n - 1.0);
            let theta = PI * m / (2.0 * n);
            C64::new(-theta.cos(), -theta.sin())
        })
        .collect();

    // iirfilter works with fs = 2 after normalising: prewarp the cutoff,
    // warped = 2·fs·tan(π·Wn / fs) = 4·tan(π·Wn / 2).
    let fs = 2.0;
    let warped = 2.0 * fs * (PI * wn / fs).tan();

    // lp2lp_zpk: p ← warped·p, k ← k·warped^(#poles − #zeros).
    let analog: Vec<C64> = analog.iter().map(|&p| p * warped).collect();
    let k_analog = warped.powi(order as i32);

    // bilinear_zpk with fs2 = 2·fs: p_z = (fs2 + p)/(fs2 − p); the N zeros at infinity map to
    // z = −1; k_z = k·Re(Π(fs2 − z) / Π(fs2 − p)) (no finite analog zeros: numerator 1).
    let fs2 = 2.0 * fs;
    let fs2c = C64::new(fs2, 0.0);
    let poles: Vec<C64> = analog.iter().map(|&p| (fs2c + p) / (fs2c - p)).collect();
    let den = analog.iter().fold(C64::new(1.0, 0.0), |acc, &p| acc * (fs2c - p));
    let k = k_analog * (C64::new(1.0, 0.0) / den).re;
    let zeros = vec![C64::new(-1.0, 0.0); order];

    Ok(Sos { sections: zpk2sos_nearest(zeros, poles, k) })
}

/// `scipy.signal.zpk2sos(z, p, k, pairing="nearest")` for a digital filter with as many zeros
/// as poles (true of every design here), ported step by step so the sections and their order
/// match scipy's.
fn zpk2sos_nearest(mut z: Vec<C64>, mut p: Vec<C64>, k: f64) -> Vec<[f64; 6]> {
    debug_assert_eq!(z.len(), p.len());
    let n_sections = p.len().div_ceil(2);
    // An odd count gets a pole and a zero at the origin so every section is second order.
    if p.len() % 2 == 1 {
        p.push(C64::new(0.0, 0.0));
        z.push(C64::new(0.0, 0.0));
    }
    let mut z = cplxreal(&z);
    let mut p = cplxreal(&p);

    // The "worst" pole is the one closest to the unit circle; it goes in the last section.
    let idx_worst = |ps: &[Root]| -> usize { argmin(ps.iter().map(|r| (1.0 - r.value.abs()).abs())) };

    let mut sos = vec![[0.0; 6]; n_sections];
    for si in (0..n_sections).rev() {
        let p1_idx = idx_worst(&p);
        let p1 = p.remove(p1_idx);
        let n_real_p = p.iter().filter(|r| r.is_real).count();
        let n_real_z = z.iter().filter(|r| r.is_real).count();
        if p1.is_real && n_real_p == 0 {
            // Special case (1): the last remaining real pole, paired with the nearest real zero.
            let z1 = z.remove(nearest(&z, p1.value, Which::Real));
            sos[si] = single_zpksos(&[z1.value, C64::ZERO], &[p1.value, C64::ZERO]);
        } else if p.len() + 1 == z.len() && !p1.is_real && n_real_p == 1 && n_real_z == 1 {
            // Special case (2): one real pole and one real zero left besides this complex pole;
            // it must take a complex zero.
            let z1 = z.remove(nearest(&z, p1.value, Which::Complex));
            sos[si] = single_zpksos(&[z1.value, z1.value.conj()], &[p1.value, p1.value.conj()]);
        } else {
            let p2 = if p1.is_real {
                // Pair a real pole with the worst remaining real pole.
                let real_idx: Vec<usize> = (0..p.len()).filter(|&i| p[i].is_real).collect();
                let reals: Vec<Root> = real_idx.iter().map(|&i| p[i]).collect();
                p.remove(real_idx[idx_worst(&reals)]).value
            } else {
                p1.value.conj()
            };
            // Equal counts of poles and zeros: a zero is always left here.
            let z1 = z.remove(nearest(&z, p1.value, Which::Any));
            if !z1.is_real {
                sos[si] = single_zpksos(&[z1.value, z1.value.conj()], &[p1.value, p2]);
            } else {
                let z2 = z.remove(nearest(&z, p1.value, Which::Real));
                sos[si] = single_zpksos(&[z1.value, z2.value], &[p1.value, p2]);
            }
        }
    }
    debug_assert!(p.is_empty() && z.is_empty());
    // The overall gain goes into the first section's numerator.
    for b in &mut sos[0][..3] {
        *b *= k;
    }
    sos
}

/// A root after `_cplxreal`: a real root, or one of a complex-conjugate pair (the one with
/// positive imaginary part).
#[derive(Debug, Clone, Copy)]
struct Root {
    value: C64,
    is_real: bool,
}

/// `scipy.signal._cplxreal`: the complex roots with positive imaginary part (each averaged
/// with its conjugate partner), then the real roots, both sorted by real part.
fn cplxreal(roots: &[C64]) -> Vec<Root> {
    let mut sorted = roots.to_vec();
    // lexsort((|imag|, real)): by real part, then by |imag|.
    sorted.sort_by(|a, b| a.re.total_cmp(&b.re).then(a.im.abs().total_cmp(&b.im.abs())));
    let tol = 100.0 * f64::EPSILON;
    let is_real = |r: &C64| r.im.abs() <= tol * r.abs();
    let reals: Vec<Root> =
        sorted.iter().filter(|r| is_real(r)).map(|r| Root { value: C64::new(r.re, 0.0), is_real: true }).collect();
    let pos: Vec<C64> = sorted.iter().filter(|r| !is_real(r) && r.im > 0.0).copied().collect();
    let neg: Vec<C64> = sorted.iter().filter(|r| !is_real(r) && r.im < 0.0).copied().collect();
    // Every root here comes from a real design, so the halves match one for one after sorting
    // (scipy also sorts runs of equal real part by imaginary part; with at most one pair per
    // real part in a low-pass design that is a no-op).
    debug_assert_eq!(pos.len(), neg.len());
    let mut out: Vec<Root> =
        pos.iter().zip(&neg).map(|(&a, &b)| Root { value: (a + b.conj()) * 0.5, is_real: false }).collect();
    out.extend(reals);
    out
}

#[derive(Clone, Copy)]
enum Which {
    Any,
    Real,
    Complex,
}

/// `scipy.signal._nearest_real_complex_idx`: the index in `fro` of the root nearest to `to`,
/// restricted to real or complex roots if asked.
fn nearest(fro: &[Root], to: C64, which: Which) -> usize {
    let keep = |r: &Root| match which {
        Which::Any => true,
        Which::Real => r.is_real,
        Which::Complex => !r.is_real,
    };
    let candidates: Vec<usize> = (0..fro.len()).filter(|&i| keep(&fro[i])).collect();
    let best = argmin(candidates.iter().map(|&i| (fro[i].value - to).abs()));
    candidates[best]
}

/// Index of the smallest value, the first on ties (numpy's `argmin`).
fn argmin(values: impl Iterator<Item = f64>) -> usize {
    let mut best = (0, f64::INFINITY);
    for (i, v) in values.enumerate() {
        if v < best.1 {
            best = (i, v);
        }
    }
    best.0
}

/// `scipy.signal._single_zpksos` for two zeros and two poles with unit gain:
/// `[poly(z), poly(p)]`, real parts (the roots are real or conjugate pairs).
fn single_zpksos(z: &[C64; 2], p: &[C64; 2]) -> [f64; 6] {
    // np.poly([r1, r2]) = [1, −r1 − r2, r1·r2].
    let poly = |r: &[C64; 2]| [1.0, (-r[0] - r[1]).re, (r[0] * r[1]).re];
    let b = poly(z);
    let a = poly(p);
    [b[0], b[1], b[2], a[0], a[1], a[2]]
}

/// The few complex operations the design needs (the core has no complex-number dependency).
#[derive(Debug, Clone, Copy, PartialEq)]
struct C64 {
    re: f64,
    im: f64,
}

impl C64 {
    const ZERO: Self = Self { re: 0.0, im: 0.0 };

    fn new(re: f64, im: f64) -> Self {
        Self { re, im }
    }
    fn conj(self) -> Self {
        Self::new(self.re, -self.im)
    }
    fn abs(self) -> f64 {
        self.re.hypot(self.im)
    }
}

impl std::ops::Add for C64 {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Self::new(self.re + o.re, self.im + o.im)
    }
}
impl std::ops::Sub for C64 {
    type Output = Self;
    fn sub(self, o: Self) -> Self {
        Self::new(self.re - o.re, self.im - o.im)
    }
}
impl std::ops::Neg for C64 {
    type Output = Self;
    fn neg(self) -> Self {
        Self::new(-self.re, -self.im)
    }
}
impl std::ops::Mul for C64 {
    type Output = Self;
    fn mul(self, o: Self) -> Self {
        Self::new(self.re * o.re - self.im * o.im, self.re * o.im + self.im * o.re)
    }
}
impl std::ops::Mul<f64> for C64 {
    type Output = Self;
    fn mul(self, s: f64) -> Self {
        Self::new(self.re * s, self.im * s)
    }
}
impl std::ops::Div for C64 {
    type Output = Self;
    fn div(self, o: Self) -> Self {
        // Smith's algorithm, robust against overflow of |o|².
        if o.re.abs() >= o.im.abs() {
            let r = o.im / o.re;
            let d = o.re + o.im * r;
            Self::new((self.re + self.im * r) / d, (self.im - self.re * r) / d)
        } else {
            let r = o.re / o.im;
            let d = o.re * r + o.im;
            Self::new((self.re * r + self.im) / d, (self.im * r - self.re) / d)
        }
    }
}

// ---------------------------------------------------------------------------------------------
// The running filter
// ---------------------------------------------------------------------------------------------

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
    fn step(&mut self, x: f64) -> f64 {
        if self.n_seen == 0 && self.initial == InitialState::SteadyState {
            for (zi, unit) in self.state.iter_mut().zip(&self.zi_unit) {
                *zi = [unit[0] * x, unit[1] * x];
            }
        }
        self.n_seen += 1;
        let mut x_cur = x;
        for (s, zi) in self.sos.sections.iter().zip(self.state.iter_mut()) {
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

// ---------------------------------------------------------------------------------------------
// Zeroing
// ---------------------------------------------------------------------------------------------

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

// ---------------------------------------------------------------------------------------------
// Composition
// ---------------------------------------------------------------------------------------------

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

// ---------------------------------------------------------------------------------------------
// Tests
// ---------------------------------------------------------------------------------------------

#[cfg(test)]
mod tests {
    use super::*;

    // Reference designs, generated once with scipy 1.17.1 / numpy 2.4.6:
    //   from scipy.signal import butter
    //   for (n, fc, fs) in cases:
    //       print(butter(n, fc, btype="low", fs=fs, output="sos").tolist())
    // (values printed with repr, i.e. to the last bit).
    #[rustfmt::skip]
    const SCIPY_SOS: &[(usize, f64, f64, &[[f64; 6]])] = &[
        (1, 5.0, 62.5, &[
            [0.20430082430026447, 0.20430082430026447, 0.0, 1.0, -0.5913983513994712, 0.0],
        ]),
        (1, 20.0, 62.5, &[
            [0.6117632414485745, 0.6117632414485745, 0.0, 1.0, 0.22352648289714913, 0.0],
        ]),
        (1, 0.5, 1000.0, &[
            [0.0015683340832809845, 0.0015683340832809845, 0.0, 1.0, -0.996863331833438, 0.0],
        ]),
        (4, 5.0, 62.5, &[
            [0.002234891698082326, 0.004469783396164652, 0.002234891698082326, 1.0, -1.2128120926202186, 0.3840041622865537],
            [1.0, 2.0, 1.0, 1.0, -1.479798894397217, 0.6886769530538618],
        ]),
        (4, 25.0, 62.5, &[
            [0.43284664499029185, 0.8656932899805837, 0.43284664499029185, 1.0, 1.0485995763626113, 0.2961403575616694],
            [1.0, 2.0, 1.0, 1.0, 1.320913430819426, 0.6327387928852763],
        ]),
        (4, 0.5, 1000.0, &[
            [6.063149717621949e-12, 1.2126299435243898e-11, 6.063149717621949e-12, 1.0, -1.9942020618642575, 0.9942119028974503],
            [1.0, 2.0, 1.0, 1.0, -1.997588562550215, 0.9975984202951876],
        ]),
        (5, 10.0, 62.5, &[
            [0.009003633431614057, 0.018007266863228115, 0.009003633431614057, 1.0, -0.2905268567319164, 0.0],
            [1.0, 2.0, 1.0, 1.0, -0.636723367705371, 0.18830072268097264],
            [1.0, 1.0, 0.0, 1.0, -0.8499037710739065, 0.5861539195836989],
        ]),
        (16, 3.0, 62.5, &[
            [1.7206163466070672e-14, 3.4412326932141345e-14, 1.7206163466070672e-14, 1.0, -1.4739985444011263, 0.5436729246159482],
            [1.0, 2.0, 1.0, 1.0, -1.4870371790327066, 0.5573278819638932],
            [1.0, 2.0, 1.0, 1.0, -1.5132952405984987, 0.584827134826779],
            [1.0, 2.0, 1.0, 1.0, -1.5531098366297802, 0.626523725458747],
            [1.0, 2.0, 1.0, 1.0, -1.6069193111523183, 0.682876717952374],
            [1.0, 2.0, 1.0, 1.0, -1.6751650538860456, 0.754348366061201],
            [1.0, 2.0, 1.0, 1.0, -1.7581313650070012, 0.841236408535298],
            [1.0, 2.0, 1.0, 1.0, -1.8557000731039281, 0.9434170881235375],
        ]),
    ];

    // scipy.signal.sosfilt_zi(butter(n, fc, fs=fs, output="sos")).tolist(), same session.
    #[rustfmt::skip]
    const SCIPY_ZI: &[(usize, f64, f64, &[[f64; 2]])] = &[
        (4, 5.0, 62.5, &[
            [0.04998462296607895, -0.01781761928553933],
            [0.9477804853358396, -0.6364574383897011],
        ]),
        (5, 10.0, 62.5, &[
            [0.0417587302578141, 0.009003633431614057],
            [0.31736271056546805, -0.018555853829755525],
            [0.6318749257451038, -0.586153919583699],
        ]),
    ];

    /// Relative closeness with a floor for coefficients that are (near) zero.
    fn close(a: f64, b: f64, rtol: f64) -> bool {
        (a - b).abs() <= rtol * a.abs().max(b.abs()).max(1.0)
    }

    #[test]
    fn designs_match_scipy() {
        for &(order, fc, fs, want) in SCIPY_SOS {
            let got = butterworth_low_pass(order, fc, fs).unwrap();
            assert_eq!(got.len(), want.len(), "sections of order {order}");
            for (si, (g, w)) in got.sections().iter().zip(want).enumerate() {
                for c in 0..6 {
                    // The gain section's b is tiny for low cutoffs: compare it relatively.
                    let ok = if si == 0 && c < 3 {
                        (g[c] - w[c]).abs() <= 1e-12 * w[c].abs()
                    } else {
                        close(g[c], w[c], 1e-12)
                    };
                    assert!(ok, "order {order}, fc {fc}, fs {fs}: section {si}[{c}] = {} vs scipy {}", g[c], w[c]);
                }
            }
        }
    }

    #[test]
    fn steady_state_matches_sosfilt_zi() {
        for &(order, fc, fs, want) in SCIPY_ZI {
            let zi = butterworth_low_pass(order, fc, fs).unwrap().steady_state_unit();
            for (g, w) in zi.iter().zip(want) {
                for c in 0..2 {
                    assert!(close(g[c], w[c], 1e-12), "order {order}: {g:?} vs {w:?}");
                }
            }
        }
    }

    #[test]
    fn dc_gain_one_and_cutoff_gain_half_power() {
        for order in 1..=MAX_ORDER {
            for &(fc, fs) in &[(5.0, 62.5), (0.5, 62.5), (15.0, 62.5), (30.0, 62.5), (100.0, 1000.0)] {
                let f = ButterworthLowPass::new(order, fc, fs).unwrap();
                let dc = f.gain_at_hz(0.0);
                assert!((dc - 1.0).abs() < 1e-9, "order {order}, fc {fc}: DC gain {dc}");
                let at_fc = f.gain_at_hz(fc);
                assert!(
                    (at_fc - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-9,
                    "order {order}, fc {fc}: gain at cutoff {at_fc}"
                );
                // Monotone fall-off: below the cutoff above 1/√2, above it below.
                assert!(f.gain_at_hz(fc * 0.5) > at_fc && f.gain_at_hz((fc * 1.5).min(fs / 2.0)) < at_fc);
            }
        }
    }

    #[test]
    fn every_order_is_stable_and_sections_are_scipy_shaped() {
        for order in 1..=MAX_ORDER {
            let sos = butterworth_low_pass(order, 7.0, 62.5).unwrap();
            assert_eq!(sos.len(), order.div_ceil(2));
            for s in sos.sections() {
                assert_eq!(s[3], 1.0);
                // Poles inside the unit circle: |a2| < 1 and |a1| < 1 + a2 (stability triangle).
                assert!(s[5].abs() < 1.0 && s[4].abs() < 1.0 + s[5], "order {order}: {s:?}");
            }
        }
    }

    /// The difference equation of the whole cascade, written out directly for comparison.
    fn reference_filter(sos: &Sos, xs: &[f64]) -> Vec<f64> {
        let mut signal = xs.to_vec();
        for s in sos.sections() {
            let mut out = vec![0.0; signal.len()];
            for n in 0..signal.len() {
                let x = |k: usize| if n >= k { signal[n - k] } else { 0.0 };
                let y = |k: usize| if n >= k { out[n - k] } else { 0.0 };
                out[n] = s[0] * x(0) + s[1] * x(1) + s[2] * x(2) - s[4] * y(1) - s[5] * y(2);
            }
            signal = out;
        }
        signal
    }

    /// A small deterministic generator (splitmix64) for test signals.
    fn signal(seed: u64, n: usize) -> Vec<f64> {
        let mut state = seed;
        (0..n)
            .map(|i| {
                state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
                let mut z = state;
                z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
                z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
                z ^= z >> 31;
                let u = (z >> 11) as f64 / (1u64 << 53) as f64;
                5.0 + (0.3 * i as f64).sin() + (u - 0.5)
            })
            .collect()
    }

    #[test]
    fn per_sample_equals_batch_equals_difference_equation() {
        let xs = signal(7, 500);
        for &(order, fc) in &[(1, 5.0), (4, 5.0), (5, 12.0)] {
            let mut f = ButterworthLowPass::new(order, fc, 62.5).unwrap();
            let per_sample: Vec<f64> = xs.iter().map(|&x| f.process(x).unwrap()).collect();
            f.reset();
            let batch = f.filter(&xs).unwrap();
            assert_eq!(per_sample, batch);
            // Batch in two pieces continues the state.
            f.reset();
            let mut pieces = f.filter(&xs[..123]).unwrap();
            pieces.extend(f.filter(&xs[123..]).unwrap());
            assert_eq!(per_sample, pieces);
            let want = reference_filter(f.sos(), &xs);
            let tol = 1e-10 * 6.0 * xs.len() as f64;
            for (g, w) in per_sample.iter().zip(&want) {
                assert!((g - w).abs() < tol, "order {order}: {g} vs {w}");
            }
        }
    }

    #[test]
    fn steady_state_start_does_not_ring_on_a_constant() {
        let mut f = ButterworthLowPass::new(4, 5.0, 62.5).unwrap().with_initial_state(InitialState::SteadyState);
        for _ in 0..200 {
            let y = f.process(12.5).unwrap();
            assert!((y - 12.5).abs() < 1e-10 * 12.5, "{y}");
        }
        // After a reset the steady state is taken from the new first sample.
        f.reset();
        assert!((f.process(-3.0).unwrap() + 3.0).abs() < 1e-12);
        // With zero state the same input starts from zero.
        let mut g = ButterworthLowPass::new(4, 5.0, 62.5).unwrap();
        assert!(g.process(12.5).unwrap() < 0.1);
    }

    #[test]
    fn step_response_settles_to_one() {
        let mut f = ButterworthLowPass::new(6, 3.0, 62.5).unwrap();
        let ys = f.filter(&vec![1.0; 2000]).unwrap();
        assert!((ys[1999] - 1.0).abs() < 1e-9);
    }

    #[test]
    fn non_finite_input_is_an_error_and_keeps_the_state() {
        let xs = signal(3, 50);
        let mut f = ButterworthLowPass::new(4, 5.0, 62.5).unwrap();
        let mut g = f.clone();
        f.filter(&xs[..10]).unwrap();
        g.filter(&xs[..10]).unwrap();
        assert!(matches!(f.process(f64::NAN), Err(GrainsError::NonFinite { index: 10, .. })));
        let mut bad = xs[10..].to_vec();
        bad[5] = f64::INFINITY;
        assert!(matches!(f.filter(&bad), Err(GrainsError::NonFinite { name: "xs", index: 5, .. })));
        assert_eq!(f.filter(&xs[10..]).unwrap(), g.filter(&xs[10..]).unwrap());
    }

    #[test]
    fn bad_designs_are_errors() {
        let bad = [
            (0, 5.0, 62.5, "order"),
            (17, 5.0, 62.5, "order"),
            (4, 0.0, 62.5, "cutoff_hz"),
            (4, -1.0, 62.5, "cutoff_hz"),
            (4, 31.25, 62.5, "cutoff_hz"),
            (4, 40.0, 62.5, "cutoff_hz"),
            (4, f64::NAN, 62.5, "cutoff_hz"),
            (4, 5.0, 0.0, "sample_rate_hz"),
            (4, 5.0, f64::INFINITY, "sample_rate_hz"),
        ];
        for (order, fc, fs, name) in bad {
            match butterworth_low_pass(order, fc, fs) {
                Err(GrainsError::InvalidArgument { name: got, .. }) => assert_eq!(got, name),
                other => {
                    panic!("({order}, {fc}, {fs}): expected an error on `{name}`, got {other:?}")
                }
            }
        }
        assert!(Sos::from_sections(vec![]).is_err());
        assert!(Sos::from_sections(vec![[1.0, 0.0, 0.0, 2.0, 0.0, 0.0]]).is_err());
        assert!(Sos::from_sections(vec![[1.0, f64::NAN, 0.0, 1.0, 0.0, 0.0]]).is_err());
        assert!(Sos::from_sections(vec![[1.0, 0.0, 0.0, 1.0, 0.5, 0.0]]).is_ok());
    }

    #[test]
    fn zeroing_averages_the_still_period_per_channel() {
        let mut z = Zeroing::<2>::new(3).unwrap();
        assert_eq!(z.remaining_still(), 3);
        assert_eq!(z.push([1.0, 10.0]).unwrap(), None);
        assert_eq!(z.push([2.0, 20.0]).unwrap(), None);
        assert!(!z.is_ready());
        assert_eq!(z.push([3.0, 30.0]).unwrap(), None);
        assert_eq!(z.offset(), Some([2.0, 20.0]));
        assert_eq!(z.push([5.0, 25.0]).unwrap(), Some([3.0, 5.0]));
        assert!(z.push([f64::NAN, 0.0]).is_err());
        assert_eq!(z.push([2.0, 20.0]).unwrap(), Some([0.0, 0.0]));
        z.reset();
        assert_eq!(z.offset(), None);
        assert_eq!(z.push([7.0, 7.0]).unwrap(), None);
        assert!(matches!(Zeroing::<2>::new(0), Err(GrainsError::InvalidArgument { name: "n_still", .. })));
        // A NaN during the still period does not poison the offset.
        let mut z = Zeroing::<1>::new(2).unwrap();
        z.push([1.0]).unwrap();
        assert!(z.push([f64::NAN]).is_err());
        z.push([3.0]).unwrap();
        assert_eq!(z.offset(), Some([2.0]));
    }

    #[test]
    fn force_pipeline_is_zeroing_then_per_channel_low_pass() {
        let fx = signal(11, 300);
        let fy: Vec<f64> = signal(12, 300).iter().map(|v| -2.0 * v).collect();
        let n_still = 40;
        let mut pipe = ForcePipeline::force(n_still, 4, 5.0, 62.5).unwrap();
        let mut out = Vec::new();
        for (i, (&x, &y)) in fx.iter().zip(&fy).enumerate() {
            let o = pipe.push_xy(x, y).unwrap();
            assert_eq!(o.is_none(), i < n_still);
            out.extend(o);
        }
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        let (ox, oy) = (mean(&fx[..n_still]), mean(&fy[..n_still]));
        let mut lx = ButterworthLowPass::new(4, 5.0, 62.5).unwrap();
        let mut ly = lx.clone();
        let want_x = lx.filter(&fx[n_still..].iter().map(|v| v - ox).collect::<Vec<_>>()).unwrap();
        let want_y = ly.filter(&fy[n_still..].iter().map(|v| v - oy).collect::<Vec<_>>()).unwrap();
        assert_eq!(out.len(), want_x.len());
        for (k, &(x, y)) in out.iter().enumerate() {
            assert!((x - want_x[k]).abs() < 1e-12 && (y - want_y[k]).abs() < 1e-12);
        }
        // reset() starts a new still period on both stages.
        Stage::reset(&mut pipe);
        assert_eq!(pipe.push_xy(1.0, 1.0).unwrap(), None);
        assert_eq!(pipe.second.channels()[0].samples_seen(), 0);
    }
}
