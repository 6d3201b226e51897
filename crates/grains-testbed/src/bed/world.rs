//! The Rapier world of a bed: engine settings, the box, the buried objects and the grains.

use rapier3d::prelude::*;

use super::{BedSpec, Grain};
use crate::material::{ClumpShape, Material};
use crate::object::{ObjectShape, PlacedObject};

/// Rapier's state, bundled.
pub(super) struct World {
    pub(super) w: PhysicsWorld,
    /// The material's grain shapes at unit size ([`Material::shapes`]).
    shapes: Vec<ClumpShape>,
    /// The process whose thread pool the world steps on, and that pool.
    #[cfg(feature = "parallel")]
    pid: u32,
    #[cfg(feature = "parallel")]
    pool: Option<std::sync::Arc<rayon::ThreadPool>>,
}

pub(super) fn v3(x: f64, y: f64, z: f64) -> Vector {
    Vector::new(x as f32, y as f32, z as f32)
}

impl World {
    /// A world stepping `dt_s` with `substeps` solver substeps, predicting contacts
    /// `prediction` grain diameters ahead.
    pub(super) fn new(spec: &BedSpec, dt_s: f64, substeps: usize, prediction: f64) -> World {
        let mut w = PhysicsWorld::new();
        w.gravity = Vector::new(0.0, 0.0, -9.81);
        let p = &mut w.integration_parameters;
        p.dt = dt_s as Real;
        p.num_solver_iterations = substeps;
        p.normalized_prediction_distance = prediction as Real;
        p.length_unit = spec.material.grain_diameter_m as Real;
        p.contact_softness.natural_frequency = spec.sim.contact_hz as Real;
        p.static_contact_softness.natural_frequency = spec.sim.static_contact_hz as Real;
        p.contact_softness.damping_ratio = spec.sim.contact_damping_ratio as Real;
        p.static_contact_softness.damping_ratio = spec.sim.contact_damping_ratio as Real;
        // Rapier's cap is in length units per second.
        p.normalized_max_corrective_velocity =
            (spec.sim.max_corrective_velocity_m_s / spec.material.grain_diameter_m) as Real;
        // One Coulomb cone per contact point: the per-point tangent impulses are then written
        // back, which the virtual F/T sensor reads (the simplified model keeps only one per
        // manifold and does not report it).
        p.friction_model = FrictionModel::Coulomb;
        #[cfg(feature = "parallel")]
        let pool = crate::threads::pool();
        #[cfg(feature = "parallel")]
        if let Some(pool) = &pool {
            w.set_thread_pool(Some(pool.clone()));
        }
        World {
            w,
            shapes: spec.material.shapes(),
            #[cfg(feature = "parallel")]
            pid: std::process::id(),
            #[cfg(feature = "parallel")]
            pool,
        }
    }

    /// One physics step. In the child of a fork the world first moves to that process's
    /// pool: the parent's pool threads were not forked, and a step on its pool would wait for
    /// them for ever.
    pub(super) fn step(&mut self) {
        #[cfg(feature = "parallel")]
        if std::process::id() != self.pid {
            // Dropping the parent's pool here could wait for its threads: leak it instead.
            std::mem::forget(self.pool.take());
            self.pool = crate::threads::pool();
            self.w.set_thread_pool(self.pool.clone());
            self.pid = std::process::id();
        }
        self.w.step();
    }

    /// The floor and four walls, fixed.
    pub(super) fn add_box(&mut self, spec: &BedSpec, wall_height: f64) {
        let [lx, ly, _] = spec.size_m;
        let lz = wall_height;
        let t = 0.01; // wall half-thickness
        let fr: Real = 0.5;
        let parts = [
            ([lx / 2.0, ly / 2.0, -t], [lx / 2.0 + 2.0 * t, ly / 2.0 + 2.0 * t, t]),
            ([-t, ly / 2.0, lz / 2.0], [t, ly / 2.0 + 2.0 * t, lz / 2.0]),
            ([lx + t, ly / 2.0, lz / 2.0], [t, ly / 2.0 + 2.0 * t, lz / 2.0]),
            ([lx / 2.0, -t, lz / 2.0], [lx / 2.0 + 2.0 * t, t, lz / 2.0]),
            ([lx / 2.0, ly + t, lz / 2.0], [lx / 2.0 + 2.0 * t, t, lz / 2.0]),
        ];
        self.add_fixed_boxes(&parts, fr);
    }

    /// One fixed body of boxes (centre, half-extents), all of friction `friction`; returns it.
    pub(super) fn add_fixed_boxes(&mut self, parts: &[([f64; 3], [f64; 3])], friction: Real) -> RigidBodyHandle {
        let body = self.w.insert_body(RigidBodyBuilder::fixed());
        for (c, h) in parts {
            let col = ColliderBuilder::cuboid(h[0] as Real, h[1] as Real, h[2] as Real)
                .translation(v3(c[0], c[1], c[2]))
                .friction(friction);
            self.w.insert_collider(col, Some(body));
        }
        body
    }

    /// The buried objects; returns their bodies (in order).
    pub(super) fn add_objects(&mut self, objects: &[PlacedObject]) -> Vec<RigidBodyHandle> {
        let mut out = Vec::new();
        for o in objects {
            let c = o.spec.shape.center_xy();
            let zc = 0.5 * (o.z_bottom_m + o.z_top_m);
            let half_h = 0.5 * (o.z_top_m - o.z_bottom_m);
            let rb = match o.spec.density_kg_m3 {
                None => RigidBodyBuilder::fixed(),
                Some(_) => RigidBodyBuilder::dynamic().can_sleep(false),
            };
            let (rb, col) = match &o.spec.shape {
                ObjectShape::Cylinder { radius_m, .. } => (
                    rb.translation(v3(c[0], c[1], zc)),
                    ColliderBuilder::cylinder(half_h as Real, *radius_m as Real)
                        .rotation(Vector::X * std::f32::consts::FRAC_PI_2),
                ),
                ObjectShape::Box { size_m, yaw_rad, .. } => (
                    rb.translation(v3(c[0], c[1], zc)).rotation(Vector::Z * (*yaw_rad as Real)),
                    ColliderBuilder::cuboid(
                        (size_m[0] / 2.0) as Real,
                        (size_m[1] / 2.0) as Real,
                        (size_m[2] / 2.0) as Real,
                    ),
                ),
                ObjectShape::Sphere { radius_m, .. } => {
                    (rb.translation(v3(c[0], c[1], zc)), ColliderBuilder::ball(*radius_m as Real))
                }
            };
            let col = col.friction(0.5).density(o.spec.density_kg_m3.unwrap_or(1000.0) as Real);
            let (h, _) = self.w.insert(rb, col);
            out.push(h);
        }
        out
    }

    /// The colliders of a grain of size `d` and shape `shape`: one ball per sphere of the clump,
    /// each attached to the grain's body (Rapier's ball–ball contacts are its fastest; a compound
    /// shape costs a tree walk per pair), with the density scaled so that the clump weighs its
    /// solid volume (the union of the balls) times the material's density, not the sum of the
    /// overlapping balls.
    fn grain_colliders(&self, material: &Material, d: f32, shape: u16) -> Vec<ColliderBuilder> {
        let c = &self.shapes[(shape as usize).min(self.shapes.len() - 1)];
        let balls: f64 = c.balls.iter().map(|(_, r)| 4.0 / 3.0 * std::f64::consts::PI * r.powi(3)).sum();
        let density = material.density_kg_m3 * c.volume / balls;
        c.balls
            .iter()
            .map(|(p, r)| {
                ColliderBuilder::ball(*r as Real * d)
                    .translation(v3(p[0] * d as f64, p[1] * d as f64, p[2] * d as f64))
                    .density(density as Real)
                    .friction(material.friction as Real)
                    .restitution(material.restitution as Real)
            })
            .collect()
    }

    pub(super) fn add_grain(&mut self, material: &Material, g: &Grain, dynamic: bool) -> RigidBodyHandle {
        let rot = Rotation::from_xyzw(g.rotation[0], g.rotation[1], g.rotation[2], g.rotation[3]);
        let pose = Pose::from_parts(Vector::from(g.position), rot);
        let rb = if dynamic { RigidBodyBuilder::dynamic() } else { RigidBodyBuilder::fixed() }
            .pose(pose)
            .angular_damping(material.angular_damping as Real);
        let h = self.w.insert_body(rb);
        for col in self.grain_colliders(material, g.diameter, g.shape) {
            self.w.insert_collider(col, Some(h));
        }
        h
    }
}

/// The grain `g` at the pose of its body `rb`.
pub(super) fn grain_of(rb: &RigidBody, g: &Grain) -> Grain {
    let p = rb.translation();
    let q = rb.rotation();
    Grain { position: [p.x, p.y, p.z], rotation: [q.x, q.y, q.z, q.w], ..*g }
}
