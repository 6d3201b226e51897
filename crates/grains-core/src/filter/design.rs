//! Filter design: second-order sections ([`Sos`]) and the Butterworth low-pass
//! ([`butterworth_low_pass`]), section by section as scipy designs it.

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
