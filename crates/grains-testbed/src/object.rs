//! Buried objects and the ground truth: the horizontal gap between the probe and an object.
//!
//! Depths are measured down from the nominal surface (the bed's fill height); positions are bed coordinates
//! (x, y from the corner, z up from the floor).

use crate::TestbedError;

/// The shape and placement of a buried object, before the bed knows its surface height.
#[derive(Clone, Debug, PartialEq)]
pub enum ObjectShape {
    /// A vertical cylinder (the paper's wooden cylinder). `height_m = None`: down to the floor.
    Cylinder {
        /// Axis position, m.
        center_xy_m: [f64; 2],
        /// Radius, m.
        radius_m: f64,
        /// Depth of its top face below the granular surface, m.
        top_depth_m: f64,
        /// Height, m; `None` reaches the floor.
        height_m: Option<f64>,
    },
    /// A box with vertical sides, turned by `yaw_rad` about the vertical.
    Box {
        /// Centre of its footprint, m.
        center_xy_m: [f64; 2],
        /// Full sizes (x, y, z) before the yaw, m.
        size_m: [f64; 3],
        /// Depth of its top face below the surface, m.
        top_depth_m: f64,
        /// Rotation about z, radians.
        yaw_rad: f64,
    },
    /// A sphere.
    Sphere {
        /// Centre position in plan, m.
        center_xy_m: [f64; 2],
        /// Radius, m.
        radius_m: f64,
        /// Depth of its top point below the surface, m.
        top_depth_m: f64,
    },
}

/// An object and how it moves.
#[derive(Clone, Debug, PartialEq)]
pub struct ObjectSpec {
    /// Shape and placement.
    pub shape: ObjectShape,
    /// `None`: fixed (anchored). `Some(rho)`: a dynamic body of density rho, kg/m^3.
    pub density_kg_m3: Option<f64>,
}

/// An object placed in the bed: its vertical extent resolved against the surface.
#[derive(Clone, Debug, PartialEq)]
pub struct PlacedObject {
    /// The spec it came from.
    pub spec: ObjectSpec,
    /// z of its lowest point, m.
    pub z_bottom_m: f64,
    /// z of its highest point, m.
    pub z_top_m: f64,
}

fn finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

impl ObjectShape {
    /// Plan-view centre.
    pub fn center_xy(&self) -> [f64; 2] {
        match self {
            ObjectShape::Cylinder { center_xy_m, .. }
            | ObjectShape::Box { center_xy_m, .. }
            | ObjectShape::Sphere { center_xy_m, .. } => *center_xy_m,
        }
    }

    /// Half-extent of the plan-view bounding box (x, y).
    pub fn half_extent_xy(&self) -> [f64; 2] {
        match self {
            ObjectShape::Cylinder { radius_m, .. } | ObjectShape::Sphere { radius_m, .. } => [*radius_m, *radius_m],
            ObjectShape::Box { size_m, yaw_rad, .. } => {
                let (s, c) = yaw_rad.sin_cos();
                let (hx, hy) = (size_m[0] / 2.0, size_m[1] / 2.0);
                [(c * hx).abs() + (s * hy).abs(), (s * hx).abs() + (c * hy).abs()]
            }
        }
    }

    fn top_depth(&self) -> f64 {
        match self {
            ObjectShape::Cylinder { top_depth_m, .. }
            | ObjectShape::Box { top_depth_m, .. }
            | ObjectShape::Sphere { top_depth_m, .. } => *top_depth_m,
        }
    }

    /// Checks sizes and that the object lies inside a bed of `size_m` filled to `fill_m`.
    /// `index` names the object in the error.
    pub fn validate(&self, index: usize, size_m: [f64; 3], fill_m: f64) -> Result<(), TestbedError> {
        let bad = |what: String| Err(TestbedError::InvalidObject { index, what });
        let ok_sizes = match self {
            ObjectShape::Cylinder { center_xy_m, radius_m, top_depth_m, height_m } => {
                finite(center_xy_m)
                    && finite(&[*radius_m, *top_depth_m])
                    && *radius_m > 0.0
                    && height_m.is_none_or(|h| h.is_finite() && h > 0.0)
            }
            ObjectShape::Box { center_xy_m, size_m, top_depth_m, yaw_rad } => {
                finite(center_xy_m)
                    && finite(size_m)
                    && finite(&[*top_depth_m, *yaw_rad])
                    && size_m.iter().all(|s| *s > 0.0)
            }
            ObjectShape::Sphere { center_xy_m, radius_m, top_depth_m } => {
                finite(center_xy_m) && finite(&[*radius_m, *top_depth_m]) && *radius_m > 0.0
            }
        };
        if !ok_sizes {
            return bad("sizes must be finite and > 0".into());
        }
        if self.top_depth() < 0.0 {
            return bad(format!("top_depth_m = {} is above the surface; it must be >= 0", self.top_depth()));
        }
        let c = self.center_xy();
        let h = self.half_extent_xy();
        if c[0] - h[0] < 0.0 || c[0] + h[0] > size_m[0] || c[1] - h[1] < 0.0 || c[1] + h[1] > size_m[1] {
            return bad(format!(
                "its footprint x in [{:.4}, {:.4}], y in [{:.4}, {:.4}] m lies outside the bed \
                 x in [0, {}], y in [0, {}] m; move it inside or enlarge size_m",
                c[0] - h[0],
                c[0] + h[0],
                c[1] - h[1],
                c[1] + h[1],
                size_m[0],
                size_m[1]
            ));
        }
        let (zb, _) = self.z_range(fill_m);
        if zb < -1e-12 {
            return bad(format!("it reaches {:.4} m below the floor; make it shallower or smaller", -zb));
        }
        Ok(())
    }

    /// (z_bottom, z_top) for a surface at `surface_m`.
    pub fn z_range(&self, surface_m: f64) -> (f64, f64) {
        let top = surface_m - self.top_depth();
        match self {
            ObjectShape::Cylinder { height_m, .. } => match height_m {
                Some(h) => (top - h, top),
                None => (0.0, top),
            },
            ObjectShape::Box { size_m, .. } => (top - size_m[2], top),
            ObjectShape::Sphere { radius_m, .. } => (top - 2.0 * radius_m, top),
        }
    }

    /// Solid volume, m^3, for a surface at `surface_m`.
    pub fn volume(&self, surface_m: f64) -> f64 {
        let (zb, zt) = self.z_range(surface_m);
        match self {
            ObjectShape::Cylinder { radius_m, .. } => std::f64::consts::PI * radius_m.powi(2) * (zt - zb),
            ObjectShape::Box { size_m, .. } => size_m[0] * size_m[1] * size_m[2],
            ObjectShape::Sphere { radius_m, .. } => 4.0 / 3.0 * std::f64::consts::PI * radius_m.powi(3),
        }
    }
}

impl PlacedObject {
    /// Resolves `spec` against the surface height.
    pub fn new(spec: ObjectSpec, surface_m: f64) -> Self {
        let (z_bottom_m, z_top_m) = spec.shape.z_range(surface_m);
        PlacedObject { spec, z_bottom_m, z_top_m }
    }

    /// Signed horizontal distance from the point `p` (in plan) to the object's cross-section,
    /// taken at the height in [z_lo, z_hi] where the cross-section comes closest, with the
    /// object's centre at `center` (its current position). Negative inside.
    /// `None` when the object does not overlap [z_lo, z_hi] vertically.
    pub fn horizontal_distance(&self, p: [f64; 2], center: [f64; 2], z_lo: f64, z_hi: f64) -> Option<f64> {
        let lo = z_lo.max(self.z_bottom_m);
        let hi = z_hi.min(self.z_top_m);
        if lo > hi {
            return None;
        }
        let dx = p[0] - center[0];
        let dy = p[1] - center[1];
        Some(match &self.spec.shape {
            ObjectShape::Cylinder { radius_m, .. } => dx.hypot(dy) - radius_m,
            ObjectShape::Box { size_m, yaw_rad, .. } => {
                // Into the box frame, then the signed distance to a rectangle.
                let (s, c) = yaw_rad.sin_cos();
                let lx = c * dx + s * dy;
                let ly = -s * dx + c * dy;
                let qx = lx.abs() - size_m[0] / 2.0;
                let qy = ly.abs() - size_m[1] / 2.0;
                let outside = qx.max(0.0).hypot(qy.max(0.0));
                outside + qx.max(qy).min(0.0)
            }
            ObjectShape::Sphere { radius_m, .. } => {
                // The widest cross-section in [lo, hi] is the one nearest the centre height.
                let zc = (self.z_bottom_m + self.z_top_m) / 2.0;
                let z = zc.clamp(lo, hi);
                let r2 = (radius_m * radius_m - (z - zc).powi(2)).max(0.0);
                dx.hypot(dy) - r2.sqrt()
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn placed(shape: ObjectShape) -> PlacedObject {
        PlacedObject::new(ObjectSpec { shape, density_kg_m3: None }, 0.06)
    }

    #[test]
    fn cylinder_gap_and_vertical_range() {
        let o = placed(ObjectShape::Cylinder {
            center_xy_m: [0.1, 0.05],
            radius_m: 0.02,
            top_depth_m: 0.01,
            height_m: None,
        });
        assert!(o.z_bottom_m == 0.0 && (o.z_top_m - 0.05).abs() < 1e-12);
        let d = o.horizontal_distance([0.15, 0.05], [0.1, 0.05], 0.02, 0.16).unwrap();
        assert!((d - 0.03).abs() < 1e-12);
        // Inside: negative.
        let d = o.horizontal_distance([0.11, 0.05], [0.1, 0.05], 0.02, 0.16).unwrap();
        assert!((d + 0.01).abs() < 1e-12);
        // Probe entirely above the object: no vertical overlap.
        assert!(o.horizontal_distance([0.15, 0.05], [0.1, 0.05], 0.055, 0.2).is_none());
    }

    #[test]
    fn box_gap_with_yaw() {
        let o = placed(ObjectShape::Box {
            center_xy_m: [0.0, 0.0],
            size_m: [0.04, 0.02, 0.02],
            top_depth_m: 0.01,
            yaw_rad: std::f64::consts::FRAC_PI_2,
        });
        // After a quarter turn the long side runs along y.
        let d = o.horizontal_distance([0.05, 0.0], [0.0, 0.0], 0.0, 1.0).unwrap();
        assert!((d - 0.04).abs() < 1e-12, "{d}");
        let d = o.horizontal_distance([0.0, 0.05], [0.0, 0.0], 0.0, 1.0).unwrap();
        assert!((d - 0.03).abs() < 1e-12, "{d}");
        // Corner: Euclidean distance to the corner (0.01, 0.02).
        let d = o.horizontal_distance([0.04, 0.06], [0.0, 0.0], 0.0, 1.0).unwrap();
        assert!((d - 0.05).abs() < 1e-12, "{d}");
        // Centre: minus the half short side.
        let d = o.horizontal_distance([0.0, 0.0], [0.0, 0.0], 0.0, 1.0).unwrap();
        assert!((d + 0.01).abs() < 1e-12, "{d}");
        let h = o.spec.shape.half_extent_xy();
        assert!((h[0] - 0.01).abs() < 1e-12 && (h[1] - 0.02).abs() < 1e-12);
    }

    #[test]
    fn sphere_gap_uses_widest_section_in_range() {
        let o = placed(ObjectShape::Sphere { center_xy_m: [0.0, 0.0], radius_m: 0.02, top_depth_m: 0.01 });
        // Surface 0.06: top 0.05, centre 0.03, bottom 0.01.
        assert!((o.z_top_m - 0.05).abs() < 1e-12 && (o.z_bottom_m - 0.01).abs() < 1e-12);
        let d = o.horizontal_distance([0.05, 0.0], [0.0, 0.0], 0.0, 1.0).unwrap();
        assert!((d - 0.03).abs() < 1e-12);
        // A probe whose tip is at 0.04 sees the section at 0.04: radius sqrt(0.02^2 - 0.01^2).
        let d = o.horizontal_distance([0.05, 0.0], [0.0, 0.0], 0.04, 0.2).unwrap();
        assert!((d - (0.05 - (0.0003f64).sqrt())).abs() < 1e-12, "{d}");
    }

    #[test]
    fn validation_rejects_outside_and_too_deep() {
        let size = [0.2, 0.1, 0.1];
        let cyl = |x: f64, depth: f64, h: Option<f64>| ObjectShape::Cylinder {
            center_xy_m: [x, 0.05],
            radius_m: 0.02,
            top_depth_m: depth,
            height_m: h,
        };
        assert!(cyl(0.1, 0.01, None).validate(0, size, 0.06).is_ok());
        assert!(matches!(
            cyl(0.19, 0.01, None).validate(3, size, 0.06),
            Err(TestbedError::InvalidObject { index: 3, .. })
        ));
        assert!(cyl(0.1, 0.01, Some(0.06)).validate(0, size, 0.06).is_err());
        assert!(cyl(0.1, -0.01, None).validate(0, size, 0.06).is_err());
        assert!(cyl(f64::NAN, 0.01, None).validate(0, size, 0.06).is_err());
    }
}
