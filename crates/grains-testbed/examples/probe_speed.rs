//! Wall time of probing on the pure-Rust test bed, for comparing engine builds and thread counts
//! (a reach of 0 keeps the default region; `--no-default-features` builds the serial engine).
//!
//!     cargo run --release -p grains-testbed --example probe_speed [material] [samples] [reach_m] [threads]
//!
//! Settles a 16 x 12 cm bed filled to 6.5 cm (seed 0), drags the probe 4 cm deep along x at
//! 0.0179 m/s (MV 0.2) and prints the settling time, the dynamic grains and the milliseconds per
//! 62.5 Hz sample.

use std::time::Instant;

use grains_testbed::{BedSpec, Material, ProbeRun, RunOptions, SettledBed, SimSettings};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let material = args.get(1).map(String::as_str).unwrap_or("sand");
    let samples: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(60);
    let spec = BedSpec {
        material: Material::preset(material).expect("a preset name"),
        size_m: [0.16, 0.12, 0.09],
        fill_height_m: 0.065,
        seed: 0,
        objects: vec![],
        sim: SimSettings::default(),
    };
    // Optional fourth argument: the threads the bed steps on (default: every core).
    if let Some(n) = args.get(4).and_then(|s| s.parse().ok()) {
        grains_testbed::set_threads(n).expect("1 to 256 threads");
    }
    let t0 = Instant::now();
    let bed = SettledBed::settle(&spec).expect("settles");
    let settle_s = t0.elapsed().as_secs_f64();
    // Optional third argument: the dynamic region's reach ahead of the probe, m.
    let reach: Option<f64> = args.get(3).and_then(|s| s.parse().ok()).filter(|r: &f64| *r > 0.0);
    let opts = RunOptions { depth_m: 0.04, start_xy_m: [0.04, 0.06], active_radius_m: reach, ..RunOptions::default() };
    let mut run = ProbeRun::new(&bed, opts).expect("inserts");
    let t1 = Instant::now();
    let mut dynamic = 0;
    for k in 1..=samples {
        let r = run.advance([0.04 + 0.0179 * k as f64 / 62.5, 0.06]).expect("advances");
        dynamic = r.dynamic_grains;
    }
    let per = t1.elapsed().as_secs_f64() / samples as f64;
    println!(
        "{material}: {} grains settled in {settle_s:.1} s; {dynamic} dynamic; {:.1} ms per sample ({} samples); threads: {}",
        bed.grains.len(),
        1e3 * per,
        samples,
        grains_testbed::threads()
    );
}
