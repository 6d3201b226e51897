//! The bed: what it is (material, box, fill, objects, engine settings) and a settled bed's
//! grains. Pouring and settling live in `settle`, burial in `bury`, the probe run and the
//! virtual F/T sensor in `probe`; `world` builds the Rapier world they all step.

use crate::material::Material;
use crate::object::{ObjectSpec, PlacedObject};
use crate::TestbedError;

mod bury;
pub(crate) mod probe;
mod settle;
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
/// (1000 solver substeps per second), and 16 ms x 16 costs 0.42 of 4 ms x 4 in wall time,
/// because collision detection then runs once per 62.5 Hz sample. While settling, grains fall
/// at up to 1 m/s, so settling keeps 4 ms steps.
#[derive(Clone, Debug, PartialEq)]
pub struct SimSettings {
    /// Physics step while probing, s: 16 ms = exactly one step per 62.5 Hz sample.
    pub dt_s: f64,
    /// Solver substeps per probing step (16: 1 ms substeps).
    pub substeps: usize,
    /// Physics step while settling, s.
    pub settle_dt_s: f64,
    /// Solver substeps per settling step.
    pub settle_substeps: usize,
    /// Distance at which contacts are predicted before the surfaces touch while probing, in
    /// grain diameters (Rapier's `normalized_prediction_distance`, default 0.02; settling
    /// always uses 0.02). A grain moving at 3 cm/s travels 0.1 diameters in a 16 ms step, but
    /// predicting contacts 0.1 diameters ahead changed the mean drag in sand by 2 % (within
    /// its noise) and cost 20 % more time, so the default stays.
    pub prediction_distance: f64,
    /// Contact natural frequency, Hz. Rapier's default 30 Hz lets mm grains sink into each
    /// other (54 % overlap in a 10-grain column); 500 Hz brings it under 1 %.
    pub contact_hz: f64,
    /// Natural frequency of contacts with fixed bodies (walls, floor, frozen grains), Hz.
    pub static_contact_hz: f64,
    /// Most settling steps; settling stops earlier once 99.5 % of the grains are slower than
    /// `settle_speed_m_s`.
    pub max_settle_steps: usize,
    /// Speed below which the bed counts as settled, m/s.
    pub settle_speed_m_s: f64,
    /// After the grains have landed, zero every grain's velocity each this many steps
    /// while settling (0: never).
    pub quench_every: usize,
}

impl Default for SimSettings {
    fn default() -> Self {
        SimSettings {
            dt_s: 0.016,
            substeps: 16,
            settle_dt_s: 0.004,
            settle_substeps: 4,
            prediction_distance: 0.02,
            contact_hz: 500.0,
            static_contact_hz: 1000.0,
            max_settle_steps: 600,
            settle_speed_m_s: 0.002,
            quench_every: 25,
        }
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
            && s.contact_hz > 0.0
            && s.static_contact_hz > 0.0)
        {
            return bad("sim settings must be positive (dt_s and settle_dt_s <= 0.02, prediction_distance <= 1)".into());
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

    /// Physics steps per F/T sample while probing (1 at dt = 16 ms).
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
    /// Sphere diameter, m.
    pub diameter: f32,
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
