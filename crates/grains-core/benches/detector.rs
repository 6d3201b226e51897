//! Latency of the real-time loop: one `push` between refits and the `push` that refits, one
//! dense refit at M = 2000 with fixed hyperparameters, one Features refit, and tuned refits
//! (warm and cold start).
//!
//! `cargo bench -p grains-core`; the comparison with scikit-learn on the same data is
//! `benchmarks/gp_vs_sklearn.py`.

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use grains_core::detector::{DetectorConfig, ProximityDetector};
use grains_core::gp::{Engine, FittedGp, GpConfig};
use grains_core::kernel::Hyper;
use std::f64::consts::PI;
use std::hint::black_box;
use std::time::Duration;

const PERIOD: f64 = 438.58; // the paper's spiral at MV = 0.2
const M: usize = 2000;

/// A periodic force-like magnitude with deterministic pseudo-noise.
fn force(i: usize) -> f64 {
    let phase = 2.0 * PI * i as f64 / PERIOD;
    let noise = ((i as f64 * 12.9898).sin() * 43_758.545_3).fract() - 0.5;
    1.2 + 0.25 * phase.sin() + 0.08 * (2.0 * phase + 0.7).cos() + 0.05 * noise
}

fn window() -> (Vec<f64>, Vec<f64>) {
    ((1..=M).map(|i| i as f64).collect(), (0..M).map(force).collect())
}

fn fitted_hyper() -> Hyper {
    let (t, y) = window();
    let cfg = GpConfig::new(Hyper::new(1.0, 1.0, PERIOD, 0.1).unwrap()).unwrap();
    FittedGp::fit(&cfg, &t, &y, true, None).unwrap().hyper()
}

fn benches(c: &mut Criterion) {
    let (t, y) = window();
    let h = fitted_hyper();
    eprintln!("fitted hyperparameters: {h:?}");

    let mut g = c.benchmark_group("refit_M2000");
    g.sample_size(10).measurement_time(Duration::from_secs(20));
    let dense = GpConfig { engine: Engine::Dense, ..GpConfig::new(h).unwrap() };
    g.bench_function("dense_fixed_hyperparameters", |b| {
        b.iter(|| FittedGp::fit(black_box(&dense), &t, &y, false, None).unwrap())
    });
    let feat = GpConfig { engine: Engine::Features, ..GpConfig::new(h).unwrap() };
    g.bench_function("features_fixed_hyperparameters", |b| {
        b.iter(|| FittedGp::fit(black_box(&feat), &t, &y, false, None).unwrap())
    });
    // The detector's case: the next window, warm-started from the previous fit.
    let (t2, y2): (Vec<f64>, Vec<f64>) = ((1..=M).map(|i| i as f64).collect(), (1000..1000 + M).map(force).collect());
    g.bench_function("tuned_warm_start", |b| {
        b.iter(|| FittedGp::fit(black_box(&feat), &t2, &y2, true, Some(h)).unwrap())
    });
    let cold = GpConfig::new(Hyper::new(1.0, 1.0, PERIOD, 0.1).unwrap()).unwrap();
    g.bench_function("tuned_cold_start", |b| b.iter(|| FittedGp::fit(black_box(&cold), &t, &y, true, None).unwrap()));
    g.finish();

    // One push between refits: a detector past its first fit, cloned outside the timing.
    let mut cfg = DetectorConfig::new(3.9, Hyper::new(1.0, 1.0, PERIOD, 0.1).unwrap()).unwrap();
    cfg.optimize = true;
    let mut det = ProximityDetector::new(cfg).unwrap();
    for i in 0..M + 10 {
        det.push(i as f64 / 62.5, force(i), 0.0).unwrap();
    }
    let i = M + 10;
    c.bench_function("push_one_sample", |b| {
        b.iter_batched(
            || det.clone(),
            |mut d| black_box(d.push(i as f64 / 62.5, force(i), 0.0).unwrap()),
            BatchSize::LargeInput,
        )
    });
    // The worst case: the push that completes a stride and refits (tuned, warm-started).
    for k in M + 10..M + 999 {
        det.push(k as f64 / 62.5, force(k), 0.0).unwrap();
    }
    let k = M + 999;
    let mut g = c.benchmark_group("push_that_refits");
    g.sample_size(20);
    g.bench_function("tuned_M2000", |b| {
        b.iter_batched(
            || det.clone(),
            |mut d| black_box(d.push(k as f64 / 62.5, force(k), 0.0).unwrap()),
            BatchSize::LargeInput,
        )
    });
    g.finish();
}

criterion_group!(detector_benches, benches);
criterion_main!(detector_benches);
