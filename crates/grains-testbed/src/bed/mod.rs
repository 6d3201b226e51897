//! The bed: what it is (material, box, fill, objects, engine settings) and a settled bed's
//! grains. Pouring and settling live in `settle`, burial in `bury`, the probe run and the
//! virtual F/T sensor in `probe`; `world` builds the Rapier world they all step.

use crate::material::Material;
use crate::object::{ObjectSpec, PlacedObject};
use crate::TestbedError;

pub use slump::Slump;
pub use world::RollingTally;

mod bury;
pub(crate) mod probe;
mod settle;
mod slump;
mod world;

/// The F/T sensor's rate (paper: fs = 62.5 Hz).
pub const SAMPLE_RATE_HZ: f64 = 62.5;
/// Probe diameter (paper, *Prototype*: a 1 cm rod).
pub const PROBE_DIAMETER_M: f64 = 0.01;
/// Probe length (paper: 14 cm).
pub const PROBE_LENGTH_M: f64 = 0.14;

/// The engine settings (DESIGN.md, "The test bed": the measured figures behind each one).
///
/// Probing and settling step differently. While the probe moves, grains are slow (cm/s) and
/// the solver's substep rate, not the collision-detection rate, sets the contact forces: the
/// mean drag in sand is the same within 1 % at 4 ms x 4, 8 ms x 8 and 16 ms x 16 substeps
/// (1000 solver substeps per second, bed model 3), and 16 ms x 16 costs 0.42 of 4 ms x 4 in
/// wall time, because collision detection then runs once per 62.5 Hz sample. While settling,
/// grains fall at up to 1 m/s, so settling keeps short steps (1 ms since bed model 6:
/// [`SimSettings::settle_dt_s`]).
///
/// Bed model 5 raised the contact frequency from 125 to 500 Hz (and the substeps with it, so
/// ω·h stays 0.79) and halved the probing step to 8 ms. Measured in sand on the validation's
/// 16 x 12 cm bed, each frequency settling its own packings (seeds 0 and 1), a 3 cm drag 4 cm
/// deep at 0.018 m/s (wall times with both cores busy):
///
/// | contact | packing fraction | mean overlap | mean drag | wall time a sample |
/// |---|---|---|---|---|
/// | 125 Hz, 16 ms x 16 | 0.79 | 5.4 % of d | 1.51, 1.47 N | 213-243 ms |
/// | 250 Hz, 16 ms x 32 | 0.69 | 3.6 % | 1.93, 2.05 N | 199-203 ms |
/// | 500 Hz, 16 ms x 64 | 0.61 | 1.8 % | 1.92, 1.92 N | 211-212 ms |
/// | 500 Hz, 8 ms x 32 | (the same beds) | | 1.80, 2.03 N | 308-316 ms |
/// | 1000 Hz, 16 ms x 128 | 0.575 | 0.45 % | 0.17 N (seed 0) | 538 ms |
/// | 1000 Hz, 8 ms x 64 | (the same bed) | | 1.97 N | 415 ms |
/// | 1000 Hz, 4 ms x 32 | (the same bed) | | 2.00 N | 540 ms |
///
/// The softer contacts sank the grains into each other under their weight and packed them
/// denser than any real bed; from 250 Hz up the drag no longer moves beyond the packings'
/// spread. The largest overlaps (45-60 % of d, a few interlocked clumps) do not shrink. The
/// time a sample hardly grew with 4 x the substeps: the stiffer bed holds a fifth fewer
/// grains, and the solver is about half of a step (collision detection, once a step, the
/// rest). One collision detection per 16 ms is too few for stiff contacts: at 1000 Hz (16
/// contact periods a step) the contacts go stale and the grains around the probe fluidize, and
/// at 500 Hz soybeans do at the faster speed (drag 0.84 N at MV 0.2, 0.49 N at MV 0.7, its
/// sd/mean 0.20). With 8 ms steps: 0.74 and 0.80 N (4 ms: 0.74 and 0.89 N); predicting contacts
/// 0.2 grains ahead at 16 ms instead also helps (0.77 and 0.83 N) but costs twice the time of
/// 8 ms steps in soybean.
#[derive(Clone, Debug, PartialEq)]
pub struct SimSettings {
    /// Physics step while probing, s: 8 ms = two steps, and two collision detections, per 62.5 Hz
    /// sample.
    pub dt_s: f64,
    /// Solver substeps per probing step (32: 0.25 ms substeps).
    pub substeps: usize,
    /// Physics step while settling (the pour, a burial's re-settle, the slump test), s: 1 ms.
    /// Collision detection runs once a step and contacts are predicted only
    /// `settle_prediction_distance` ahead, so a grain landing at about 1 m/s from the pour sank
    /// most of a 4 ms step's 4 mm into the grain below before the solver saw the contact, and
    /// clumps caught in each other stayed so (bed model 5: the slump column's angular grains
    /// overlapped by 2.2–5.2 % of a diameter on average, up to 92 %, and the pour packed denser
    /// for it; soybean's near-spheres 0.29 %).
    /// Against the step, with the same 0.25 ms substep (`benchmarks/settle_step.py`, 2
    /// packings): sand's mean overlap 2.25, 0.67, 0.50, 0.50 % of d at 4, 2, 1, 0.5 ms and its
    /// net packing 0.612, 0.589, 0.586, 0.587; cat litter's 5.2, 2.1, 1.4, 1.4 % and 0.620,
    /// 0.566, 0.552, 0.552 (0.5 ms: one packing): converged at 1 ms, at no more CPU time than
    /// 4 ms (the grains no longer have deep overlaps to work out). Predicting contacts 0.25
    /// diameters ahead at 4 ms gives cat litter's bed too (1.53 %, 0.543) at twice the time.
    pub settle_dt_s: f64,
    /// Solver substeps per settling step (4: 0.25 ms substeps, as while probing).
    pub settle_substeps: usize,
    /// Distance at which contacts are predicted before the surfaces touch while probing, in
    /// grain diameters (Rapier's `normalized_prediction_distance`, default 0.02; settling
    /// has its own, `settle_prediction_distance`). A grain moving at 3 cm/s travels 0.1 diameters in a 16 ms step, but
    /// predicting contacts 0.1 diameters ahead changed the mean drag in sand by 2 % (within
    /// its noise) and cost 20 % more time, so the default stays.
    pub prediction_distance: f64,
    /// Distance at which contacts are predicted while settling (the pour, a burial's re-settle,
    /// the slump test), in grain diameters.
    pub settle_prediction_distance: f64,
    /// Natural frequency of grain–grain and grain–probe contacts, Hz. With the damping ratio
    /// of 1 it keeps ω·h = 2π f h at 0.79 for 0.25 ms substeps, inside the soft-contact regime
    /// where the solver converges (ω·h <= 0.8: at least 8 substeps per contact period);
    /// [`BedSpec::validate`] refuses settings outside it.
    pub contact_hz: f64,
    /// Natural frequency of contacts with fixed bodies (walls, floor, and the grains frozen
    /// outside the dynamic region, which must push back as the moving ones do), Hz.
    pub static_contact_hz: f64,
    /// Damping ratio of the contacts (1: critical, no bounce from the contact spring itself).
    pub contact_damping_ratio: f64,
    /// Largest speed at which the solver pushes overlapping grains apart, m/s: above the
    /// probe's top speed (0.063 m/s at MV 0.7), so the probe cannot drive grains into each
    /// other faster than the solver separates them, and low enough not to shoot grains apart.
    /// At 0.5 m/s the drag in sand moved 14 % from 1000 to 2000 substeps per second (0.9 % at
    /// 0.1 m/s), and stiffer contacts (250 Hz) fluidized the grains around the probe (soybean:
    /// 0.11 N of drag against 0.81 N at 0.1 m/s).
    pub max_corrective_velocity_m_s: f64,
    /// Most settling steps (2400: 2.4 s; a count of `settle_dt_s` steps, so a longer step
    /// settles longer); settling stops earlier once 99.5 % of the grains are slower than
    /// `settle_speed_m_s`.
    pub max_settle_steps: usize,
    /// Speed below which the bed counts as settled, m/s.
    pub settle_speed_m_s: f64,
    /// After the grains have landed, zero every grain's velocity each this many steps
    /// while settling (0: never; 100: every 0.1 s, a count of `settle_dt_s` steps). The
    /// settled test (`settle_speed_m_s`) runs every 25 steps, so since bed model 6 it comes 24,
    /// 49, 74 and 99 ms after a quench (model 5: 96 ms after each).
    pub quench_every: usize,
}

impl Default for SimSettings {
    fn default() -> Self {
        SimSettings {
            dt_s: 0.008,
            substeps: 32,
            settle_dt_s: 0.001,
            settle_substeps: 4,
            prediction_distance: 0.02,
            settle_prediction_distance: 0.02,
            contact_hz: 500.0,
            static_contact_hz: 500.0,
            contact_damping_ratio: 1.0,
            max_corrective_velocity_m_s: 0.1,
            max_settle_steps: 2400,
            settle_speed_m_s: 0.002,
            quench_every: 100,
        }
    }
}

/// Largest ω·h = 2π f h of a contact (f its natural frequency, h the substep) the bed accepts:
/// the soft-step solver converges for ω·h well below 1 (Box2D v3, whose scheme Rapier shares,
/// keeps the contact frequency at a quarter of the substep rate or less, ω·h <= 1.6; 0.8 is
/// the converged setting: the mean drag then moves 2.6 % from 1000 to 2000 substeps per
/// second).
pub const MAX_OMEGA_H: f64 = 0.8;

impl SimSettings {
    /// The settling steps (of `settle_dt_s`) that cover `seconds`, rounded up.
    pub fn settle_steps(&self, seconds: f64) -> usize {
        (seconds / self.settle_dt_s).ceil() as usize
    }

    /// The largest ω·h = 2π f h over the contact frequencies and the probing and settling
    /// substeps.
    pub fn omega_h(&self) -> f64 {
        let f = self.contact_hz.max(self.static_contact_hz);
        let h = (self.dt_s / self.substeps.max(1) as f64).max(self.settle_dt_s / self.settle_substeps.max(1) as f64);
        2.0 * std::f64::consts::PI * f * h
    }
}

/// What a bed is: material, box, fill, seed and buried objects.
#[derive(Clone, Debug, PartialEq)]
pub struct BedSpec {
    /// The granular material.
    pub material: Material,
    /// Inner size of the box (x, y, z), m; z is the wall height.
    pub size_m: [f64; 3],
    /// Height of granules to pour, m (the settled surface lands near it).
    pub fill_height_m: f64,
    /// Seed of grain sizes, placement and orientation.
    pub seed: u64,
    /// Buried objects; their depths are below the nominal surface `fill_height_m` (the
    /// settled surface lands within a few mm of it: see [`SettledBed::surface_height_m`]).
    pub objects: Vec<ObjectSpec>,
    /// Engine settings.
    pub sim: SimSettings,
}

impl BedSpec {
    /// Checks sizes, fill, material and objects.
    pub fn validate(&self) -> Result<(), TestbedError> {
        self.material.validate()?;
        let bad = |what: String| Err(TestbedError::InvalidBed { what });
        let d = self.material.grain_length(self.material.grain_diameter_m);
        if !self.size_m.iter().all(|s| s.is_finite() && *s > 0.0) {
            return bad(format!("size_m = {:?} must be finite and > 0", self.size_m));
        }
        if self.size_m[0] < 8.0 * d || self.size_m[1] < 8.0 * d {
            return bad(format!(
                "size_m = {:?} is too small: x and y must hold at least 8 grains ({:.3} m)",
                self.size_m,
                8.0 * d
            ));
        }
        if self.size_m[0] * self.size_m[1] > 0.5 {
            return bad(format!(
                "size_m = {:?} has an area over 0.5 m^2: far beyond what one core can settle",
                self.size_m
            ));
        }
        if !(self.fill_height_m.is_finite() && self.fill_height_m >= 3.0 * d && self.fill_height_m <= self.size_m[2]) {
            return bad(format!(
                "fill_height_m = {} must be between 3 grains ({:.3} m) and the wall height {} m",
                self.fill_height_m,
                3.0 * d,
                self.size_m[2]
            ));
        }
        let s = &self.sim;
        if !(s.dt_s > 0.0
            && s.dt_s <= 0.02
            && s.settle_dt_s > 0.0
            && s.settle_dt_s <= 0.02
            && s.substeps >= 1
            && s.settle_substeps >= 1
            && s.prediction_distance >= 0.0
            && s.prediction_distance <= 1.0
            && s.settle_prediction_distance >= 0.0
            && s.settle_prediction_distance <= 1.0
            && s.contact_hz > 0.0
            && s.static_contact_hz > 0.0)
        {
            return bad("sim settings must be positive (dt_s and settle_dt_s <= 0.02, prediction_distance and settle_prediction_distance <= 1)".into());
        }
        if !(s.contact_damping_ratio.is_finite()
            && s.contact_damping_ratio > 0.0
            && s.max_corrective_velocity_m_s.is_finite()
            && s.max_corrective_velocity_m_s > 0.0)
        {
            return bad("contact_damping_ratio and max_corrective_velocity_m_s must be finite and > 0".into());
        }
        let worst = s.omega_h();
        if worst.is_nan() || worst > MAX_OMEGA_H {
            return bad(format!(
                "contacts too stiff for the substep: 2π f h = {worst:.3} > {MAX_OMEGA_H} (f = max(contact_hz, \
                 static_contact_hz), h = dt / substeps); raise the substeps or lower the contact frequency"
            ));
        }
        for (i, o) in self.objects.iter().enumerate() {
            o.shape.validate(i, self.size_m, self.fill_height_m)?;
            if let Some(rho) = o.density_kg_m3 {
                if !(rho.is_finite() && rho > 0.0) {
                    return Err(TestbedError::InvalidObject {
                        index: i,
                        what: format!("density_kg_m3 = {rho} must be > 0"),
                    });
                }
            }
        }
        Ok(())
    }

    /// The objects placed against the nominal surface `fill_height_m`, in order (where they
    /// stand while the grains settle around them).
    pub(crate) fn placed_objects(&self) -> Vec<PlacedObject> {
        self.objects.iter().map(|o| PlacedObject::new(o.clone(), self.fill_height_m)).collect()
    }

    /// Physics steps per F/T sample while probing (2 at dt = 8 ms).
    pub fn steps_per_sample(&self) -> usize {
        ((1.0 / SAMPLE_RATE_HZ) / self.sim.dt_s).round().max(1.0) as usize
    }
}

/// One grain at rest: where it is and how big.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Grain {
    /// Centre, m (f32: Rapier's precision).
    pub position: [f32; 3],
    /// Orientation as a unit quaternion (x, y, z, w).
    pub rotation: [f32; 4],
    /// Sphere diameter (spheres, two-sphere clumps) or size (angular clumps: the diameter of
    /// the sphere that holds the clump), m.
    pub diameter: f32,
    /// Index of the grain's shape in its material's [`Material::shapes`] (0 for spheres and
    /// two-sphere clumps).
    pub shape: u16,
}

/// A poured and settled bed: the starting state of every probe run on it.
#[derive(Clone, Debug)]
pub struct SettledBed {
    /// The spec it was made from.
    pub spec: BedSpec,
    /// The settled grains.
    pub grains: Vec<Grain>,
    /// Height of the settled surface, m: the median over 2-grain-wide columns of the top of
    /// the highest grain, away from the walls.
    pub surface_height_m: f64,
    /// Objects resolved against the nominal surface `fill_height_m` (where they stood while
    /// the grains settled around them).
    pub objects: Vec<PlacedObject>,
    /// Steps the settling took.
    pub settle_steps: usize,
    /// 99.5th percentile of grain speed when settling stopped, m/s.
    pub final_max_speed_m_s: f64,
}

impl SettledBed {
    /// This bed, grain for grain, with other engine settings for its probe runs (settling
    /// settings are kept but no longer describe how the grains were settled).
    pub fn with_sim(&self, sim: SimSettings) -> Result<SettledBed, TestbedError> {
        let mut bed = self.clone();
        bed.spec.sim = sim;
        bed.spec.validate()?;
        Ok(bed)
    }
}

/// A small sand bed for the unit tests: 6 x 5 cm, filled to 3 cm.
#[cfg(test)]
fn tiny(seed: u64) -> BedSpec {
    BedSpec {
        material: Material::preset("sand").unwrap(),
        size_m: [0.06, 0.05, 0.05],
        fill_height_m: 0.03,
        seed,
        objects: vec![],
        sim: SimSettings::default(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn contacts_too_stiff_for_the_substep_are_refused() {
        let ok = tiny(0);
        assert!(ok.validate().is_ok());
        assert!(ok.sim.omega_h() <= MAX_OMEGA_H);
        // Bed model 3's 500 Hz at 1 ms substeps: ω·h = 3.1.
        let stiff =
            BedSpec { sim: SimSettings { substeps: 16, settle_substeps: 1, ..SimSettings::default() }, ..tiny(0) };
        assert!(matches!(stiff.validate(), Err(TestbedError::InvalidBed { what }) if what.contains("too stiff")));
        // Twice the substeps make room for twice the frequency, probing and settling alike.
        let d = SimSettings::default();
        let sim = SimSettings {
            contact_hz: 2.0 * d.contact_hz,
            static_contact_hz: 2.0 * d.static_contact_hz,
            substeps: 2 * d.substeps,
            settle_substeps: 2 * d.settle_substeps,
            ..SimSettings::default()
        };
        assert!(BedSpec { sim: sim.clone(), ..tiny(0) }.validate().is_ok());
        let only_probe = SimSettings { settle_substeps: d.settle_substeps, ..sim };
        assert!(BedSpec { sim: only_probe, ..tiny(0) }.validate().is_err());
    }
}
