//! The real-time loop's costs, printed as figures (no assertions):
//!
//! * `refit_fixed_predict1000/{dense,spectral}/M` — a fit at fixed hyperparameters and the
//!   mean + std of the 1000-sample horizon, M = 500, 1000, 2000, 4000;
//! * `tuned_refit_{warm,cold}/spectral/M` — a tuned refit from the previous window's optimum
//!   (the next window, M* = 1000 samples on) and from the initial guess; the dense engine's tuned
//!   refits take seconds to minutes, so they are timed once each (M = 500, 1000) and estimated
//!   from one LML + gradient evaluation beyond (printed before the criterion runs);
//! * `tuned_refit_warm_stride1/spectral/2000` — the stride-1 case: the window one sample on;
//! * `sliding_window_move/2000` — moving the fixed-hyperparameter window by one sample;
//! * `push/sync_between_refits` and `push/sync_that_refits` — the synchronous detector, and
//!   `push/sync_stride1_fixed_hyperparameters` — a refit at every push from the sliding window;
//!
//! The live detector's `push` latency and the one-hour replay are in `benches/live.rs`.
//! `cargo bench -p grains-core --features bench` runs both (about three minutes here); the comparison with
//! scikit-learn on the same data is `benchmarks/gp_vs_sklearn.py`.

use criterion::{criterion_group, criterion_main, BatchSize, BenchmarkId, Criterion};
use grains_core::detector::{DetectorConfig, ProximityDetector};
use grains_core::gp::{log_marginal_likelihood, Engine, FittedGp, GpConfig};
use grains_core::kernel::Hyper;
use grains_core::spectral::SlidingWindow;
use std::f64::consts::PI;
use std::hint::black_box;
use std::time::{Duration, Instant};

const PERIOD: f64 = 438.58; // the paper's spiral at MV = 0.2
const SIZES: [usize; 4] = [500, 1000, 2000, 4000];
const H: usize = 1000;

/// A periodic force-like magnitude with deterministic pseudo-noise.
fn force(i: usize) -> f64 {
    let phase = 2.0 * PI * i as f64 / PERIOD;
    let noise = ((i as f64 * 12.9898).sin() * 43_758.545_3).fract() - 0.5;
    1.2 + 0.25 * phase.sin() + 0.08 * (2.0 * phase + 0.7).cos() + 0.05 * noise
}

fn inputs(m: usize) -> Vec<f64> {
    (1..=m).map(|i| i as f64).collect()
}

fn window(offset: usize, m: usize) -> Vec<f64> {
    (offset..offset + m).map(force).collect()
}

fn start() -> Hyper {
    Hyper::new(1.0, 1.0, PERIOD, 0.1).unwrap()
}

fn config(h: Hyper, engine: Engine) -> GpConfig {
    GpConfig { engine, ..GpConfig::new(h).unwrap() }
}

fn fitted(m: usize) -> FittedGp {
    FittedGp::fit(&config(start(), Engine::Features), &inputs(m), &window(0, m), true, None).unwrap()
}

/// The dense engine's tuned refits, timed once (M = 500, 1000) or estimated beyond from one
/// LML + gradient evaluation times the evaluations its cold start needed at M = 1000.
fn dense_tuned_once() {
    let mut evals = 0;
    for m in SIZES {
        let (t, y) = (inputs(m), window(0, m));
        if m <= 1000 {
            let s = Instant::now();
            let cold = FittedGp::fit(&config(start(), Engine::Dense), &t, &y, true, None).unwrap();
            let cold_s = s.elapsed().as_secs_f64();
            evals = cold.evaluations();
            let y2 = window(H, m);
            let s = Instant::now();
            let warm = FittedGp::fit(&config(start(), Engine::Dense), &t, &y2, true, Some(cold.hyper())).unwrap();
            eprintln!(
                "dense tuned refit M = {m}: cold {cold_s:.2} s ({} evaluations), warm {:.2} s ({} evaluations) [timed once]",
                cold.evaluations(),
                s.elapsed().as_secs_f64(),
                warm.evaluations()
            );
        } else {
            let h = fitted(m).hyper();
            let s = Instant::now();
            log_marginal_likelihood(&t, &y, &h, 1e-10, Engine::Dense, true).unwrap();
            let one = s.elapsed().as_secs_f64();
            eprintln!(
                "dense tuned refit M = {m}: one LML + gradient {one:.2} s; × {evals} evaluations (its cold start's \
                 count at M = 1000) ≈ {:.0} s [estimated, not run]",
                one * evals as f64
            );
        }
    }
}

fn gp_benches(c: &mut Criterion) {
    dense_tuned_once();
    let mut g = c.benchmark_group("refit_fixed_predict1000");
    g.sample_size(10).measurement_time(Duration::from_secs(3)).warm_up_time(Duration::from_millis(500));
    for m in SIZES {
        let (t, y) = (inputs(m), window(0, m));
        let h = fitted(m).hyper();
        let t_star: Vec<f64> = (m + 1..=m + H).map(|i| i as f64).collect();
        for (name, engine) in [("dense", Engine::Dense), ("spectral", Engine::Features)] {
            let cfg = config(h, engine);
            g.bench_with_input(BenchmarkId::new(name, m), &m, |b, _| {
                b.iter(|| {
                    let gp = FittedGp::fit(black_box(&cfg), &t, &y, false, None).unwrap();
                    gp.predict(&t_star).unwrap()
                })
            });
        }
    }
    g.finish();

    let mut g = c.benchmark_group("tuned_refit_warm");
    g.sample_size(20).measurement_time(Duration::from_secs(3)).warm_up_time(Duration::from_millis(500));
    for m in SIZES {
        let t = inputs(m);
        let h = fitted(m).hyper();
        let next = window(H, m);
        let cfg = config(start(), Engine::Features);
        eprintln!("M = {m}: fitted {h:?}");
        g.bench_with_input(BenchmarkId::new("spectral", m), &m, |b, _| {
            b.iter(|| FittedGp::fit(black_box(&cfg), &t, &next, true, Some(h)).unwrap())
        });
    }
    g.finish();

    let mut g = c.benchmark_group("tuned_refit_cold");
    g.sample_size(20).measurement_time(Duration::from_secs(3)).warm_up_time(Duration::from_millis(500));
    for m in SIZES {
        let (t, y) = (inputs(m), window(0, m));
        let cfg = config(start(), Engine::Features);
        g.bench_with_input(BenchmarkId::new("spectral", m), &m, |b, _| {
            b.iter(|| FittedGp::fit(black_box(&cfg), &t, &y, true, None).unwrap())
        });
    }
    g.finish();

    let mut g = c.benchmark_group("tuned_refit_warm_stride1");
    g.sample_size(20).measurement_time(Duration::from_secs(3)).warm_up_time(Duration::from_millis(500));
    let m = 2000;
    let (t, h, next) = (inputs(m), fitted(m).hyper(), window(1, m));
    let cfg = config(start(), Engine::Features);
    g.bench_function(BenchmarkId::new("spectral", m), |b| {
        b.iter(|| FittedGp::fit(black_box(&cfg), &t, &next, true, Some(h)).unwrap())
    });
    g.finish();

    let mut sliding = SlidingWindow::new(h, 1e-10, &window(0, m), m).unwrap();
    let mut i = m;
    c.bench_function("sliding_window_move/2000", |b| {
        b.iter(|| {
            sliding.push(force(i)).unwrap();
            i += 1;
        })
    });
}

fn detector_config(stride: usize) -> DetectorConfig {
    let mut cfg = DetectorConfig::new(3.9, start()).unwrap();
    cfg.stride = stride;
    cfg
}

fn push_benches(c: &mut Criterion) {
    // One push between refits: a detector past its first fit, cloned outside the timing.
    let mut det = ProximityDetector::new(detector_config(H)).unwrap();
    let m = det.config().window;
    for i in 0..m + 10 {
        det.push(i as f64 / 62.5, force(i), 0.0).unwrap();
    }
    let i = m + 10;
    let mut g = c.benchmark_group("push");
    g.bench_function("sync_between_refits", |b| {
        b.iter_batched(
            || det.clone(),
            |mut d| black_box(d.push(i as f64 / 62.5, force(i), 0.0).unwrap()),
            BatchSize::LargeInput,
        )
    });
    // The worst synchronous case: the push that completes a stride and refits (tuned, warm).
    for k in m + 10..m + H - 1 {
        det.push(k as f64 / 62.5, force(k), 0.0).unwrap();
    }
    let k = m + H - 1;
    g.sample_size(20);
    g.bench_function("sync_that_refits", |b| {
        b.iter_batched(
            || det.clone(),
            |mut d| black_box(d.push(k as f64 / 62.5, force(k), 0.0).unwrap()),
            BatchSize::LargeInput,
        )
    });
    // Stride 1 at fixed hyperparameters: every push refits from the sliding window (O(D) update,
    // O(M*·D) mean over the horizon).
    let mut cfg = detector_config(1);
    (cfg.optimize, cfg.gp.hyper) = (false, fitted(m).hyper());
    let mut det = ProximityDetector::new(cfg).unwrap();
    for i in 0..m + 10 {
        det.push(i as f64 / 62.5, force(i), 0.0).unwrap();
    }
    g.bench_function("sync_stride1_fixed_hyperparameters", |b| {
        b.iter_batched(
            || det.clone(),
            |mut d| black_box(d.push(i as f64 / 62.5, force(i), 0.0).unwrap()),
            BatchSize::LargeInput,
        )
    });
    g.finish();
}

criterion_group!(benches, gp_benches, push_benches);
criterion_main!(benches);
