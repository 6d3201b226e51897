//! The Rapier world of a bed: engine settings, the box, the buried objects and the grains.

use std::collections::BTreeMap;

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
    /// Rolling friction coefficient (0: none) and its joints, one per touching body pair.
    rolling_friction: Real,
    /// The rolling springs' angular frequencies (rad/s) against a dynamic and a fixed body,
    /// and their damping ratio ([`rolling_omega`]).
    rolling_omega: [Real; 2],
    rolling_zeta: Real,
    rolling: BTreeMap<(u64, u64), Rolling>,
    rolling_tally: RollingTally,
}

/// How the rolling joints of a world held, counted over its steps: one count a joint a step,
/// read as each step begins (the joints the step before made or kept). A diagnostic of the
/// rolling model ([`World::update_rolling`]), not part of the physics.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RollingTally {
    /// Joint-steps counted: joints that held through a step and still touch.
    pub joint_steps: u64,
    /// Of those, the ones whose spring was stretched past its cap (the anchor slipped: the
    /// pair rolled plastically).
    pub slipping: u64,
    /// Of those, the ones whose motor ended the step's last substep at its torque cap on some
    /// axis (to 0.1 %): the spring and the damper together asked for more than μ_r R F_n.
    pub at_cap: u64,
}

/// The rolling-friction joint of a pair of touching bodies, and its spring's stiffness
/// (N m/rad) and damping (N m s/rad).
struct Rolling {
    joint: ImpulseJointHandle,
    stiffness: Real,
    damping: Real,
}

const ANG_AXES: [JointAxis; 3] = [JointAxis::AngX, JointAxis::AngY, JointAxis::AngZ];

/// The rolling spring's angular frequency over the contact's ([`rolling_omega`]).
pub(super) const ROLLING_OVER_CONTACT_FREQUENCY: f64 = 0.2;

/// The angular frequency (rad/s) of the rolling spring of a contact whose normal spring has
/// natural frequency `contact_hz`: `ratio` of it (the material's `rolling_stiffness`), by
/// default [`ROLLING_OVER_CONTACT_FREQUENCY`] (100 Hz at the default 500 Hz). Ai et al. (2011,
/// Powder Technol. 206, model C) take a stiffer spring, k_r = 2.25 μ_r² R² k_n, which for spheres is ω_r ≈ 2.37 μ_r ω_n (356 Hz at μ_r 0.3), but
/// with it a slumped sand column (μ_r 0.3, 6 × 8 × 6 cm, packing 0, the damper then on while
/// slipping too) was still moving at 3.6 mm/s after 2500 steps (30.5°), where at 100 Hz it came
/// to rest after 1199 steps (30.8°; with the damper off while slipping, as now: 724 steps,
/// 30.2°). The spring's stiffness sets how far a pair turns before it rolls plastically, the
/// cap the torque; but the slow drag depends on the stiffness and the damping too (sand, μ_r
/// 0.3, one packing, 4 cm deep: 1.97 N at MV 0.2 as here, 2.58 N without the damper, 2.10 N
/// without it at 0.5 × the contact frequency; at MV 0.7 2.87, 3.04 and 3.03 N): the rolling
/// model's parameters are not converged, which is why no preset uses it yet. The damper does
/// not weaken the slow drag by holding the joints at their cap: over the second half of that
/// drag 26 % of the joint-steps were at the cap with it and 23 % without ([`RollingTally`]).
pub(super) fn rolling_omega(contact_hz: f64, ratio: Option<f64>) -> f64 {
    ratio.unwrap_or(ROLLING_OVER_CONTACT_FREQUENCY) * 2.0 * std::f64::consts::PI * contact_hz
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
            rolling_friction: spec.material.rolling_friction as Real,
            rolling_omega: [spec.sim.contact_hz, spec.sim.static_contact_hz]
                .map(|hz| rolling_omega(hz, spec.material.rolling_stiffness) as Real),
            rolling_zeta: spec.material.rolling_damping.unwrap_or(spec.sim.contact_damping_ratio) as Real,
            rolling: BTreeMap::new(),
            rolling_tally: RollingTally::default(),
        }
    }

    /// One physics step, with the rolling friction of the last step's contacts. In the child
    /// of a fork the world first moves to that process's pool: the parent's pool threads were
    /// not forked, and a step on its pool would wait for them for ever. Worlds of one process
    /// step one at a time ([`crate::threads::step_lock`]).
    pub(super) fn step(&mut self) {
        #[cfg(feature = "parallel")]
        if std::process::id() != self.pid {
            // Dropping the parent's pool here could wait for its threads: leak it instead.
            std::mem::forget(self.pool.take());
            self.pool = crate::threads::pool();
            self.w.set_thread_pool(self.pool.clone());
            self.pid = std::process::id();
        }
        if self.rolling_friction > 0.0 {
            self.update_rolling();
        }
        #[cfg(feature = "parallel")]
        let _one_at_a_time = crate::threads::step_lock();
        self.w.step();
    }

    /// Rolling friction, which Rapier lacks, as an elastic-plastic spring-dashpot between
    /// each pair of touching bodies (at least one dynamic, neither kinematic: not the probe),
    /// in the manner of Ai et al. (2011)'s model C. Each pair gets a joint that locks nothing:
    /// three angular position motors pull the pair's relative orientation back to an anchor
    /// (spring and damper, [`rolling_omega`]), with a torque capped at μ_r R F_n (R the touching
    /// spheres' reduced radius, F_n the normal force of the last step). Once the spring is
    /// stretched past the cap, the anchor slips with the pair: the pair rolls on against a
    /// constant torque (the damper is off while it slips) and stores no more than the cap's
    /// worth of spring to push it back. The motors are solved in every substep with the
    /// contacts; twisting is resisted like rolling. Pairs that stopped touching lose their
    /// joint; a new contact starts with an unstretched spring.
    fn update_rolling(&mut self) {
        let dt = self.w.integration_parameters.dt;
        // A motor's impulse is its last substep's, bounded by the cap times the substep.
        let substep = dt / self.w.integration_parameters.num_solver_iterations.max(1) as Real;
        let mut want: BTreeMap<(u64, u64), (RigidBodyHandle, RigidBodyHandle, Real)> = BTreeMap::new();
        let key = |h: RigidBodyHandle| {
            let (i, g) = h.into_raw_parts();
            ((g as u64) << 32) | i as u64
        };
        for pair in self.w.narrow_phase.contact_pairs() {
            if !pair.has_any_active_contact() {
                continue;
            }
            let (Some(c1), Some(c2)) = (self.w.colliders.get(pair.collider1), self.w.colliders.get(pair.collider2))
            else {
                continue;
            };
            let (Some(b1), Some(b2)) = (c1.parent(), c2.parent()) else { continue };
            let (r1, r2) = (&self.w.bodies[b1], &self.w.bodies[b2]);
            if r1.is_kinematic() || r2.is_kinematic() || !(r1.is_dynamic() || r2.is_dynamic()) {
                continue;
            }
            let radius = |c: &Collider| c.shape().as_ball().map(|b| b.radius);
            let reduced = match (radius(c1), radius(c2)) {
                (Some(a), Some(b)) => a * b / (a + b),
                (Some(a), None) | (None, Some(a)) => a,
                (None, None) => continue,
            };
            let jn: Real = pair.manifolds().iter().flat_map(|m| m.points.iter()).map(|p| p.data.impulse).sum();
            if jn <= 0.0 {
                continue;
            }
            let torque = self.rolling_friction * reduced * jn / dt;
            let (k1, k2) = (key(b1), key(b2));
            let (k, a, b) = if k1 < k2 { ((k1, k2), b1, b2) } else { ((k2, k1), b2, b1) };
            want.entry(k).or_insert((a, b, 0.0)).2 += torque;
        }
        // Joints of pairs that no longer touch go first, then the rest are updated or made.
        let joints = &mut self.w.impulse_joints;
        self.rolling.retain(|k, r| {
            let touching = want.contains_key(k);
            if !touching {
                joints.remove(r.joint, false);
            }
            touching
        });
        let zeta = self.rolling_zeta;
        for (k, (a, b, torque)) in want {
            let (qa, qb) = (*self.w.bodies[a].rotation(), *self.w.bodies[b].rotation());
            if let Some(r) = self.rolling.get(&k) {
                if let Some(joint) = self.w.impulse_joints.get_mut(r.joint, false) {
                    let capped_last_step = ANG_AXES.iter().any(|&ax| {
                        let m = &joint.data.motors[ax as usize];
                        m.impulse.abs() >= 0.999 * m.max_force * substep
                    });
                    // The plastic slip: the anchor is moved so that the spring's angle is at
                    // most the cap over the stiffness, about the axis it is stretched along.
                    let err = qa.inverse() * qb * joint.data.local_frame2.rotation;
                    let err = if err.w < 0.0 { -err } else { err };
                    let theta = err.to_scaled_axis();
                    let max_twist = torque / r.stiffness;
                    let t = theta.length();
                    let slipping = t > max_twist;
                    let tally = &mut self.rolling_tally;
                    tally.joint_steps += 1;
                    tally.slipping += u64::from(slipping);
                    tally.at_cap += u64::from(capped_last_step);
                    if slipping {
                        let capped = Rotation::from_scaled_axis(theta * (max_twist / t));
                        joint.data.set_local_frame2(Pose::from_parts(Vector::ZERO, qb.inverse() * qa * capped));
                    }
                    // The damper acts only while the spring holds (model C's f = 0): a pair
                    // that rolls plastically feels the cap's torque, whatever its speed.
                    let damping = if slipping { 0.0 } else { r.damping };
                    for ax in ANG_AXES {
                        joint.data.set_motor_position(ax, 0.0, r.stiffness, damping).set_motor_max_force(ax, torque);
                    }
                    continue;
                }
            }
            // A spring-dashpot about the pair's relative orientation now: frame 2 is body a's
            // orientation expressed in body b, so the frames coincide at creation. Its
            // stiffness and damping are the pair's reduced moment of inertia (about a mean
            // axis) times ω² and 2ζω.
            let inertia = |h: RigidBodyHandle| {
                let rb = &self.w.bodies[h];
                if rb.is_dynamic() {
                    let i = rb.mass_properties().local_mprops.principal_inertia();
                    (i.x + i.y + i.z) / 3.0
                } else {
                    Real::INFINITY
                }
            };
            let (ia, ib) = (inertia(a), inertia(b));
            let reduced = if ia.is_infinite() {
                ib
            } else if ib.is_infinite() {
                ia
            } else {
                ia * ib / (ia + ib)
            };
            let omega = self.rolling_omega[usize::from(ia.is_infinite() || ib.is_infinite())];
            let stiffness = reduced * omega * omega;
            let damping = 2.0 * zeta * reduced * omega;
            let mut g = GenericJointBuilder::new(JointAxesMask::empty())
                .contacts_enabled(true)
                .local_frame2(Pose::from_parts(Vector::ZERO, qb.inverse() * qa));
            for ax in ANG_AXES {
                g = g
                    .motor_model(ax, MotorModel::ForceBased)
                    .motor_position(ax, 0.0, stiffness, damping)
                    .motor_max_force(ax, torque);
            }
            let joint = self.w.impulse_joints.insert(a, b, g.build(), false);
            self.rolling.insert(k, Rolling { joint, stiffness, damping });
        }
    }

    /// The rolling joints' tally so far ([`RollingTally`]; all zero without rolling friction).
    pub(super) fn rolling_tally(&self) -> RollingTally {
        self.rolling_tally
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

#[cfg(test)]
mod tests {
    use super::super::tiny;
    use super::*;
    use crate::material::GrainShape;

    /// How far (m) a ball of 6 mm rolls in 0.6 s from rest on a plane tilted by `deg`, with
    /// sliding friction high enough that it cannot slide, and rolling friction `mu_r`; and the
    /// world's rolling tally.
    fn roll_on_incline(deg: f32, mu_r: f64, damping: Option<f64>) -> (f32, RollingTally) {
        let mut spec = tiny(0);
        spec.material.shape = GrainShape::Sphere;
        spec.material.friction = 2.0;
        spec.material.angular_damping = 0.0;
        spec.material.rolling_friction = mu_r;
        spec.material.rolling_damping = damping;
        let mut world = World::new(&spec, spec.sim.settle_dt_s, spec.sim.settle_substeps, 0.02);
        let th = deg.to_radians();
        let plane = world.w.insert_body(RigidBodyBuilder::fixed().rotation(Vector::Y * th));
        let col = ColliderBuilder::cuboid(0.2, 0.2, 0.01).translation(Vector::new(0.0, 0.0, -0.01)).friction(2.0);
        world.w.insert_collider(col, Some(plane));
        let n = Vector::new(th.sin(), 0.0, th.cos());
        let p = n * 0.003;
        let g = Grain { position: [p.x, p.y, p.z], rotation: [0.0, 0.0, 0.0, 1.0], diameter: 0.006, shape: 0 };
        let h = world.add_grain(&spec.material, &g, true);
        let x0 = world.w.bodies[h].translation();
        for _ in 0..(0.6 / spec.sim.settle_dt_s).round() as usize {
            world.step();
        }
        ((world.w.bodies[h].translation() - x0).length(), world.rolling_tally())
    }

    #[test]
    fn rolling_friction_holds_a_ball_on_a_slope_below_its_angle() {
        // A ball rests on a slope while tan θ <= μ_r (the torque μ_r R F_n about the contact
        // balances the weight's, m g R sin θ against μ_r R m g cos θ): tan 10° = 0.18.
        let (free, none) = roll_on_incline(10.0, 0.0, None);
        assert!(free > 0.05, "with no rolling friction the ball rolls away: {free} m");
        let (held, _) = roll_on_incline(10.0, 0.3, None);
        assert!(held < 1e-4, "μ_r = 0.3 holds it on 10°: {held} m");
        let (weak, _) = roll_on_incline(10.0, 0.1, None);
        assert!(weak > 0.01, "μ_r = 0.1 does not hold it on 10°: {weak} m");
        assert_eq!(none, RollingTally::default(), "no rolling friction, no joints");
    }

    #[test]
    fn the_tally_counts_a_rolling_ball_at_its_cap_and_a_held_one_below_it() {
        // The ball's contact with the slope is one joint, counted at each step after the first
        // of 0.6 s of settling steps (measured at 4 ms steps, bed model 5: held 148 of 149
        // joint-steps, 0 slipping, 1 at the cap, as the ball lands; rolling 148, all slipping
        // and at the cap).
        let (_, held) = roll_on_incline(10.0, 0.3, None);
        let (_, rolls) = roll_on_incline(10.0, 0.1, None);
        assert!(held.joint_steps > 100 && rolls.joint_steps > 100, "{held:?} {rolls:?}");
        assert!(held.slipping == 0 && held.at_cap * 20 < held.joint_steps, "held at 10°: {held:?}");
        assert!(rolls.slipping * 20 > 19 * rolls.joint_steps, "rolls on 10°: {rolls:?}");
        assert!(rolls.at_cap * 20 > 19 * rolls.joint_steps, "rolls on 10°: {rolls:?}");
    }

    #[test]
    fn worlds_stepping_at_once_do_not_wait_for_each_other_for_ever() {
        // Eight threads each step a world of falling balls on the process's pool; without the
        // step lock two pool workers could each wait for a task queued behind the other.
        let (tx, rx) = std::sync::mpsc::channel();
        for k in 0..8 {
            let tx = tx.clone();
            std::thread::spawn(move || {
                let spec = tiny(k);
                let mut world = World::new(&spec, spec.sim.settle_dt_s, spec.sim.settle_substeps, 0.02);
                for i in 0..20 {
                    let ball = ColliderBuilder::ball(0.003).friction(0.6);
                    let h = world.w.insert_body(RigidBodyBuilder::dynamic().translation(v3(
                        0.01 * (i % 5) as f64,
                        0.01 * (i / 5) as f64,
                        0.01,
                    )));
                    world.w.insert_collider(ball, Some(h));
                }
                for _ in 0..1000 {
                    world.step();
                }
                tx.send(k).unwrap();
            });
        }
        for _ in 0..8 {
            rx.recv_timeout(std::time::Duration::from_secs(120)).expect("two worlds stepping at once hung");
        }
    }

    #[test]
    fn the_rolling_spring_follows_the_material() {
        let mut spec = tiny(0);
        spec.material.rolling_friction = 0.3;
        let two_pi = 2.0 * std::f64::consts::PI;
        let w = World::new(&spec, spec.sim.dt_s, spec.sim.substeps, 0.02);
        let expect = (ROLLING_OVER_CONTACT_FREQUENCY * two_pi * spec.sim.contact_hz) as Real;
        assert_eq!(w.rolling_omega[0], expect);
        assert_eq!(w.rolling_zeta, spec.sim.contact_damping_ratio as Real);
        spec.material.rolling_stiffness = Some(0.5);
        spec.material.rolling_damping = Some(0.0);
        let w = World::new(&spec, spec.sim.dt_s, spec.sim.substeps, 0.02);
        assert_eq!(w.rolling_omega[1], (0.5 * two_pi * spec.sim.static_contact_hz) as Real);
        assert_eq!(w.rolling_zeta, 0.0);
        // Without the damper, the ball is still held on the slope below its angle.
        let (held, _) = roll_on_incline(10.0, 0.3, Some(0.0));
        assert!(held < 1e-4, "μ_r = 0.3 without a damper holds it on 10°: {held} m");
        assert!(spec.material.validate().is_ok());
        for (r, z) in [(None, Some(2.5)), (Some(0.0), None), (Some(1.5), None), (Some(f64::NAN), None)] {
            let bad = Material { rolling_stiffness: r, rolling_damping: z, ..spec.material.clone() };
            assert!(bad.validate().is_err(), "{r:?} {z:?}");
        }
        let without = Material { rolling_friction: 0.0, ..spec.material.clone() };
        assert!(without.validate().is_err(), "a rolling spring without rolling friction is refused");
    }
}
