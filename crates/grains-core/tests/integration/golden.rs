//! Golden outputs: what the detectors, the GP engines, the sliding window, the spiral and the
//! filters return for fixed inputs, as hashes of the bit patterns of every value. A refactoring
//! that is meant to change no result must leave every hash as it is.
//!
//! The hashes were recorded on x86-64 with AVX-512; faer picks its SIMD kernels at run time, so
//! on another instruction set the last bits of the linear algebra may differ. There only the
//! stop indices and refit counts are compared. `GOLDEN_PRINT=1` prints the values instead.

use grains_core::detector::{AlarmReason, Detector, DetectorConfig, ProximityDetector};
use grains_core::filter::{butterworth_low_pass, ButterworthLowPass, ForcePipeline, InitialState, SosFilter};
use grains_core::gp::{Engine, FittedGp, GpConfig};
use grains_core::kernel::Hyper;
use grains_core::spectral::SlidingWindow;
use grains_core::spiral::SpiralTrajectory;
use std::f64::consts::PI;

/// FNV-1a over the bit patterns.
#[derive(Clone, Copy)]
struct Hash(u64);

impl Hash {
    fn new() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }
    fn u64(&mut self, v: u64) {
        for b in v.to_le_bytes() {
            self.0 ^= u64::from(b);
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    fn f(&mut self, v: f64) {
        self.u64(v.to_bits());
    }
    fn all(&mut self, vs: &[f64]) {
        vs.iter().for_each(|v| self.f(*v));
    }
}

/// SplitMix64 normals.
struct Rng(u64);
impl Rng {
    fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn normal(&mut self) -> f64 {
        let (u, v) = (self.uniform().max(1e-300), self.uniform());
        (-2.0 * u.ln()).sqrt() * (2.0 * PI * v).cos()
    }
}

fn stream(n: usize, p: f64, ramp_at: usize, slope: f64, seed: u64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let mut rng = Rng(seed);
    let t: Vec<f64> = (0..n).map(|i| i as f64 / 62.5).collect();
    let (mut fx, mut fy) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for i in 0..n {
        let phase = 2.0 * PI * i as f64 / p;
        let mag = 2.0
            + 0.5 * phase.sin()
            + 0.2 * (2.0 * phase).cos()
            + 0.05 * rng.normal()
            + if i >= ramp_at { slope * (i - ramp_at) as f64 } else { 0.0 };
        fx.push(mag * phase.cos());
        fy.push(mag * phase.sin());
    }
    (t, fx, fy)
}

/// Whether this machine has the instruction set the hashes were recorded with.
fn same_machine_class() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx512f") && std::arch::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

fn printing() -> bool {
    std::env::var_os("GOLDEN_PRINT").is_some()
}

/// Compares `got` with `want` (hash, exact parts); prints instead under GOLDEN_PRINT.
fn check(name: &str, hash: Hash, exact: &str, want_hash: u64, want_exact: &str) {
    if printing() {
        println!("GOLDEN {name}: 0x{:016x} {exact}", hash.0);
        return;
    }
    assert_eq!(exact, want_exact, "{name}");
    if same_machine_class() {
        assert_eq!(hash.0, want_hash, "{name}: 0x{:016x}", hash.0);
    }
}

fn stop_text(stop: Option<(usize, AlarmReason)>) -> String {
    match stop {
        Some((i, r)) => format!("{i}:{}", r.as_str()),
        None => "none".into(),
    }
}

fn detector_case(optimize: bool, engine: Engine, stride: usize, seed: u64, preprocess: bool) -> (Hash, String) {
    let mut c = DetectorConfig::new(4.0, Hyper::new(0.3, 1.0, 80.0, 0.01).unwrap()).unwrap();
    (c.window, c.horizon, c.stride, c.optimize) = (400, 200, stride, optimize);
    // No wall-time budget: an output that depends on the clock is no golden (a tuned dense
    // refit once went over the default 10 s on a 2-core machine, and that case stopped with a
    // model fault at sample 1000). The budget has its own tests in detector.rs.
    c.refit_budget_s = None;
    c.gp.engine = engine;
    let n = if stride == 1 { 700 } else { 1400 };
    let (t, fx, fy) = stream(n, 80.0, n - 350, 0.01, seed);
    let mut d = ProximityDetector::new(c).unwrap();
    if preprocess {
        d = d.with_preprocess(ForcePipeline::force(30, 2, 20.0, 62.5).unwrap());
    }
    let r = d.run(&t, &fx, &fy).unwrap();
    let mut h = Hash::new();
    h.all(&r.force_n);
    h.all(&r.z);
    h.all(&r.mean);
    h.all(&r.std);
    let fit = d.last_fit().unwrap();
    h.all(&fit.hyper.to_array());
    h.f(fit.log_marginal_likelihood);
    h.u64(fit.evaluations as u64);
    (h, format!("stop {} refits {} at {}", stop_text(r.stop), d.refits(), fit.at_sample))
}

#[test]
fn detector_outputs_are_unchanged() {
    #[rustfmt::skip]
    let cases: [(bool, Engine, usize, u64, bool, u64, &str); 9] = [
        (true, Engine::Auto, 200, 5, false, 0x0267a393efcf3410, "stop 1069:z_score refits 6 at 1400"),
        (false, Engine::Auto, 200, 5, false, 0x23f8470dba57f7de, "stop 1082:z_score refits 6 at 1400"),
        (true, Engine::Auto, 100, 11, false, 0x2bf4f42af48884f5, "stop 1066:z_score refits 11 at 1400"),
        (false, Engine::Auto, 7, 21, false, 0x89a9acaee88cf908, "stop 1097:z_score refits 143 at 1394"),
        (false, Engine::Dense, 200, 21, false, 0xd09ece97cf796e91, "stop 1087:z_score refits 6 at 1400"),
        (true, Engine::Dense, 200, 3, false, 0x83415e43c3c514e7, "stop 1070:z_score refits 6 at 1400"),
        (true, Engine::Auto, 1, 3, false, 0xa970f4d8c4141f50, "stop 400:z_score refits 301 at 700"),
        (false, Engine::Auto, 1, 8, false, 0xfeca9ea8ae1e6be5, "stop 400:z_score refits 301 at 700"),
        (false, Engine::Auto, 50, 9, true, 0x466b6b42268711d5, "stop 1088:z_score refits 20 at 1350"),
    ];
    for (optimize, engine, stride, seed, pre, want_hash, want_exact) in cases {
        let name = format!("detector optimize {optimize} {engine:?} stride {stride} seed {seed} pre {pre}");
        let (h, exact) = detector_case(optimize, engine, stride, seed, pre);
        check(&name, h, &exact, want_hash, want_exact);
    }
}

#[test]
fn gp_engines_are_unchanged() {
    let mut rng = Rng(77);
    let t: Vec<f64> = (1..=300).map(|i| i as f64).collect();
    let y: Vec<f64> = t.iter().map(|v| 3.0 + (2.0 * PI * v / 37.3).sin() + 0.1 * rng.normal()).collect();
    let irregular: Vec<f64> = t.iter().map(|v| v + 0.3 * rng.uniform()).collect();
    let t_star: Vec<f64> = (0..1100).map(|i| 301.0 + i as f64 * 0.7).collect();
    #[rustfmt::skip]
    let cases: [(&str, Engine, bool, bool, bool, u64, &str); 6] = [
        ("dense fixed", Engine::Dense, false, false, false, 0x22179786d2a51410, "evaluations 0 features false"),
        ("features fixed", Engine::Features, false, false, false, 0x87d9ecbcaa10b425, "evaluations 0 features true"),
        ("features tuned normalised", Engine::Features, true, true, false, 0x1343b21d64c069fd, "evaluations 39 features true"),
        ("dense tuned", Engine::Dense, true, false, false, 0x8ef39a64edb2619c, "evaluations 102 features false"),
        ("features irregular tuned", Engine::Features, true, false, true, 0xda09c673b9025ddb, "evaluations 45 features true"),
        ("auto fixed normalised", Engine::Auto, false, true, false, 0x86b8742ab8029434, "evaluations 0 features true"),
    ];
    for (name, engine, optimize, normalize_y, irr, want, want_exact) in cases {
        let h = Hyper::new(1.7, 0.8, 37.0, 0.02).unwrap();
        let cfg = GpConfig { engine, normalize_y, ..GpConfig::new(h).unwrap() };
        let inputs = if irr { &irregular } else { &t };
        let gp = FittedGp::fit(&cfg, inputs, &y, optimize, None).unwrap();
        let (m, s) = gp.predict(&t_star).unwrap();
        let mut hash = Hash::new();
        hash.all(&m);
        hash.all(&s);
        hash.all(&gp.hyper().to_array());
        hash.f(gp.log_marginal_likelihood());
        hash.f(gp.jitter());
        let (lml, grad) = gp.log_marginal_likelihood_at(&h, engine, true).unwrap();
        hash.f(lml);
        hash.all(&grad.unwrap());
        let exact = format!("evaluations {} features {}", gp.evaluations(), gp.uses_features());
        check(&format!("gp {name}"), hash, &exact, want, want_exact);
    }
}

#[test]
fn sliding_window_is_unchanged() {
    let (t, fx, fy) = stream(1500, 61.0, usize::MAX, 0.0, 4);
    let f: Vec<f64> = (0..t.len()).map(|i| fx[i].hypot(fy[i])).collect();
    let h = Hyper::new(1.3, 0.9, 61.0, 0.01).unwrap();
    let mut w = SlidingWindow::new(h, 1e-10, &f[..300], 300).unwrap();
    let t_star: Vec<f64> = (301..500).map(|i| i as f64).collect();
    let (mut mean, mut std) = (vec![0.0; t_star.len()], vec![0.0; t_star.len()]);
    let mut hash = Hash::new();
    w.predict_std_into(&t_star, &mut std).unwrap();
    hash.all(&std);
    for (k, y) in f[300..].iter().enumerate() {
        w.push(*y).unwrap();
        if k % 97 == 0 {
            hash.f(w.log_marginal_likelihood());
            w.predict_mean_into(&t_star, &mut mean).unwrap();
            hash.all(&mean);
        }
    }
    check("sliding window", hash, "", 0x3b5b6abcc1b9b27b, "");
}

#[test]
fn spiral_is_unchanged() {
    let s = SpiralTrajectory::new(0.02, 0.01, 0.3, 0.08968, 62.5).unwrap();
    let mut hash = Hash::new();
    for p in s.waypoints([0.31, -0.07], [0.12, 0.05], 36).unwrap() {
        hash.all(&p);
    }
    for p in s.sample_positions([0.1, 0.1], [0.16, 0.12]).unwrap() {
        hash.all(&p);
    }
    hash.f(s.loop_length_m());
    hash.f(s.discrete_loop_length_m(100).unwrap());
    hash.f(s.period_samples());
    check("spiral", hash, "", 0x0bf7d067f3da6076, "");
}

#[test]
fn filters_are_unchanged() {
    let mut rng = Rng(5);
    let xs: Vec<f64> = (0..2000).map(|i| (i as f64 * 0.05).sin() + 0.3 * rng.normal()).collect();
    let mut hash = Hash::new();
    for order in 1..=8 {
        let sos = butterworth_low_pass(order, 7.5, 62.5).unwrap();
        for s in sos.sections() {
            hash.all(s);
        }
        hash.f(sos.gain(0.7));
        for initial in [InitialState::Zero, InitialState::SteadyState] {
            let mut filt = SosFilter::new(sos.clone(), initial);
            hash.all(&filt.filter(&xs).unwrap());
        }
    }
    let mut lp = ButterworthLowPass::new(4, 20.0, 62.5).unwrap();
    hash.all(&lp.filter(&xs).unwrap());
    let mut pipe = ForcePipeline::force(40, 2, 20.0, 62.5).unwrap();
    for (i, x) in xs.iter().enumerate() {
        if let Some((a, b)) = pipe.push_xy(*x + 1.0, 0.5 * *x - 2.0 + 0.001 * i as f64).unwrap() {
            hash.f(a);
            hash.f(b);
        }
    }
    check("filters", hash, "", 0x76026ba460d57f9f, "");
}
