//! Figures of the real-time loop that criterion cannot take (printed, no assertions):
//!
//! * the live detector's `push` latency over a long stream with refits: p50, p99, p99.9, max;
//! * one hour of stream (225 000 samples) through `ProximityDetector::run` at the paper's
//!   settings (window 2000, horizon = stride 1000, tuned refits).
//!
//! `cargo bench -p grains-core --features bench --bench live` (about a minute).

use grains_core::detector::{Detector, DetectorConfig, ProximityDetector};
use grains_core::kernel::Hyper;
use grains_core::live::LiveDetector;
use std::f64::consts::PI;
use std::time::{Duration, Instant};

const PERIOD: f64 = 438.58; // the paper's spiral at MV = 0.2
const H: usize = 1000;

/// A periodic force-like magnitude with deterministic pseudo-noise (as benches/detector.rs).
fn force(i: usize) -> f64 {
    let phase = 2.0 * PI * i as f64 / PERIOD;
    let noise = ((i as f64 * 12.9898).sin() * 43_758.545_3).fract() - 0.5;
    1.2 + 0.25 * phase.sin() + 0.08 * (2.0 * phase + 0.7).cos() + 0.05 * noise
}

fn detector_config(stride: usize) -> DetectorConfig {
    let mut cfg = DetectorConfig::new(3.9, Hyper::new(1.0, 1.0, PERIOD, 0.1).unwrap()).unwrap();
    cfg.stride = stride;
    cfg
}

/// The live detector's push latency over a long stream with refits: the first window as fast
/// as possible, then one sample every `period`.
fn live_latency(stride: usize, samples: usize, period: Duration) {
    let mut live = LiveDetector::new(detector_config(stride)).unwrap();
    let m = live.config().window;
    let mut lat = Vec::with_capacity(samples);
    let mut faults = 0;
    let mut t0 = Instant::now();
    for i in 0..samples {
        if i == m {
            t0 = Instant::now();
        }
        // Like a robot loop waiting for its sensor: sleep until shortly before the sample is due.
        let due = t0 + period * i.saturating_sub(m) as u32;
        if i >= m {
            if let Some(wait) = due.checked_duration_since(Instant::now() + Duration::from_micros(300)) {
                std::thread::sleep(wait);
            }
            while Instant::now() < due {
                std::hint::spin_loop();
            }
        }
        let s = Instant::now();
        let d = live.push(i as f64 / 62.5, force(i), 0.0).unwrap();
        lat.push(s.elapsed().as_nanos() as f64);
        faults += usize::from(d.alarm.is_some());
    }
    lat.sort_by(f64::total_cmp);
    let q = |p: f64| lat[((lat.len() as f64 * p) as usize).min(lat.len() - 1)] / 1000.0;
    eprintln!(
        "live push latency, stride {stride}, {samples} samples {} µs apart, {} models received: p50 {:.3} µs, \
         p99 {:.3} µs, p99.9 {:.3} µs, max {:.1} µs; samples after a fail-safe stop: {faults}",
        period.as_micros(),
        live.refits(),
        q(0.5),
        q(0.99),
        q(0.999),
        lat[lat.len() - 1] / 1000.0
    );
}

fn replay_hour() {
    let n = 225_000;
    let t: Vec<f64> = (0..n).map(|i| i as f64 / 62.5).collect();
    let fx: Vec<f64> = (0..n).map(force).collect();
    let fy = vec![0.0; n];
    let mut det = ProximityDetector::new(detector_config(H)).unwrap();
    let s = Instant::now();
    let r = det.run(&t, &fx, &fy).unwrap();
    eprintln!(
        "one hour at 62.5 Hz ({n} samples), window 2000, horizon = stride 1000, tuned: ProximityDetector::run \
         {:.2} s ({} refits, stop {:?})",
        s.elapsed().as_secs_f64(),
        det.refits(),
        r.stop
    );
}

fn main() {
    // 60 000 samples 250 µs apart (64× the sensor rate), stride M*/2 (the live mode needs
    // stride < horizon): 117 refits.
    live_latency(H / 2, 60_000, Duration::from_micros(250));
    // Stride 1, 8000 samples 4 ms apart after the first window (4× the sensor rate; a tuned
    // refit takes ≈ 2.4 ms): a refit at every sample.
    live_latency(1, 10_000, Duration::from_millis(4));
    replay_hour();
}
