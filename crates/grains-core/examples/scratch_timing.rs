use grains_core::gp::{log_marginal_likelihood, Engine, FittedGp, GpConfig};
use grains_core::kernel::Hyper;
use std::f64::consts::PI;
use std::time::Instant;
const PERIOD: f64 = 438.58;
fn force(i: usize) -> f64 {
    let phase = 2.0 * PI * i as f64 / PERIOD;
    let noise = ((i as f64 * 12.9898).sin() * 43_758.545_3).fract() - 0.5;
    1.2 + 0.25 * phase.sin() + 0.08 * (2.0 * phase + 0.7).cos() + 0.05 * noise
}
fn main() {
    let m = 2000;
    let t: Vec<f64> = (1..=m).map(|i| i as f64).collect();
    let y: Vec<f64> = (0..m).map(force).collect();
    let cold = GpConfig::new(Hyper::new(1.0, 1.0, PERIOD, 0.1).unwrap()).unwrap();
    let s = Instant::now();
    let g = FittedGp::fit(&cold, &t, &y, true, None).unwrap();
    println!("cold {:?} evals {} {:?}", s.elapsed(), g.evaluations(), g.hyper());
    let h = g.hyper();
    let s = Instant::now();
    for _ in 0..100 {
        log_marginal_likelihood(&t, &y, &h, 1e-10, Engine::Features, true).unwrap();
    }
    println!("eval+grad {:?}", s.elapsed() / 100);
    let y2: Vec<f64> = (1000..1000 + m).map(force).collect();
    let s = Instant::now();
    let g2 = FittedGp::fit(&cold, &t, &y2, true, Some(h)).unwrap();
    println!("warm {:?} evals {}", s.elapsed(), g2.evaluations());
    let ts: Vec<f64> = (m + 1..=m + 1000).map(|i| i as f64).collect();
    let s = Instant::now();
    for _ in 0..100 {
        g2.predict(&ts).unwrap();
    }
    println!("predict1000 {:?}", s.elapsed() / 100);
    let feat = GpConfig { engine: Engine::Features, ..GpConfig::new(h).unwrap() };
    let s = Instant::now();
    for _ in 0..100 {
        FittedGp::fit(&feat, &t, &y, false, None).unwrap();
    }
    println!("fixed fit {:?}", s.elapsed() / 100);
}
