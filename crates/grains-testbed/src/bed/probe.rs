//! The probe run: a kinematic probe pushed into a settled bed and moved one F/T sample at a
//! time, the dynamic region around it, the virtual F/T sensor (contact impulses) and the
//! ground-truth gap to the objects.

use rapier3d::prelude::*;
use rapier3d::utils::OrthonormalBasis;

use super::world::{v3, World};
use super::{BedSpec, SettledBed, PROBE_DIAMETER_M, PROBE_LENGTH_M};
use crate::object::{ObjectShape, PlacedObject};
use crate::rng::SplitMix64;
use crate::TestbedError;

/// Options of one probe run.
#[derive(Clone, Debug, PartialEq)]
pub struct RunOptions {
    /// Depth of the probe tip below the settled surface, m.
    pub depth_m: f64,
    /// Where the probe goes in, (x, y), m.
    pub start_xy_m: [f64; 2],
    /// Standard deviation of the Gaussian sensor noise on fx and fy, N (0: none).
    pub noise_std_n: f64,
    /// Constant zero offset added to (fx, fy), N.
    pub zero_offset_n: [f64; 2],
    /// Seed of the sensor noise.
    pub noise_seed: u64,
    /// Reach of the dynamic region ahead of the probe, m. `None`: 2.5 x depth (10 cm at 4 cm
    /// deep), beyond the failure fronts of the validation drags at 4 cm (grains moved over half
    /// a diameter or faster than a tenth of the probe: 1.28 depths in sand, 1.85 in cassia seed,
    /// 2.05 in soybean, 2.2 in cat litter) and room for a jam against an object, which reaches
    /// farther than the free wedge. In the 16 x 12 cm bed of `examples/probe_speed.rs` it holds
    /// 6 710 dynamic grains against 4 574 for 1.5 depths + 2 grains, at 1.5 x the time (231
    /// against 152 ms per sample in sand).
    pub active_radius_m: Option<f64>,
    /// Reach of the dynamic region behind the probe and to its sides at the probe, m.
    /// `None`: depth / 4 + 2 grains (2 cm at 4 cm deep in sand: the wake the grains flow
    /// back into). Against depth / 2 + 2 grains it changed the mean force by -0.6 % on a
    /// straight drag and -3.7 % on the spiral, and costs 0.8 of the time.
    pub active_behind_m: Option<f64>,
    /// Speed of insertion, m/s.
    pub insert_speed_m_s: f64,
    /// Rest after insertion before the first sample, s.
    pub rest_s: f64,
}

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions {
            depth_m: 0.04,
            start_xy_m: [0.0, 0.0],
            noise_std_n: 0.0,
            zero_offset_n: [0.0, 0.0],
            noise_seed: 0,
            active_radius_m: None,
            active_behind_m: None,
            insert_speed_m_s: 0.1,
            rest_s: 0.1,
        }
    }
}

/// One F/T sample and the ground truth at it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SampleReading {
    /// Horizontal force the grains and objects exert on the probe, (fx, fy), N, with sensor
    /// noise and offset.
    pub force_n: [f64; 2],
    /// Vertical force on the probe, N (no noise).
    pub force_z_n: f64,
    /// Horizontal gap between the probe surface and the nearest object surface, m
    /// (+inf without an object at the probe's depths).
    pub gap_m: f64,
    /// Whether the probe touches an object (gap <= 0).
    pub touching: bool,
    /// Dynamic grains during this sample.
    pub dynamic_grains: usize,
}

/// A probe going through a bed. Built fresh from a [`SettledBed`], so runs do not disturb each
/// other.
pub struct ProbeRun {
    spec: BedSpec,
    world: World,
    grains: Vec<RigidBodyHandle>,
    is_dynamic: Vec<bool>,
    initial: Vec<[f32; 3]>,
    objects: Vec<PlacedObject>,
    object_bodies: Vec<RigidBodyHandle>,
    probe: RigidBodyHandle,
    probe_collider: ColliderHandle,
    xy: [f64; 2],
    tip_z: f64,
    surface: f64,
    opts: RunOptions,
    active_radius: f64,
    active_behind: f64,
    heading: Option<[f64; 2]>,
    rng: SplitMix64,
    steps: u64,
    samples: u64,
    n_dynamic: usize,
    max_dynamic: usize,
    switches: u64,
    settle_grain_d: f64,
}

impl ProbeRun {
    /// A fresh world from `bed`, the probe pushed in at `opts.start_xy_m` to `opts.depth_m`.
    pub fn new(bed: &SettledBed, opts: RunOptions) -> Result<ProbeRun, TestbedError> {
        let spec = bed.spec.clone();
        let r_p = PROBE_DIAMETER_M / 2.0;
        let d = spec.material.grain_diameter_m;
        if !(opts.depth_m.is_finite() && opts.depth_m > 0.0) {
            return Err(TestbedError::InvalidDepth { depth_m: opts.depth_m, what: "it must be finite and > 0".into() });
        }
        if opts.depth_m > bed.surface_height_m - 1.5 * d {
            return Err(TestbedError::InvalidDepth {
                depth_m: opts.depth_m,
                what: format!(
                    "the settled bed is only {:.4} m deep and the tip must stay 1.5 grains \
                     ({:.4} m) above the floor; use a shallower probe or a higher fill_height_m",
                    bed.surface_height_m,
                    1.5 * d
                ),
            });
        }
        if opts.depth_m > PROBE_LENGTH_M - 0.01 {
            return Err(TestbedError::InvalidDepth {
                depth_m: opts.depth_m,
                what: format!("the probe is only {PROBE_LENGTH_M} m long"),
            });
        }
        if !(opts.noise_std_n.is_finite()
            && opts.noise_std_n >= 0.0
            && opts.zero_offset_n.iter().all(|v| v.is_finite()))
        {
            return Err(TestbedError::InvalidOption {
                what: "noise_std_n must be >= 0 and zero_offset_n finite".into(),
            });
        }
        if !(opts.insert_speed_m_s.is_finite()
            && opts.insert_speed_m_s > 0.0
            && opts.rest_s.is_finite()
            && opts.rest_s >= 0.0)
        {
            return Err(TestbedError::InvalidOption { what: "insert_speed_m_s must be > 0 and rest_s >= 0".into() });
        }
        let active_radius = opts.active_radius_m.unwrap_or((2.5 * opts.depth_m).max(r_p + 3.0 * d));
        if !(active_radius.is_finite() && active_radius >= r_p + 2.0 * d) {
            return Err(TestbedError::InvalidOption {
                what: format!(
                    "active_radius_m must be at least the probe radius plus two grains ({:.4} m)",
                    r_p + 2.0 * d
                ),
            });
        }
        let active_behind =
            opts.active_behind_m.unwrap_or((opts.depth_m / 4.0 + 2.0 * d).max(r_p + 2.0 * d).min(active_radius));
        if !(active_behind.is_finite() && active_behind >= r_p + 2.0 * d && active_behind <= active_radius) {
            return Err(TestbedError::InvalidOption {
                what: format!(
                    "active_behind_m must be at least the probe radius plus two grains ({:.4} m) and not exceed active_radius_m",
                    r_p + 2.0 * d
                ),
            });
        }
        check_point(&spec, 0, opts.start_xy_m)?;

        let mut world = World::new(&spec, spec.sim.dt_s, spec.sim.substeps, spec.sim.prediction_distance);
        world.add_box(&spec, spec.size_m[2]);
        let object_bodies = world.add_objects(&bed.objects);
        let grains: Vec<RigidBodyHandle> =
            bed.grains.iter().map(|g| world.add_grain(&spec.material, g, false)).collect();
        let tip_z = bed.surface_height_m - opts.depth_m;
        let start_tip = bed.surface_height_m + 0.005;
        let [x0, y0] = opts.start_xy_m;
        let probe_body =
            RigidBodyBuilder::kinematic_position_based().translation(v3(x0, y0, start_tip + PROBE_LENGTH_M / 2.0));
        let probe_col = ColliderBuilder::cylinder((PROBE_LENGTH_M / 2.0) as Real, r_p as Real)
            .rotation(Vector::X * std::f32::consts::FRAC_PI_2)
            .friction(0.4);
        let (probe, probe_collider) = world.w.insert(probe_body, probe_col);
        let initial = bed.grains.iter().map(|g| g.position).collect();
        let n = grains.len();
        let mut run = ProbeRun {
            spec,
            world,
            grains,
            is_dynamic: vec![false; n],
            initial,
            objects: bed.objects.clone(),
            object_bodies,
            probe,
            probe_collider,
            xy: opts.start_xy_m,
            tip_z: start_tip,
            surface: bed.surface_height_m,
            rng: SplitMix64::new(opts.noise_seed, 2),
            opts,
            active_radius,
            active_behind,
            heading: None,
            steps: 0,
            samples: 0,
            n_dynamic: 0,
            max_dynamic: 0,
            switches: 0,
            settle_grain_d: d,
        };
        // Push the probe in, then let the grains come to rest around it.
        let dt = run.spec.sim.dt_s;
        let insert_steps = ((start_tip - tip_z) / (run.opts.insert_speed_m_s * dt)).ceil() as usize;
        for k in 1..=insert_steps {
            let z = start_tip + (tip_z - start_tip) * k as f64 / insert_steps as f64;
            run.tip_z = z;
            run.update_region();
            run.move_probe([x0, y0], z);
            run.world.step();
            run.steps += 1;
        }
        run.tip_z = tip_z;
        let rest_steps = (run.opts.rest_s / dt).round() as usize;
        for _ in 0..rest_steps {
            run.move_probe([x0, y0], tip_z);
            run.world.step();
            run.steps += 1;
        }
        Ok(run)
    }

    fn move_probe(&mut self, xy: [f64; 2], tip_z: f64) {
        let c = v3(xy[0], xy[1], tip_z + PROBE_LENGTH_M / 2.0);
        self.world.w.bodies[self.probe].set_next_kinematic_translation(c);
    }

    /// Makes the grains of the region around the probe dynamic and freezes (turns fixed) the
    /// resting grains outside it.
    ///
    /// The region, in plan: a disc that reaches `active_radius` ahead of the probe (along the
    /// heading of the last sample) and `active_behind` behind it, i.e. of radius
    /// (ahead + behind) / 2 centred (ahead - behind) / 2 in front of the probe; a full disc
    /// of radius `active_behind` while the heading is unknown (insertion). In depth: above a
    /// cone that starts 2 grains below the tip at the probe and rises to the surface at
    /// `active_radius` (the passive failure wedge rises at 45° - φ/2 ≈ 28°; the cone is
    /// shallower, so it holds the wedge). A grain leaves the region only once it is a further
    /// 2 grains outside and slower than 2 cm/s, so moving grains are never stopped in flight.
    fn update_region(&mut self) {
        let d = self.settle_grain_d;
        let r_act = self.active_radius;
        let core = PROBE_DIAMETER_M / 2.0 + 2.0 * d;
        let bottom_depth = (self.surface - self.tip_z) + 2.0 * d; // below the surface
        let margin = 2.0 * d;
        let (px, py) = (self.xy[0], self.xy[1]);
        let (cx, cy, rad) = match self.heading {
            Some(u) => {
                let s = 0.5 * (r_act - self.active_behind);
                (px + u[0] * s, py + u[1] * s, 0.5 * (r_act + self.active_behind))
            }
            None => (px, py, self.active_behind),
        };
        // Depth below the surface the region reaches at plan distance r from the probe.
        let depth_at = |r: f64| -> f64 {
            if r <= core {
                bottom_depth
            } else {
                bottom_depth * (1.0 - (r - core) / (r_act - core)).max(0.0)
            }
        };
        let mut n_dyn = 0;
        for (i, h) in self.grains.iter().enumerate() {
            let rb = &self.world.w.bodies[*h];
            let p = rb.translation();
            let (gx, gy) = (p.x as f64, p.y as f64);
            let r = (gx - px).hypot(gy - py);
            let rc = (gx - cx).hypot(gy - cy);
            let depth = self.surface - p.z as f64;
            let inside = (rc < rad || r < core) && depth < depth_at(r) + d;
            if inside {
                if !self.is_dynamic[i] {
                    self.world.w.bodies[*h].set_body_type(RigidBodyType::Dynamic, true);
                    self.is_dynamic[i] = true;
                    self.switches += 1;
                }
                n_dyn += 1;
            } else if self.is_dynamic[i] {
                let far =
                    (rc > rad + margin && r > core + margin) || depth > depth_at((r - margin).max(0.0)) + d + margin;
                if far && (rb.linvel().length() as f64) < 0.02 {
                    self.world.w.bodies[*h].set_body_type(RigidBodyType::Fixed, false);
                    self.is_dynamic[i] = false;
                    self.switches += 1;
                } else {
                    n_dyn += 1;
                }
            }
        }
        self.n_dynamic = n_dyn;
        self.max_dynamic = self.max_dynamic.max(n_dyn);
    }

    /// Sum of the impulses the contacts of the probe applied to it during the last step, N·s.
    fn probe_impulse(&self) -> Vector {
        let mut total = Vector::ZERO;
        for pair in self.world.w.narrow_phase.contact_pairs_with(self.probe_collider) {
            // Each contact's impulses act on collider1's body; collider2's body gets the
            // opposite.
            let sign = if pair.collider1 == self.probe_collider { 1.0 } else { -1.0 };
            for m in pair.solver_manifolds() {
                // Rapier's constraint basis (contact_with_coulomb_friction.rs): dir1 = -normal,
                // tangents [t1, dir1 x t1] with t1 = dir1.orthonormal_vector().
                let dir1 = -m.data.normal;
                let t1 = dir1.orthonormal_vector();
                let t2 = dir1.cross(t1);
                for sc in &m.data.solver_contacts {
                    let id = (sc.contact_id[0] & 0x7fff_ffff) as usize;
                    if let Some(pt) = m.points.get(id) {
                        let data = &pt.data;
                        let j = dir1 * data.impulse + t1 * data.tangent_impulse.x + t2 * data.tangent_impulse.y;
                        total += j * sign;
                    }
                }
            }
        }
        total
    }

    /// Moves the probe one sample (two physics steps at dt = 8 ms) in a straight line to `xy`
    /// and returns the F/T reading and the ground truth at the end of the sample.
    pub fn advance(&mut self, xy: [f64; 2]) -> Result<SampleReading, TestbedError> {
        check_point(&self.spec, (self.samples + 1) as usize, xy)?;
        let (dx, dy) = (xy[0] - self.xy[0], xy[1] - self.xy[1]);
        let len = dx.hypot(dy);
        if len > 1e-9 {
            self.heading = Some([dx / len, dy / len]);
        }
        self.update_region();
        let n = self.spec.steps_per_sample();
        let from = self.xy;
        let mut impulse = Vector::ZERO;
        for k in 1..=n {
            let f = k as f64 / n as f64;
            let p = [from[0] + (xy[0] - from[0]) * f, from[1] + (xy[1] - from[1]) * f];
            self.move_probe(p, self.tip_z);
            self.world.step();
            self.steps += 1;
            impulse += self.probe_impulse();
        }
        self.xy = xy;
        self.samples += 1;
        let t = n as f64 * self.spec.sim.dt_s;
        let mut fx = impulse.x as f64 / t + self.opts.zero_offset_n[0];
        let mut fy = impulse.y as f64 / t + self.opts.zero_offset_n[1];
        if self.opts.noise_std_n > 0.0 {
            fx += self.opts.noise_std_n * self.rng.normal();
            fy += self.opts.noise_std_n * self.rng.normal();
        }
        let gap = self.gap();
        Ok(SampleReading {
            force_n: [fx, fy],
            force_z_n: impulse.z as f64 / t,
            gap_m: gap,
            touching: gap <= 0.0,
            dynamic_grains: self.n_dynamic,
        })
    }

    /// Horizontal gap between the probe surface and the nearest object, m (+inf if none is at
    /// the probe's depths).
    ///
    /// A fixed object is where its spec put it, and the gap is computed in f64 from its
    /// shape. A heavy dynamic object may have been shoved or tilted: its gap is the exact
    /// distance between the probe's immersed part (tip to surface) and the object's collider
    /// at its current pose, which is the horizontal gap for an object beside the probe and 0
    /// when they touch.
    pub fn gap(&self) -> f64 {
        let r_p = PROBE_DIAMETER_M / 2.0;
        let (lo, hi) = (self.tip_z, self.tip_z + PROBE_LENGTH_M);
        let mut best = f64::INFINITY;
        for (o, h) in self.objects.iter().zip(&self.object_bodies) {
            if o.spec.density_kg_m3.is_none() {
                if let Some(dist) = o.horizontal_distance(self.xy, o.spec.shape.center_xy(), lo, hi) {
                    best = best.min(dist - r_p);
                }
            } else if let Some(dist) = self.dynamic_object_distance(o, *h) {
                best = best.min(dist);
            }
        }
        best
    }

    /// Distance between the probe's immersed part and a dynamic object at its pose, m.
    ///
    /// The query runs in centimetres and takes the distance between parry's closest points:
    /// at millimetre scale in metres parry's GJK reported a box 7 mm from the probe as
    /// intersecting, and its `distance` query was 0.8 mm off even in centimetres, while the
    /// closest points are exact there (checked against the fixed-object formula in the tests).
    fn dynamic_object_distance(&self, o: &PlacedObject, body: RigidBodyHandle) -> Option<f64> {
        const K: f64 = 100.0; // m -> cm
        let k = |v: f64| (v * K) as Real;
        let half_h = 0.5 * (o.z_top_m - o.z_bottom_m);
        let shape = match &o.spec.shape {
            // Rapier's cylinders stand along y; the objects' colliders carry the turn to z.
            ObjectShape::Cylinder { radius_m, .. } => SharedShape::cylinder(k(half_h), k(*radius_m)),
            ObjectShape::Box { size_m, .. } => {
                SharedShape::cuboid(k(size_m[0] / 2.0), k(size_m[1] / 2.0), k(size_m[2] / 2.0))
            }
            ObjectShape::Sphere { radius_m, .. } => SharedShape::ball(k(*radius_m)),
        };
        let w = &self.world.w;
        let col = w.colliders.get(*w.bodies.get(body)?.colliders().first()?)?;
        let pos = col.position();
        let obj_pose = Pose::from_parts(pos.translation * K as Real, pos.rotation);
        let immersed = (self.surface - self.tip_z).max(1e-4);
        let probe = Cylinder::new(k(immersed / 2.0), k(PROBE_DIAMETER_M / 2.0));
        let probe_pose = Pose::from_parts(
            v3(self.xy[0] * K, self.xy[1] * K, (self.tip_z + immersed / 2.0) * K),
            Rotation::from_scaled_axis(Vector::X * std::f32::consts::FRAC_PI_2),
        );
        // Far beyond any bed: the pair is never reported as disjoint.
        let margin = 1.0e4;
        match rapier3d::parry::query::closest_points(&probe_pose, &probe, &obj_pose, &*shape, margin).ok()? {
            rapier3d::parry::query::ClosestPoints::Intersecting => Some(0.0),
            rapier3d::parry::query::ClosestPoints::WithinMargin(a, b) => Some((a - b).length() as f64 / K),
            rapier3d::parry::query::ClosestPoints::Disjoint => None,
        }
    }

    /// Current centre of every grain, m, in the order of [`SettledBed::grains`].
    pub fn grain_positions(&self) -> Vec<[f32; 3]> {
        self.grains
            .iter()
            .map(|h| {
                let p = self.world.w.bodies[*h].translation();
                [p.x, p.y, p.z]
            })
            .collect()
    }

    /// Speed of every grain now, m/s (0 for the frozen ones).
    pub fn grain_speeds(&self) -> Vec<f32> {
        self.grains.iter().map(|h| self.world.w.bodies[*h].linvel().length()).collect()
    }

    /// Grain centres at the start of the run (the settled bed).
    pub fn initial_positions(&self) -> &[[f32; 3]] {
        &self.initial
    }

    /// Probe position (x, y) and tip height z, m.
    pub fn probe_position(&self) -> [f64; 3] {
        [self.xy[0], self.xy[1], self.tip_z]
    }

    /// How the rolling joints held over the run's steps so far ([`super::RollingTally`]).
    pub fn rolling_tally(&self) -> super::RollingTally {
        self.world.rolling_tally()
    }

    /// Grains switched between dynamic and frozen so far.
    pub fn switches(&self) -> u64 {
        self.switches
    }

    /// Physics steps so far (insertion included).
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Samples so far.
    pub fn samples(&self) -> u64 {
        self.samples
    }

    /// Dynamic grains now, and the most there were at once.
    pub fn dynamic_grains(&self) -> (usize, usize) {
        (self.n_dynamic, self.max_dynamic)
    }

    /// Radius of the dynamic region, m.
    pub fn active_radius_m(&self) -> f64 {
        self.active_radius
    }

    /// The settled surface height, m.
    pub fn surface_height_m(&self) -> f64 {
        self.surface
    }
}

fn check_point(spec: &BedSpec, index: usize, xy: [f64; 2]) -> Result<(), TestbedError> {
    let r_p = PROBE_DIAMETER_M / 2.0;
    let bad = |what: String| Err(TestbedError::InvalidPath { index, x: xy[0], y: xy[1], what });
    if !(xy[0].is_finite() && xy[1].is_finite()) {
        return bad("not finite (NaN or Inf)".into());
    }
    if xy[0] < r_p || xy[1] < r_p || xy[0] > spec.size_m[0] - r_p || xy[1] > spec.size_m[1] - r_p {
        return bad(format!(
            "the probe (radius {r_p} m) must stay inside the bed x in [0, {}], y in [0, {}] m",
            spec.size_m[0], spec.size_m[1]
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::super::tiny;
    use super::*;
    use crate::object::ObjectSpec;

    fn drag(bed: &SettledBed) -> Vec<[f64; 2]> {
        let opts = RunOptions { depth_m: 0.015, start_xy_m: [0.02, 0.025], ..RunOptions::default() };
        let mut run = ProbeRun::new(bed, opts).unwrap();
        (1..=40).map(|k| run.advance([0.02 + 0.0005 * k as f64, 0.025]).unwrap().force_n).collect()
    }

    #[test]
    fn drag_opposes_motion_and_runs_are_deterministic() {
        let bed = SettledBed::settle(&tiny(0)).unwrap();
        assert!(bed.grains.iter().all(|g| g.position[2] > 0.0 && g.position[2] < 0.05));
        assert!((bed.surface_height_m - 0.03).abs() < 0.01, "{}", bed.surface_height_m);
        let a = drag(&bed);
        // Moving along +x, the grains push back along -x.
        let mean_fx: f64 = a[20..].iter().map(|f| f[0]).sum::<f64>() / 20.0;
        assert!(mean_fx < -0.05, "{mean_fx}");
        // Same bed, same stream, bit for bit; a settled bed rebuilt from its grains too.
        assert_eq!(a, drag(&bed));
        let again = SettledBed::from_grains(&bed.spec, bed.grains.clone(), 0, 0.0).unwrap();
        assert_eq!(a, drag(&again));
        let other = SettledBed::settle(&tiny(1)).unwrap();
        assert_ne!(a, drag(&other));
    }

    #[test]
    fn grains_left_behind_are_frozen_again() {
        let spec = BedSpec { size_m: [0.13, 0.05, 0.05], ..tiny(2) };
        let bed = SettledBed::settle(&spec).unwrap();
        let opts = RunOptions { depth_m: 0.015, start_xy_m: [0.02, 0.025], ..RunOptions::default() };
        let mut run = ProbeRun::new(&bed, opts).unwrap();
        for k in 1..=200 {
            run.advance([0.02 + 0.0004 * k as f64, 0.025]).unwrap();
        }
        // 8 cm of drag through a region reaching 3.75 cm ahead and 1.6 cm behind (6 mm sand):
        // most grains it made dynamic on the way are frozen again behind it, and the region,
        // as wide as this 5 cm bed, holds well under half of it.
        let (now, _) = run.dynamic_grains();
        let made_dynamic = (run.switches() as usize + now) / 2;
        assert!(now * 2 < made_dynamic, "{now} dynamic now of {made_dynamic} made dynamic");
        assert!(now < bed.grains.len() * 45 / 100, "{now} of {}", bed.grains.len());
    }

    #[test]
    fn a_dynamic_objects_gap_follows_its_pose() {
        let shape = |yaw_rad: f64| ObjectShape::Box {
            center_xy_m: [0.038, 0.025],
            size_m: [0.016, 0.012, 0.012],
            top_depth_m: 0.004,
            yaw_rad,
        };
        let mut spec = tiny(0);
        spec.objects = vec![ObjectSpec { shape: shape(0.0), density_kg_m3: Some(3000.0) }];
        let bed = SettledBed::settle(&spec).unwrap();
        let opts = RunOptions { depth_m: 0.023, start_xy_m: [0.016, 0.025], ..RunOptions::default() };
        let mut run = ProbeRun::new(&bed, opts).unwrap();
        // The gap of the same box, fixed, at the body's current centre and a given yaw.
        let expected = |run: &ProbeRun, yaw: f64| {
            let p = run.world.w.bodies[run.object_bodies[0]].translation();
            let o = PlacedObject::new(ObjectSpec { shape: shape(yaw), density_kg_m3: None }, run.surface);
            let (lo, hi) = (run.tip_z, run.tip_z + PROBE_LENGTH_M);
            o.horizontal_distance(run.xy, [p.x as f64, p.y as f64], lo, hi).unwrap() - PROBE_DIAMETER_M / 2.0
        };
        // Settling tilted the heavy box a little; set its pose, then compare.
        let h = run.object_bodies[0];
        let t = run.world.w.bodies[h].translation();
        let pose = |run: &mut ProbeRun, rot: Rotation| {
            run.world.w.bodies[h].set_position(Pose::from_parts(t, rot), true);
            let w = &mut run.world.w;
            w.bodies.propagate_modified_body_positions_to_colliders(&mut w.colliders);
            run.gap()
        };
        let g0 = pose(&mut run, Rotation::IDENTITY);
        assert!((g0 - expected(&run, 0.0)).abs() < 2e-5, "{g0} vs {}", expected(&run, 0.0));
        // Turned by 0.6 rad about the vertical: a corner comes closer.
        let g1 = pose(&mut run, Rotation::from_rotation_z(0.6));
        assert!((g1 - expected(&run, 0.6)).abs() < 2e-5, "{g1} vs {}", expected(&run, 0.6));
        // Tilted about y: its lower near edge swings towards the probe.
        let g2 = pose(&mut run, Rotation::from_rotation_y(0.3));
        assert!(g2.is_finite() && g2 < g0 - 5e-4, "{g2} vs {g0}");
        assert!(g1 < g0 - 5e-4, "{g1} vs {g0}");
    }

    #[test]
    fn bad_depth_and_path_are_errors() {
        let bed = SettledBed::settle(&tiny(0)).unwrap();
        let deep = RunOptions { depth_m: 0.05, start_xy_m: [0.02, 0.025], ..RunOptions::default() };
        assert!(matches!(ProbeRun::new(&bed, deep), Err(TestbedError::InvalidDepth { .. })));
        let nan = RunOptions { depth_m: 0.01, start_xy_m: [f64::NAN, 0.025], ..RunOptions::default() };
        assert!(matches!(ProbeRun::new(&bed, nan), Err(TestbedError::InvalidPath { index: 0, .. })));
    }
}
