use grains_core::detector::DetectorConfig;
use grains_core::kernel::Hyper;
use grains_core::live::LiveDetector;
use std::f64::consts::PI;
use std::time::{Duration, Instant};
const PERIOD: f64 = 438.58;
fn force(i: usize) -> f64 {
    let phase = 2.0 * PI * i as f64 / PERIOD;
    let noise = ((i as f64 * 12.9898).sin() * 43_758.545_3).fract() - 0.5;
    1.2 + 0.25 * phase.sin() + 0.08 * (2.0 * phase + 0.7).cos() + 0.05 * noise
}
fn main() {
    let mut cfg = DetectorConfig::new(3.9, Hyper::new(1.0, 1.0, PERIOD, 0.1).unwrap()).unwrap();
    cfg.stride = 500;
    let mut live = LiveDetector::new(cfg).unwrap();
    let m: usize = 2000;
    let period = Duration::from_micros(250);
    let mut lat: Vec<(u128, usize)> = Vec::new();
    let mut t0 = Instant::now();
    let mut last_refits = 0;
    let mut took = Vec::new();
    for i in 0..60000usize {
        if i == m {
            t0 = Instant::now();
        }
        let due = t0 + period * i.saturating_sub(m) as u32;
        if i >= m {
            while Instant::now() < due {
                std::hint::spin_loop();
            }
        }
        let s = Instant::now();
        live.push(i as f64 / 62.5, force(i), 0.0).unwrap();
        let e = s.elapsed().as_nanos();
        lat.push((e, i));
        if live.refits() != last_refits {
            last_refits = live.refits();
            took.push(i);
        }
    }
    lat.sort();
    lat.reverse();
    for (e, i) in &lat[..70] {
        let near = took.iter().any(|t| t == i);
        print!("{}:{}{} ", e / 1000, i % 500, if near { "*" } else { "" });
    }
    println!();
}
