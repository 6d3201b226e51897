//! Material presets for the paper's four granules (Sec. *Proximity Sensing in Various GMs*).
//!
//! Rapier has no rolling resistance: `angular_damping` stands in for it (DESIGN.md, "The test
//! bed"). Sizes marked *coarse-grained* are scaled up from the real granule so that the bed
//! holds thousands rather than millions of grains; `coarse_grain_factor` says by how much.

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
}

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
    /// Grain shape.
    pub shape: GrainShape,
    /// Simulated size over the real granule's size (1 = true size).
    pub coarse_grain_factor: f64,
}

impl Material {
    /// The names of the presets, in the paper's order.
    pub const PRESETS: [&'static str; 4] = ["sand", "cat_litter", "cassia_seed", "soybean"];

    /// A preset by name.
    ///
    /// * `sand`: silica, real diameter 0.5–1.6 mm (median ≈ 1 mm). **Coarse-grained ×5**: the
    ///   bed simulates 5 mm grains (±15 %). Rough and angular: friction 0.6, strong angular
    ///   damping. Density 2650 kg/m³ (quartz).
    /// * `cat_litter`: clay granules, real 3–4 mm. **Coarse-grained ×1.6**: 5.5 mm (±15 %). Very
    ///   rough: friction 0.7, strong angular damping. Density 1200 kg/m³ (porous clay).
    /// * `cassia_seed`: real 3.5 mm × 2.5 mm, smooth, elongated. **Coarse-grained ×1.6**: a
    ///   clump of two 4 mm spheres, 5.6 mm long (aspect 1.4). Smooth: friction 0.3, weak angular
    ///   damping. Density 1300 kg/m³.
    /// * `soybean`: real 6.5 mm, smooth and round, **true size** (factor 1): 6.5 mm (±8 %),
    ///   friction 0.25, weak angular damping. Density 1200 kg/m³.
    pub fn preset(name: &str) -> Result<Material, TestbedError> {
        let m = match name {
            "sand" => Material {
                name: name.into(),
                grain_diameter_m: 0.005,
                diameter_spread: 0.15,
                density_kg_m3: 2650.0,
                friction: 0.6,
                restitution: 0.1,
                angular_damping: 5.0,
                shape: GrainShape::Sphere,
                coarse_grain_factor: 5.0,
            },
            "cat_litter" => Material {
                name: name.into(),
                grain_diameter_m: 0.0055,
                diameter_spread: 0.15,
                density_kg_m3: 1200.0,
                friction: 0.7,
                restitution: 0.1,
                angular_damping: 5.0,
                shape: GrainShape::Sphere,
                coarse_grain_factor: 1.6,
            },
            "cassia_seed" => Material {
                name: name.into(),
                grain_diameter_m: 0.004,
                diameter_spread: 0.08,
                density_kg_m3: 1300.0,
                friction: 0.3,
                restitution: 0.1,
                angular_damping: 1.0,
                shape: GrainShape::Clump { aspect: 1.4 },
                coarse_grain_factor: 1.6,
            },
            "soybean" => Material {
                name: name.into(),
                grain_diameter_m: 0.0065,
                diameter_spread: 0.08,
                density_kg_m3: 1200.0,
                friction: 0.25,
                restitution: 0.1,
                angular_damping: 0.5,
                shape: GrainShape::Sphere,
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
        if let GrainShape::Clump { aspect } = self.shape {
            if !(aspect.is_finite() && (1.0..=3.0).contains(&aspect)) {
                return bad("clump aspect must be in [1, 3]");
            }
        }
        Ok(())
    }

    /// Solid volume of a grain of diameter `d`, m^3.
    pub fn grain_volume(&self, d: f64) -> f64 {
        let ball = std::f64::consts::PI / 6.0 * d * d * d;
        match self.shape {
            GrainShape::Sphere => ball,
            GrainShape::Clump { aspect } => {
                // Two balls of radius r whose centres are s apart: 2 V - lens (s < 2r).
                let r = d / 2.0;
                let s = (aspect - 1.0) * d;
                let lens = std::f64::consts::PI * (4.0 * r + s) * (2.0 * r - s).powi(2) / 12.0;
                2.0 * ball - lens
            }
        }
    }

    /// Largest extent of a grain of diameter `d`, m.
    pub fn grain_length(&self, d: f64) -> f64 {
        match self.shape {
            GrainShape::Sphere => d,
            GrainShape::Clump { aspect } => aspect * d,
        }
    }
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
