//! Speed check of the test bed: settle a bed once, then drag the probe in a straight line
//! with each of the given engine settings, and print the wall time and the mean drag.
//!
//! cargo run -p grains-testbed --release --example probe_speed -- \
//!     [material] [lx] [ly] [fill] [samples] [speed_m_s] [dt_ms:substeps[:active_radius_m[:prediction[:active_behind_m]]] ...]
//!
//! Example: `... -- sand 0.2 0.12 0.065 300 0.02 4:4 8:4 4:2` compares three settings.
use std::time::Instant;

use grains_testbed::{BedSpec, Material, ProbeRun, RunOptions, SettledBed, SimSettings};

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let arg = |i: usize, d: &str| a.get(i).cloned().unwrap_or_else(|| d.to_string());
    let material = Material::preset(&arg(1, "sand")).expect("material");
    let lx: f64 = arg(2, "0.2").parse().expect("lx");
    let ly: f64 = arg(3, "0.12").parse().expect("ly");
    let fill: f64 = arg(4, "0.065").parse().expect("fill");
    let samples: usize = arg(5, "250").parse().expect("samples");
    let speed: f64 = arg(6, "0.02").parse().expect("speed");
    let configs: Vec<String> = if a.len() > 7 { a[7..].to_vec() } else { vec!["16:16".to_string()] };
    let spec = BedSpec {
        material,
        size_m: [lx, ly, fill + 0.03],
        fill_height_m: fill,
        seed: 0,
        objects: vec![],
        sim: SimSettings::default(),
    };
    let t0 = Instant::now();
    let bed = SettledBed::settle(&spec).expect("settle");
    let ts = t0.elapsed().as_secs_f64();
    println!(
        "settle: {} grains, {} steps, {:.1} s ({:.2} us/grain-step), surface {:.4} m, vmax {:.4}",
        bed.grains.len(),
        bed.settle_steps,
        ts,
        ts * 1e6 / (bed.grains.len() * bed.settle_steps) as f64,
        bed.surface_height_m,
        bed.final_max_speed_m_s
    );
    for c in configs {
        let parts: Vec<&str> = c.split(':').collect();
        let dt_ms: f64 = parts[0].parse().expect("dt_ms");
        let substeps: usize = parts.get(1).map_or(Ok(4), |s| s.parse()).expect("substeps");
        let active: Option<f64> = parts.get(2).and_then(|s| s.parse().ok());
        let prediction: Option<f64> = parts.get(3).and_then(|s| s.parse().ok());
        let behind: Option<f64> = parts.get(4).and_then(|s| s.parse().ok());
        let mut b = bed.clone();
        b.spec.sim.dt_s = dt_ms / 1000.0;
        b.spec.sim.substeps = substeps;
        if let Some(p) = prediction {
            b.spec.sim.prediction_distance = p;
        }
        let x0 = 0.05;
        let opts = RunOptions {
            start_xy_m: [x0, ly / 2.0],
            active_radius_m: active,
            active_behind_m: behind,
            ..RunOptions::default()
        };
        let mut run = ProbeRun::new(&b, opts).expect("run");
        let steps_per_sample = b.spec.steps_per_sample();
        let t2 = Instant::now();
        let mut f = Vec::with_capacity(samples);
        // GRAINS_SPIRAL=1: a spiral of CR 2 cm advancing 1 cm a loop instead of a straight line.
        let spiral = std::env::var("GRAINS_SPIRAL").is_ok_and(|v| v == "1");
        for k in 1..=samples {
            let s = speed * k as f64 / 62.5; // path length so far
            let xy = if spiral {
                let theta = s / 0.02; // approximately: the advance adds little to the arc length
                let c = x0 + 0.02 + 0.01 * theta / std::f64::consts::TAU;
                [c - 0.02 * theta.cos(), ly / 2.0 + 0.02 * theta.sin()]
            } else {
                [x0 + s, ly / 2.0]
            };
            let r = run.advance(xy).expect("advance");
            f.push((-r.force_n[0], r.force_z_n, r.dynamic_grains, r.force_n[0].hypot(r.force_n[1])));
        }
        let tr = t2.elapsed().as_secs_f64();
        let tail = &f[samples / 4..];
        let n = tail.len() as f64;
        let mean = tail.iter().map(|v| v.0).sum::<f64>() / n;
        let sd = (tail.iter().map(|v| (v.0 - mean).powi(2)).sum::<f64>() / n).sqrt();
        let fz = tail.iter().map(|v| v.1).sum::<f64>() / n;
        let fmag = tail.iter().map(|v| v.3).sum::<f64>() / n;
        let dynm = tail.iter().map(|v| v.2 as f64).sum::<f64>() / n;
        println!(
            "dt {dt_ms} ms x {substeps} substeps, active {active:?}, behind {behind:?}, prediction {:.2}: {samples} samples in {tr:.2} s \
             ({:.1} steps/s, {:.2} us/grain-step, mean dynamic {dynm:.0}); 60 s of probing: {:.0} s; \
             drag {mean:.3} +- {sd:.3} N, |f| {fmag:.3} N, fz {fz:.3} N, {:.1} switches/sample",
            b.spec.sim.prediction_distance,
            (samples * steps_per_sample) as f64 / tr,
            tr * 1e6 / (samples * steps_per_sample) as f64 / dynm,
            tr / samples as f64 * 3750.0,
            run.switches() as f64 / samples as f64,
        );
    }
}
