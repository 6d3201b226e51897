//! Determinism golden: a tiny bed poured and settled with a fixed seed around a fixed cylinder,
//! a heavy box buried in it, and a short probe run past the box with sensor noise. The hashes
//! of every grain, every force sample and the run's counters were recorded on the bed of angular
//! grains with soft contacts at 500 Hz, settled in 1 ms steps (bed model 6); any change to the physics, or to the order
//! of its floating-point operations, changes them.
//!
//! The same hashes on one and two threads ([`grains_testbed::set_threads`]): the number
//! of threads is a speed setting only.
//!
//! The hashes are of the exact bits, so they hold for one platform's floating point and libm
//! (recorded on x86_64 Linux, glibc). To record them again after a deliberate change of the
//! physics, run this test and copy the values it prints on failure.

use grains_testbed::{
    BedSpec, Grain, Material, ObjectShape, ObjectSpec, ProbeRun, RunOptions, SampleReading, SettledBed, SimSettings,
};

/// FNV-1a, 64 bits, over little-endian words.
struct Fnv(u64);

impl Fnv {
    fn new() -> Self {
        Fnv(0xcbf2_9ce4_8422_2325)
    }

    fn u64(&mut self, v: u64) {
        for b in v.to_le_bytes() {
            self.0 ^= b as u64;
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }

    fn f32(&mut self, v: f32) {
        self.u64(v.to_bits() as u64);
    }

    fn f64(&mut self, v: f64) {
        self.u64(v.to_bits());
    }
}

fn hash_grains(grains: &[Grain]) -> u64 {
    let mut h = Fnv::new();
    h.u64(grains.len() as u64);
    for g in grains {
        g.position.iter().chain(&g.rotation).for_each(|v| h.f32(*v));
        h.f32(g.diameter);
        h.u64(g.shape as u64);
    }
    h.0
}

fn hash_bed(bed: &SettledBed) -> u64 {
    let mut h = Fnv::new();
    h.u64(hash_grains(&bed.grains));
    h.f64(bed.surface_height_m);
    h.u64(bed.settle_steps as u64);
    h.f64(bed.final_max_speed_m_s);
    for o in &bed.objects {
        h.f64(o.z_bottom_m);
        h.f64(o.z_top_m);
    }
    h.0
}

fn hash_samples(samples: &[SampleReading]) -> u64 {
    let mut h = Fnv::new();
    for s in samples {
        h.f64(s.force_n[0]);
        h.f64(s.force_n[1]);
        h.f64(s.force_z_n);
        h.f64(s.gap_m);
        h.u64(s.touching as u64);
        h.u64(s.dynamic_grains as u64);
    }
    h.0
}

fn hash_run(run: &ProbeRun) -> u64 {
    let mut h = Fnv::new();
    for p in run.grain_positions() {
        p.iter().for_each(|v| h.f32(*v));
    }
    run.probe_position().iter().for_each(|v| h.f64(*v));
    h.u64(run.steps());
    h.u64(run.samples());
    h.u64(run.switches());
    let (now, most) = run.dynamic_grains();
    h.u64(now as u64);
    h.u64(most as u64);
    h.f64(run.active_radius_m());
    h.f64(run.surface_height_m());
    h.f64(run.gap());
    h.0
}

/// The recorded hashes: (name, value).
const GOLDEN: [(&str, u64); 4] = [
    ("settled bed", 0x8766_c119_af68_95d7),
    ("buried bed", 0xfe73_dcdb_7b30_7941),
    ("probe samples", 0x3f9c_9c95_3ce6_9b6e),
    ("probe run state", 0x4001_5b06_6142_92b4),
];

#[test]
fn settling_burial_and_a_probe_run_are_bit_for_bit_the_recorded_ones_on_any_number_of_threads() {
    for threads in [1, 2] {
        grains_testbed::set_threads(threads).unwrap();
        assert_eq!(grains_testbed::threads(), if cfg!(feature = "parallel") { threads } else { 1 });
        let got = settle_bury_and_probe();
        let report: String =
            GOLDEN.iter().zip(&got).map(|((name, _), g)| format!("    (\"{name}\", {g:#018x}),\n")).collect();
        for ((name, want), g) in GOLDEN.iter().zip(&got) {
            assert_eq!(g, want, "{name} changed on {threads} thread(s); now:\n{report}");
        }
    }
}

/// The hashes of the settled bed, the buried bed, the samples and the run's state.
fn settle_bury_and_probe() -> [u64; 4] {
    let cylinder = ObjectSpec {
        shape: ObjectShape::Cylinder {
            center_xy_m: [0.058, 0.012],
            radius_m: 0.006,
            top_depth_m: 0.005,
            height_m: None,
        },
        density_kg_m3: None,
    };
    let spec = BedSpec {
        material: Material::preset("sand").unwrap(),
        size_m: [0.07, 0.05, 0.045],
        fill_height_m: 0.025,
        seed: 7,
        objects: vec![cylinder],
        sim: SimSettings { max_settle_steps: 1200, ..SimSettings::default() },
    };
    let bed = SettledBed::settle(&spec).unwrap();
    let heavy_box = ObjectSpec {
        shape: ObjectShape::Box {
            center_xy_m: [0.046, 0.032],
            size_m: [0.012, 0.01, 0.01],
            top_depth_m: 0.004,
            yaw_rad: 0.3,
        },
        density_kg_m3: Some(3000.0),
    };
    let buried = bed.bury(&[heavy_box]).unwrap();
    let opts = RunOptions {
        depth_m: 0.014,
        start_xy_m: [0.016, 0.03],
        noise_std_n: 0.05,
        zero_offset_n: [0.01, -0.02],
        noise_seed: 11,
        ..RunOptions::default()
    };
    let mut run = ProbeRun::new(&buried, opts).unwrap();
    let samples: Vec<SampleReading> =
        (1..=30).map(|k| run.advance([0.016 + 0.0005 * k as f64, 0.03 + 0.0001 * k as f64]).unwrap()).collect();

    // The run is not trivial: the probe pushed grains and felt them.
    assert!(buried.grains.len() < bed.grains.len(), "{} vs {}", buried.grains.len(), bed.grains.len());
    assert!(samples.iter().all(|s| s.gap_m.is_finite() && s.gap_m > 0.0 && s.dynamic_grains > 0));
    let mean_fx = samples[10..].iter().map(|s| s.force_n[0]).sum::<f64>() / 20.0;
    assert!(mean_fx < -0.02, "{mean_fx}");

    [hash_bed(&bed), hash_bed(&buried), hash_samples(&samples), hash_run(&run)]
}
