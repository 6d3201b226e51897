//! A small seeded generator: SplitMix64 and Box–Muller.
//!
//! Hand-written rather than `rand`/`rand_distr` so that a seed names the same bed and the same
//! sensor noise for ever: those crates may change their algorithms between versions, which
//! would silently change every determinism golden of the test bed.

/// SplitMix64 (Steele, Lea & Flood 2014): a 64-bit state, full period, good statistics.
#[derive(Clone, Debug)]
pub struct SplitMix64 {
    state: u64,
    spare_normal: Option<f64>,
}

impl SplitMix64 {
    /// A generator from a seed; distinct `stream`s give independent sequences for one seed.
    pub fn new(seed: u64, stream: u64) -> Self {
        let mut g = SplitMix64 { state: seed ^ stream.wrapping_mul(0xD1B5_4A32_D192_ED03), spare_normal: None };
        g.next_u64();
        g
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }

    /// Standard normal (Box–Muller, both values used).
    pub fn normal(&mut self) -> f64 {
        if let Some(z) = self.spare_normal.take() {
            return z;
        }
        let u1 = 1.0 - self.uniform(); // (0, 1]
        let u2 = self.uniform();
        let r = (-2.0 * u1.ln()).sqrt();
        let (s, c) = (2.0 * std::f64::consts::PI * u2).sin_cos();
        self.spare_normal = Some(r * s);
        r * c
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normal_moments() {
        let mut g = SplitMix64::new(7, 0);
        let n = 200_000;
        let (mut s, mut s2) = (0.0, 0.0);
        for _ in 0..n {
            let z = g.normal();
            s += z;
            s2 += z * z;
        }
        let mean = s / n as f64;
        let var = s2 / n as f64 - mean * mean;
        // 5 standard errors.
        assert!(mean.abs() < 5.0 / (n as f64).sqrt(), "{mean}");
        assert!((var - 1.0).abs() < 5.0 * (2.0 / n as f64).sqrt(), "{var}");
    }

    #[test]
    fn seeds_and_streams_differ() {
        let a = SplitMix64::new(1, 0).next_u64();
        let b = SplitMix64::new(2, 0).next_u64();
        let c = SplitMix64::new(1, 1).next_u64();
        assert!(a != b && a != c && b != c);
        assert_eq!(a, SplitMix64::new(1, 0).next_u64());
    }
}
