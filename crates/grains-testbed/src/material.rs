//! Material presets for the paper's four granules (Sec. *Proximity Sensing in Various GMs*).
//!
//! Rapier has no rolling resistance: the grains' shapes give it (angular clumps for sand and
//! cat litter, elongated clumps for the seeds), as the corners of real grains do. Sizes marked *coarse-grained* are scaled up from the real granule so that the bed
//! holds thousands rather than millions of grains; `coarse_grain_factor` says by how much.

use crate::rng::SplitMix64;
use crate::TestbedError;

/// The shape of one grain.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum GrainShape {
    /// A sphere of the grain diameter.
    Sphere,
    /// Two overlapping spheres of the grain diameter whose centres are `aspect - 1` diameters
    /// apart: an elongated grain of length `aspect` x diameter (cassia seeds).
    Clump {
        /// Length over width, >= 1.
        aspect: f64,
    },
    /// An angular grain: a rigid clump of `min_spheres..=max_spheres` overlapping spheres of
    /// diameter `roundness` x d whose centres lie (1 - roundness) d / 2 from the grain's centre
    /// in well-spread random directions, so every clump fits a sphere of diameter d. The
    /// shapes are drawn once per material from a fixed seed ([`Material::shapes`]); each grain
    /// picks one of them. Rapier has no rolling resistance: the lobes of a clump give it, as the
    /// corners of a real grain do.
    Angular {
        /// Fewest spheres in a clump, >= 2.
        min_spheres: u32,
        /// Most spheres in a clump, <= 6.
        max_spheres: u32,
        /// Sphere diameter over the grain's size, in [0.4, 0.9]: lower is more angular.
        roundness: f64,
        /// Diameter of a central sphere over the grain's size, 0 for none, else in
        /// (1 - 2 roundness, 0.9], and grown where recentring moved a lobe out of its reach:
        /// every lobe overlaps it, so the clump is one connected body even where its lobes
        /// stand apart (some do below roundness 0.5).
        core: f64,
    },
}

/// One grain shape at unit size: the spheres of a clump (centre, radius) for a grain of size 1
/// (the diameter `d` of [`Grain`](crate::Grain) scales it), and its solid volume at size 1.
#[derive(Clone, Debug, PartialEq)]
pub struct ClumpShape {
    /// (centre, radius) of each sphere, in units of the grain size.
    pub balls: Vec<([f64; 3], f64)>,
    /// Solid volume of the union of the spheres at size 1.
    pub volume: f64,
}

/// How many shapes a material with [`GrainShape::Angular`] draws ([`Material::shapes`]).
pub const SHAPE_LIBRARY_SIZE: usize = 32;

/// A granular material: what a grain is made of and how big it is.
#[derive(Clone, Debug, PartialEq)]
pub struct Material {
    /// Preset name (`"sand"`, ...), or a user name.
    pub name: String,
    /// Mean width of a simulated grain (sphere diameter), m.
    pub grain_diameter_m: f64,
    /// Relative half-width of the uniform spread of the diameter: d in d0 * [1 - s, 1 + s].
    pub diameter_spread: f64,
    /// Solid density of a grain, kg/m^3.
    pub density_kg_m3: f64,
    /// Coulomb friction coefficient grain-grain (Rapier averages it with the partner's).
    pub friction: f64,
    /// Restitution coefficient.
    pub restitution: f64,
    /// Angular damping, 1/s: stands in for rolling resistance.
    pub angular_damping: f64,
    /// Rolling friction coefficient μ_r in [0, 1] (0: none): each pair of touching bodies
    /// resists rolling and twisting on each other with an elastic-plastic torque of at most
    /// μ_r R F_n, R the reduced radius of the touching spheres and F_n their normal force in
    /// the last step (the bed's world solves it as a joint per touching pair).
    pub rolling_friction: f64,
    /// The rolling spring's natural frequency over the contacts' (`None`: 0.2, the bed's
    /// `ROLLING_OVER_CONTACT_FREQUENCY`), in (0, 1]; only with rolling friction.
    pub rolling_stiffness: Option<f64>,
    /// The rolling damper's damping ratio while the spring holds (`None`: the contacts'
    /// damping ratio), in [0, 2]; only with rolling friction.
    pub rolling_damping: Option<f64>,
    /// Grain shape.
    pub shape: GrainShape,
    /// Simulated size over the real granule's size (1 = true size).
    pub coarse_grain_factor: f64,
}

impl Material {
    /// The names of the presets, in the paper's order.
    pub const PRESETS: [&'static str; 4] = ["sand", "cat_litter", "cassia_seed", "soybean"];

    /// A preset by name. Each preset beside the real granule (the measured figures are in
    /// `docs/testbed-validation.md`):
    ///
    /// * `sand`: silica, real 0.5–1.6 mm (median ≈ 1 mm), angular, repose 30–35°.
    ///   **Coarse-grained ×4.5**: angular clumps of 2–3 spheres of 0.6 × the grain size, 6 mm
    ///   across (±15 %; the volume of a 4.5 mm sphere); friction 0.6; 2650 kg/m³ (quartz).
    /// * `cat_litter`: clay granules, real 3–4 mm, rough and irregular, repose 33–40°.
    ///   **Coarse-grained ×1.1**: angular clumps of 3–4 spheres (roundness 0.5), 5.5 mm across
    ///   (±15 %; the volume of a 3.9 mm sphere);
    ///   friction 0.9 (rough clay); 1200 kg/m³ (porous clay).
    /// * `cassia_seed`: real 3.5 mm × 2.5 mm, smooth, elongated, repose 25–30°.
    ///   **Coarse-grained ×1.6**: two-sphere clumps 4 mm wide, 6.4 mm long (aspect 1.6); friction
    ///   0.4; 1300 kg/m³.
    /// * `soybean`: real ≈ 6–7 mm, slightly oblate, smooth, repose 23–29°, **true size**:
    ///   two-sphere clumps 6 mm wide (±12 %), aspect 1.25 (near-spherical); friction 0.4;
    ///   1200 kg/m³.
    ///
    /// Angular damping (0.5 s⁻¹) only drains the last rattling; the grains' shape, not a damping,
    /// gives their resistance to rolling.
    ///
    /// Why sand and cat litter are not more angular (bed model 5; the slump test of
    /// `grains validate-bed`, a 6 × 8 × 6 cm column, packing seed 0, then 1 where given):
    ///
    /// | grain (6 mm across, the sand preset otherwise) | friction | repose |
    /// |---|---|---|
    /// | 2–3 lobes of roundness 0.6 (the preset) | 0.3, 0.6, 0.9 | 23.6°, 23.5° (24.5°), 23.1° |
    /// | 3–4 lobes of roundness 0.5 | 0.6 | 24.1° |
    /// | 2–3 lobes of roundness 0.45 | 0.6 | 27.3° |
    /// | 2–3 lobes of roundness 0.4, some standing apart | 0.6 | 30.5° |
    /// | 2–3 lobes of 0.4 around a core of 0.4 | 0.6 | 25.9° (26.1°) |
    /// | 3–4 lobes of 0.4 around a core of 0.25 | 0.8 | 30.1° (29.4°) |
    /// | 3–4 lobes of 0.4 around a core of 0.25 | 0.9 | 30.3° (29.9°) |
    /// | cat litter, 3–4 lobes of 0.4 around a core of 0.25 | 0.9, 1.1 | 31.1–31.3°, 33.1° |
    ///
    /// The preset's slope does not move with the friction: its grains fail by rolling, as
    /// spheres do. Connected lobed grains (a `core`) reach sand's band (30–35°) only with a
    /// friction of 0.8–0.9, and at a cost: they nest into each other, so the validation bed
    /// holds 34 088 of them instead of 15 447, a drag there took 3.2 times as long, and its
    /// force rose from 1.80 to 4.46 N at MV 0.2 (η ≈ 18 at the preset's bulk density, far
    /// outside the 4–10 band; the lobed bed's density was not measured).
    ///
    /// Rolling friction (`rolling_friction`, elastic-plastic, bed model 5 otherwise; the same
    /// slump test, packing 0 then 1) lifts sand, cassia seed and soybean into their bands, but
    /// not cat litter, and sand and cat litter then slump alike:
    ///
    /// | preset | μ_r | repose | band | rested after |
    /// |---|---|---|---|---|
    /// | sand | 0.3 | 30.2° (31.6°) | 30–35° | 724 (549) steps |
    /// | cat litter | 0.3 | 30.6° (28.7°)* | 33–40° | 2474 (2199) steps |
    /// | cassia seed | 0.1 | 25.8° | 25–30° | 124 steps |
    /// | soybean | 0.1 | 23.9° | 23–29° | 199 steps |
    ///
    /// *Measured with the damper on while a pair slips too, which gave sand 30.8° (29.9°),
    /// and 30.9° at μ_r 0.5: past about 0.3 the sliding friction decides.
    ///
    /// It is not in the presets yet. In the validation bed (the quick profile, one packing;
    /// the damper on while slipping, as *), sand at μ_r 0.3 keeps η in its band (7.99; 7.13
    /// without), and its wedge reach (1.25 × theory, from 1.45) and cylinder ratio (1.12, from
    /// 0.90) move towards theirs. But its speed dependence grows from 13.8 % to 32 % (36 % with
    /// the damper off while slipping: 1.926 N at MV 0.2, 2.764 N at MV 0.7, the same packing)
    /// and its depth exponent falls from 1.77 to 1.54; its settling took 4.6 times as long
    /// (1130 s; 247 s for another packing of the preset) and a drag 1.3 times as long; and the
    /// drag is not converged in the rolling spring's damping (a damping ratio of 0.2 instead of
    /// 1 gave 2.268 N instead of 1.926 N at MV 0.2, and 2.918 N instead of 2.764 N at MV 0.7,
    /// on the same packing).
    pub fn preset(name: &str) -> Result<Material, TestbedError> {
        let m = match name {
            "sand" => Material {
                name: name.into(),
                grain_diameter_m: 0.006,
                diameter_spread: 0.15,
                density_kg_m3: 2650.0,
                friction: 0.6,
                restitution: 0.1,
                angular_damping: 0.5,
                rolling_friction: 0.0,
                rolling_stiffness: None,
                rolling_damping: None,
                shape: GrainShape::Angular { min_spheres: 2, max_spheres: 3, roundness: 0.6, core: 0.0 },
                coarse_grain_factor: 4.5,
            },
            "cat_litter" => Material {
                name: name.into(),
                grain_diameter_m: 0.0055,
                diameter_spread: 0.15,
                density_kg_m3: 1200.0,
                friction: 0.9,
                restitution: 0.1,
                angular_damping: 0.5,
                rolling_friction: 0.0,
                rolling_stiffness: None,
                rolling_damping: None,
                shape: GrainShape::Angular { min_spheres: 3, max_spheres: 4, roundness: 0.5, core: 0.0 },
                coarse_grain_factor: 1.1,
            },
            "cassia_seed" => Material {
                name: name.into(),
                grain_diameter_m: 0.004,
                diameter_spread: 0.10,
                density_kg_m3: 1300.0,
                friction: 0.4,
                restitution: 0.1,
                angular_damping: 0.5,
                rolling_friction: 0.0,
                rolling_stiffness: None,
                rolling_damping: None,
                shape: GrainShape::Clump { aspect: 1.6 },
                coarse_grain_factor: 1.6,
            },
            "soybean" => Material {
                name: name.into(),
                grain_diameter_m: 0.006,
                diameter_spread: 0.12,
                density_kg_m3: 1200.0,
                friction: 0.4,
                restitution: 0.1,
                angular_damping: 0.5,
                rolling_friction: 0.0,
                rolling_stiffness: None,
                rolling_damping: None,
                shape: GrainShape::Clump { aspect: 1.25 },
                coarse_grain_factor: 1.0,
            },
            other => return Err(TestbedError::UnknownMaterial { name: other.to_string() }),
        };
        Ok(m)
    }

    /// Checks that every field is physical.
    pub fn validate(&self) -> Result<(), TestbedError> {
        let bad = |what: &str| Err(TestbedError::InvalidMaterial { what: what.into() });
        if !(self.grain_diameter_m.is_finite() && self.grain_diameter_m >= 5e-4 && self.grain_diameter_m <= 0.05) {
            return bad("grain_diameter_m must be in [0.5 mm, 5 cm]");
        }
        if !(0.0..0.5).contains(&self.diameter_spread) {
            return bad("diameter_spread must be in [0, 0.5)");
        }
        if !(self.density_kg_m3.is_finite() && self.density_kg_m3 > 0.0) {
            return bad("density_kg_m3 must be > 0");
        }
        if !(self.friction.is_finite() && self.friction >= 0.0) {
            return bad("friction must be >= 0");
        }
        if !(0.0..=1.0).contains(&self.restitution) {
            return bad("restitution must be in [0, 1]");
        }
        if !(self.angular_damping.is_finite() && self.angular_damping >= 0.0) {
            return bad("angular_damping must be >= 0");
        }
        if !(self.rolling_friction.is_finite() && (0.0..=1.0).contains(&self.rolling_friction)) {
            return bad("rolling_friction must be in [0, 1]");
        }
        if let Some(r) = self.rolling_stiffness {
            if !(r.is_finite() && r > 0.0 && r <= 1.0) {
                return bad("rolling_stiffness must be in (0, 1]");
            }
        }
        if let Some(z) = self.rolling_damping {
            if !(z.is_finite() && (0.0..=2.0).contains(&z)) {
                return bad("rolling_damping must be in [0, 2]");
            }
        }
        if self.rolling_friction == 0.0 && (self.rolling_stiffness.is_some() || self.rolling_damping.is_some()) {
            return bad("rolling_stiffness and rolling_damping shape the rolling friction: set rolling_friction > 0");
        }
        match self.shape {
            GrainShape::Sphere => {}
            GrainShape::Clump { aspect } => {
                if !(aspect.is_finite() && (1.0..=3.0).contains(&aspect)) {
                    return bad("clump aspect must be in [1, 3]");
                }
            }
            GrainShape::Angular { min_spheres, max_spheres, roundness, core } => {
                if !(2 <= min_spheres && min_spheres <= max_spheres && max_spheres <= 6) {
                    return bad("angular grains need 2 <= min_spheres <= max_spheres <= 6");
                }
                if !(roundness.is_finite() && (0.4..=0.9).contains(&roundness)) {
                    return bad("angular roundness must be in [0.4, 0.9]");
                }
                if !(core == 0.0 || (core.is_finite() && core > 1.0 - 2.0 * roundness && core <= 0.9)) {
                    return bad("angular core must be 0 or in (1 - 2 roundness, 0.9], so that every lobe overlaps it");
                }
            }
        }
        Ok(())
    }

    /// The grain shapes of this material at unit size: one for spheres and two-sphere clumps,
    /// [`SHAPE_LIBRARY_SIZE`] random clumps for angular grains. Deterministic: the same
    /// material always gives the same shapes (a fixed seed, not the bed's).
    pub fn shapes(&self) -> Vec<ClumpShape> {
        match self.shape {
            GrainShape::Sphere => vec![ClumpShape { balls: vec![([0.0; 3], 0.5)], volume: std::f64::consts::PI / 6.0 }],
            GrainShape::Clump { aspect } => {
                let s = (aspect - 1.0) / 2.0;
                vec![ClumpShape {
                    balls: vec![([-s, 0.0, 0.0], 0.5), ([s, 0.0, 0.0], 0.5)],
                    volume: self.grain_volume(1.0),
                }]
            }
            GrainShape::Angular { min_spheres, max_spheres, roundness, core } => {
                let mut rng = SplitMix64::new(0x5EED_C1A5, 3);
                (0..SHAPE_LIBRARY_SIZE)
                    .map(|_| {
                        let k = min_spheres + (rng.next_u64() % (max_spheres - min_spheres + 1) as u64) as u32;
                        angular_clump(&mut rng, k as usize, roundness, core)
                    })
                    .collect()
            }
        }
    }

    /// Mean solid volume of a grain of diameter `d`, m^3 (over the shapes for angular grains).
    pub fn grain_volume(&self, d: f64) -> f64 {
        let ball = std::f64::consts::PI / 6.0 * d * d * d;
        match self.shape {
            GrainShape::Sphere => ball,
            GrainShape::Angular { .. } => {
                let shapes = self.shapes();
                shapes.iter().map(|s| s.volume).sum::<f64>() / shapes.len() as f64 * d * d * d
            }
            GrainShape::Clump { aspect } => {
                // Two balls of radius r whose centres are s apart: 2 V - lens (s < 2r).
                let r = d / 2.0;
                let s = (aspect - 1.0) * d;
                let lens = std::f64::consts::PI * (4.0 * r + s) * (2.0 * r - s).powi(2) / 12.0;
                2.0 * ball - lens
            }
        }
    }

    /// Solid volume of each of `grains`, m^3 (its shape's volume at its size).
    pub fn grain_volumes(&self, grains: &[crate::Grain]) -> Vec<f64> {
        let shapes = self.shapes();
        grains
            .iter()
            .map(|g| shapes[(g.shape as usize).min(shapes.len() - 1)].volume * (g.diameter as f64).powi(3))
            .collect()
    }

    /// Largest extent of a grain of diameter `d`, m.
    pub fn grain_length(&self, d: f64) -> f64 {
        match self.shape {
            GrainShape::Sphere => d,
            GrainShape::Clump { aspect } => aspect * d,
            GrainShape::Angular { .. } => d,
        }
    }
}

/// A random clump of `k` spheres of diameter `roundness` whose centres lie (1 - roundness) / 2
/// from the origin in directions at least 60° apart (drawn by rejection; the last draw is kept
/// after 1000 tries), recentred on the centroid of the sphere centres, and scaled back into the
/// unit sphere if recentring pushed a lobe out; if `core` > 0, with a sphere of diameter `core`
/// (or larger, so that it overlaps every lobe) at that centroid. Its volume is a Monte Carlo
/// estimate over 20 000 points (0.4 % standard error).
fn angular_clump(rng: &mut SplitMix64, k: usize, roundness: f64, core: f64) -> ClumpShape {
    let r = roundness / 2.0;
    let reach = 0.5 - r;
    let unit = |rng: &mut SplitMix64| loop {
        let v = [rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)];
        let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        if n > 1e-3 && n <= 1.0 {
            return [v[0] / n, v[1] / n, v[2] / n];
        }
    };
    let min_cos = 0.5; // 60°
    let mut dirs: Vec<[f64; 3]> = Vec::new();
    for _ in 0..1000 {
        dirs = (0..k).map(|_| unit(rng)).collect();
        let spread = (0..k).all(|i| {
            (i + 1..k).all(|j| dirs[i][0] * dirs[j][0] + dirs[i][1] * dirs[j][1] + dirs[i][2] * dirs[j][2] < min_cos)
        });
        if spread {
            break;
        }
    }
    let mut centres: Vec<[f64; 3]> = dirs.iter().map(|u| [u[0] * reach, u[1] * reach, u[2] * reach]).collect();
    let mut c = [0.0; 3];
    for p in &centres {
        for a in 0..3 {
            c[a] += p[a] / k as f64;
        }
    }
    for p in &mut centres {
        for a in 0..3 {
            p[a] -= c[a];
        }
    }
    // Recentring may push a sphere past the unit grain's bounding sphere: scale back into it.
    let norm = |p: &[f64; 3]| (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
    let bound = centres.iter().map(|p| norm(p) + r).fold(0.0, f64::max);
    let s = if bound > 0.5 { 0.5 / bound } else { 1.0 };
    let mut balls: Vec<([f64; 3], f64)> =
        centres.into_iter().map(|p| ([p[0] * s, p[1] * s, p[2] * s], r * s)).collect();
    if core > 0.0 {
        // Recentring can move a lobe farther out than (1 - roundness) / 2: the core then grows
        // until it overlaps that lobe by a tenth of the lobe's radius too.
        let far = balls.iter().map(|(p, _)| norm(p)).fold(0.0, f64::max);
        balls.push(([0.0; 3], (core / 2.0 * s).max(far - 0.9 * r * s)));
    }
    let n = 20_000;
    let inside = (0..n)
        .filter(|_| {
            let q = [rng.range(-0.5, 0.5), rng.range(-0.5, 0.5), rng.range(-0.5, 0.5)];
            balls.iter().any(|(p, r)| (q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2) + (q[2] - p[2]).powi(2) <= r * r)
        })
        .count();
    ClumpShape { balls, volume: inside as f64 / n as f64 }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_are_valid_and_unknown_is_an_error() {
        for name in Material::PRESETS {
            Material::preset(name).unwrap().validate().unwrap();
        }
        assert!(matches!(Material::preset("gravel"), Err(TestbedError::UnknownMaterial { .. })));
    }

    #[test]
    fn angular_shapes_are_seeded_fit_their_size_and_have_plausible_volumes() {
        let m = Material::preset("sand").unwrap();
        let shapes = m.shapes();
        assert_eq!(shapes.len(), SHAPE_LIBRARY_SIZE);
        assert_eq!(shapes, m.shapes(), "the library is the same every time");
        let GrainShape::Angular { min_spheres, max_spheres, .. } = m.shape else { panic!("sand is angular") };
        let mut counts = std::collections::BTreeSet::new();
        for s in &shapes {
            counts.insert(s.balls.len());
            assert!((min_spheres as usize..=max_spheres as usize).contains(&s.balls.len()));
            for (p, r) in &s.balls {
                let reach = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt() + r;
                assert!(reach <= 0.5 + 1e-9, "a sphere reaches {reach} > 0.5");
            }
            // The union is at least the largest ball and at most their sum, and well below a
            // sphere of the grain's size (lobed, not round).
            let ball = |r: f64| 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
            let largest = s.balls.iter().map(|(_, r)| ball(*r)).fold(0.0, f64::max);
            let sum: f64 = s.balls.iter().map(|(_, r)| ball(*r)).sum();
            assert!(s.volume > 0.95 * largest && s.volume < sum, "{} vs {largest}, {sum}", s.volume);
            assert!(s.volume < 0.8 * ball(0.5));
        }
        assert!(counts.len() > 1, "both 3- and 4-sphere clumps are drawn: {counts:?}");
        // Distinct shapes.
        assert!(shapes.windows(2).all(|w| w[0] != w[1]));
        let bad = Material {
            shape: GrainShape::Angular { min_spheres: 1, max_spheres: 4, roundness: 0.5, core: 0.0 },
            ..m.clone()
        };
        assert!(bad.validate().is_err());
        let bad =
            Material { shape: GrainShape::Angular { min_spheres: 2, max_spheres: 4, roundness: 0.2, core: 0.0 }, ..m };
        assert!(bad.validate().is_err());
    }

    #[test]
    fn a_core_joins_lobes_that_stand_apart() {
        let sand = Material::preset("sand").unwrap();
        let lobed = |core: f64| Material {
            shape: GrainShape::Angular { min_spheres: 2, max_spheres: 3, roundness: 0.4, core },
            ..sand.clone()
        };
        let touch = |a: &([f64; 3], f64), b: &([f64; 3], f64)| {
            let d = ((a.0[0] - b.0[0]).powi(2) + (a.0[1] - b.0[1]).powi(2) + (a.0[2] - b.0[2]).powi(2)).sqrt();
            d < a.1 + b.1
        };
        // Without a core, lobes 0.4 wide whose directions are far apart do not touch: some
        // clumps of the library are two or three loose balls.
        let loose =
            lobed(0.0).shapes().iter().filter(|s| s.balls.iter().skip(1).any(|b| !touch(&s.balls[0], b))).count();
        assert!(loose > 0, "roundness 0.4 leaves some lobes apart");
        // With one, every lobe overlaps the central sphere, which is the last ball, at the
        // clump's centre, and every clump still fits the grain's size.
        let m = lobed(0.25);
        m.validate().unwrap();
        for s in m.shapes() {
            let (core, lobes) = s.balls.split_last().unwrap();
            assert_eq!(core.0, [0.0; 3]);
            assert!(lobes.iter().all(|b| touch(core, b)), "a lobe is off the core: {:?}", s.balls);
            for (p, r) in &s.balls {
                assert!((p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt() + r <= 0.5 + 1e-9);
            }
        }
        // The lobes are the same with and without the core: only the central sphere is added.
        for (a, b) in lobed(0.0).shapes().iter().zip(&m.shapes()) {
            assert_eq!(a.balls[..], b.balls[..b.balls.len() - 1]);
            assert!(b.volume >= a.volume);
        }
        // A core too small to reach the lobes, or too large, is refused.
        assert!(lobed(0.19).validate().is_err());
        assert!(lobed(0.95).validate().is_err());
        assert!(lobed(f64::NAN).validate().is_err());
    }

    #[test]
    fn clump_volume_is_between_one_and_two_balls() {
        let m = Material::preset("cassia_seed").unwrap();
        let d = m.grain_diameter_m;
        let one = std::f64::consts::PI / 6.0 * d.powi(3);
        let v = m.grain_volume(d);
        assert!(v > one && v < 2.0 * one, "{v} vs {one}");
        // aspect 1: the two balls coincide.
        let m1 = Material { shape: GrainShape::Clump { aspect: 1.0 }, ..m };
        assert!((m1.grain_volume(d) - one).abs() < 1e-15);
    }
}
