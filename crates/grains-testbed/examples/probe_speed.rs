//! Speed check of the test bed: settle a bed, then drag the probe in a straight line.
//!
//! cargo run -p grains-testbed --release --example probe_speed -- [material] [lx] [ly] [fill] [samples] [speed_m_s]
use std::time::Instant;

use grains_testbed::{BedSpec, Material, ProbeRun, RunOptions, SettledBed, SimSettings};

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let arg = |i: usize, d: &str| a.get(i).cloned().unwrap_or_else(|| d.to_string());
    let material = Material::preset(&arg(1, "sand")).unwrap();
    let lx: f64 = arg(2, "0.2").parse().unwrap();
    let ly: f64 = arg(3, "0.12").parse().unwrap();
    let fill: f64 = arg(4, "0.06").parse().unwrap();
    let samples: usize = arg(5, "250").parse().unwrap();
    let speed: f64 = arg(6, "0.018").parse().unwrap();
    let spec = BedSpec {
        material,
        size_m: [lx, ly, fill + 0.03],
        fill_height_m: fill,
        seed: 0,
        objects: vec![],
        sim: SimSettings { substeps: arg(7, "4").parse().unwrap(), ..SimSettings::default() },
    };
    let t0 = Instant::now();
    let bed = SettledBed::settle(&spec).unwrap();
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
    let x0 = 0.05;
    let opts = RunOptions { start_xy_m: [x0, ly / 2.0], ..RunOptions::default() };
    let t1 = Instant::now();
    let mut run = ProbeRun::new(&bed, opts).unwrap();
    let ti = t1.elapsed().as_secs_f64();
    println!("insert: {:.2} s, {} steps", ti, run.steps());
    let t2 = Instant::now();
    let mut sum = 0.0;
    let mut fz = 0.0;
    for k in 1..=samples {
        let x = x0 + speed * k as f64 / 62.5;
        let r = run.advance([x, ly / 2.0]).unwrap();
        if k > samples / 4 {
            sum += -r.force_n[0];
            fz += r.force_z_n;
        }
        if k % 50 == 0 {
            println!(
                "  k {k} inside {} fx {:.3} fy {:.3} fz {:.3} dyn {}",
                run.n_inside, r.force_n[0], r.force_n[1], r.force_z_n, r.dynamic_grains
            );
        }
    }
    let tr = t2.elapsed().as_secs_f64();
    let n = samples - samples / 4;
    let (_, maxd) = run.dynamic_grains();
    println!(
        "run: {samples} samples in {:.2} s = {:.1} steps/s, max dynamic {maxd}; 60 s of probing would take {:.0} s; mean drag {:.3} N, mean fz {:.3}",
        tr,
        (samples * 4) as f64 / tr,
        tr / samples as f64 * 3750.0,
        sum / n as f64,
        fz / n as f64
    );
}
