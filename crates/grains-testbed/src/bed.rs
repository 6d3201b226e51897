//! Pouring, settling and probing a bed.

use rapier3d::prelude::*;
use rapier3d::utils::OrthonormalBasis;

use crate::material::{GrainShape, Material};
use crate::object::{ObjectShape, ObjectSpec, PlacedObject};
use crate::rng::SplitMix64;
use crate::TestbedError;

/// The F/T sensor's rate (paper: fs = 62.5 Hz).
pub const SAMPLE_RATE_HZ: f64 = 62.5;
/// Probe diameter (paper, *Prototype*: a 1 cm rod).
pub const PROBE_DIAMETER_M: f64 = 0.01;
/// Probe length (paper: 14 cm).
pub const PROBE_LENGTH_M: f64 = 0.14;

/// Solid fraction of a settled random packing of frictional grains, used to choose how many
/// grains reach the fill height (random loose packing ≈ 0.55–0.60).
const PACKING_FRACTION: f64 = 0.58;
/// Contact prediction distance while settling, in grain diameters (Rapier's default).
const SETTLE_PREDICTION_DISTANCE: f64 = 0.02;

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

/// Rapier's state, bundled.
struct World {
    w: PhysicsWorld,
}

fn v3(x: f64, y: f64, z: f64) -> Vector {
    Vector::new(x as f32, y as f32, z as f32)
}

impl World {
    /// A world stepping `dt_s` with `substeps` solver substeps, predicting contacts
    /// `prediction` grain diameters ahead.
    fn new(spec: &BedSpec, dt_s: f64, substeps: usize, prediction: f64) -> World {
        let mut w = PhysicsWorld::new();
        w.gravity = Vector::new(0.0, 0.0, -9.81);
        let p = &mut w.integration_parameters;
        p.dt = dt_s as Real;
        p.num_solver_iterations = substeps;
        p.normalized_prediction_distance = prediction as Real;
        p.length_unit = spec.material.grain_diameter_m as Real;
        p.contact_softness.natural_frequency = spec.sim.contact_hz as Real;
        p.static_contact_softness.natural_frequency = spec.sim.static_contact_hz as Real;
        // One Coulomb cone per contact point: the per-point tangent impulses are then written
        // back, which the virtual F/T sensor reads (the simplified model keeps only one per
        // manifold and does not report it).
        p.friction_model = FrictionModel::Coulomb;
        World { w }
    }

    /// The floor and four walls, fixed.
    fn add_box(&mut self, spec: &BedSpec, wall_height: f64) {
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
        let body = self.w.insert_body(RigidBodyBuilder::fixed());
        for (c, h) in parts {
            let col = ColliderBuilder::cuboid(h[0] as Real, h[1] as Real, h[2] as Real)
                .translation(v3(c[0], c[1], c[2]))
                .friction(fr);
            self.w.insert_collider(col, Some(body));
        }
    }

    /// The buried objects; returns their bodies (in order).
    fn add_objects(&mut self, objects: &[PlacedObject]) -> Vec<RigidBodyHandle> {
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

    fn grain_collider(material: &Material, d: f32) -> ColliderBuilder {
        let r = d / 2.0;
        let col = match material.shape {
            GrainShape::Sphere => ColliderBuilder::ball(r),
            GrainShape::Clump { aspect } => {
                let s = ((aspect as f32) - 1.0) * d / 2.0;
                ColliderBuilder::compound(vec![
                    (Pose::from_translation(Vector::new(-s, 0.0, 0.0)), SharedShape::ball(r)),
                    (Pose::from_translation(Vector::new(s, 0.0, 0.0)), SharedShape::ball(r)),
                ])
            }
        };
        col.density(material.density_kg_m3 as Real)
            .friction(material.friction as Real)
            .restitution(material.restitution as Real)
    }

    fn add_grain(&mut self, material: &Material, g: &Grain, dynamic: bool) -> RigidBodyHandle {
        let rot = Rotation::from_xyzw(g.rotation[0], g.rotation[1], g.rotation[2], g.rotation[3]);
        let pose = Pose::from_parts(Vector::from(g.position), rot);
        let rb = if dynamic { RigidBodyBuilder::dynamic() } else { RigidBodyBuilder::fixed() }
            .pose(pose)
            .angular_damping(material.angular_damping as Real);
        let (h, _) = self.w.insert(rb, Self::grain_collider(material, g.diameter));
        h
    }
}

fn grain_of(rb: &RigidBody, d: f32) -> Grain {
    let p = rb.translation();
    let q = rb.rotation();
    Grain { position: [p.x, p.y, p.z], rotation: [q.x, q.y, q.z, q.w], diameter: d }
}

/// Median over columns of the highest grain top, away from the walls.
fn surface_height(grains: &[Grain], size: [f64; 3], d: f64) -> f64 {
    let cell = 2.0 * d;
    let margin = 2.0 * d;
    let nx = (((size[0] - 2.0 * margin) / cell).floor() as usize).max(1);
    let ny = (((size[1] - 2.0 * margin) / cell).floor() as usize).max(1);
    let mut top = vec![f64::NEG_INFINITY; nx * ny];
    for g in grains {
        let x = (g.position[0] as f64 - margin) / cell;
        let y = (g.position[1] as f64 - margin) / cell;
        if x < 0.0 || y < 0.0 {
            continue;
        }
        let (i, j) = (x as usize, y as usize);
        if i >= nx || j >= ny {
            continue;
        }
        let t = g.position[2] as f64 + g.diameter as f64 / 2.0;
        if t > top[j * nx + i] {
            top[j * nx + i] = t;
        }
    }
    let mut v: Vec<f64> = top.into_iter().filter(|t| t.is_finite()).collect();
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

impl SettledBed {
    /// A bed from grains settled earlier (a cache): the surface and the objects are resolved
    /// again from them. The caller vouches that `grains` came from [`SettledBed::settle`] of
    /// this `spec`.
    pub fn from_grains(
        spec: &BedSpec,
        grains: Vec<Grain>,
        settle_steps: usize,
        final_max_speed_m_s: f64,
    ) -> Result<SettledBed, TestbedError> {
        spec.validate()?;
        let ok = grains.iter().all(|g| g.position.iter().chain(&g.rotation).all(|v| v.is_finite()) && g.diameter > 0.0);
        if grains.is_empty() || !ok {
            return Err(TestbedError::InvalidBed {
                what: "cached grains are empty or not finite; delete the cache".into(),
            });
        }
        let surface = surface_height(&grains, spec.size_m, spec.material.grain_diameter_m);
        let objects = spec.objects.iter().map(|o| PlacedObject::new(o.clone(), spec.fill_height_m)).collect();
        Ok(SettledBed {
            spec: spec.clone(),
            grains,
            surface_height_m: surface,
            objects,
            settle_steps,
            final_max_speed_m_s,
        })
    }

    /// Pours the grains on a jittered lattice (no overlaps), then lets them fall and settle
    /// under gravity with every grain dynamic, quenching their velocities every
    /// `sim.quench_every` steps once landed, until 99.5 % are slower than
    /// `sim.settle_speed_m_s` or `sim.max_settle_steps` ran out. Deterministic for a spec.
    pub fn settle(spec: &BedSpec) -> Result<SettledBed, TestbedError> {
        Self::settle_with(spec, |_, _| true)
    }

    /// [`SettledBed::settle`], calling `keep_going(step, max_steps)` every 25 steps; settling
    /// stops with [`TestbedError::Interrupted`] when it returns false (Ctrl-C).
    pub fn settle_with(
        spec: &BedSpec,
        mut keep_going: impl FnMut(usize, usize) -> bool,
    ) -> Result<SettledBed, TestbedError> {
        spec.validate()?;
        let m = &spec.material;
        let mut rng = SplitMix64::new(spec.seed, 1);
        let [lx, ly, lz] = spec.size_m;
        let d0 = m.grain_diameter_m;
        let dmax = d0 * (1.0 + m.diameter_spread);
        let pitch = m.grain_length(dmax) * 1.02;

        // How many grains make the fill: solid fraction x (box volume - objects).
        let provisional: Vec<PlacedObject> =
            spec.objects.iter().map(|o| PlacedObject::new(o.clone(), spec.fill_height_m)).collect();
        let objects_volume: f64 = provisional
            .iter()
            .map(|o| {
                let (zb, zt) = (o.z_bottom_m.max(0.0), o.z_top_m.min(spec.fill_height_m));
                let full = o.z_top_m - o.z_bottom_m;
                if full <= 0.0 || zt <= zb {
                    0.0
                } else {
                    o.spec.shape.volume(spec.fill_height_m) * (zt - zb) / full
                }
            })
            .sum();
        let mean_v = m.grain_volume(d0) * (1.0 + m.diameter_spread.powi(2)); // E[d^3] ≈ d0^3 (1 + s^2)
        let n_target = ((PACKING_FRACTION * (lx * ly * spec.fill_height_m - objects_volume)) / mean_v).round() as usize;

        // Lattice sites, layer by layer, alternate layers shifted by half a pitch.
        let nx = ((lx - pitch) / pitch).floor() as usize + 1;
        let ny = ((ly - pitch) / pitch).floor() as usize + 1;
        let mut grains = Vec::with_capacity(n_target);
        let mut layer = 0usize;
        'fill: loop {
            let z = pitch / 2.0 + layer as f64 * pitch;
            if z + pitch / 2.0 > 4.0 * lz {
                // The pour would overflow far above the wall: the fill cannot be reached.
                return Err(TestbedError::InvalidBed {
                    what: format!("cannot pour {n_target} grains into size_m = {:?}; lower fill_height_m", spec.size_m),
                });
            }
            let shift = if layer % 2 == 1 { pitch / 2.0 } else { 0.0 };
            for j in 0..ny {
                for i in 0..nx {
                    let mut x = pitch / 2.0 + i as f64 * pitch + shift;
                    let mut y = pitch / 2.0 + j as f64 * pitch + shift;
                    if x > lx - pitch / 2.0 || y > ly - pitch / 2.0 {
                        continue;
                    }
                    x += rng.range(-0.01, 0.01) * pitch;
                    y += rng.range(-0.01, 0.01) * pitch;
                    // Keep out of the objects (as placed for a surface at the fill height).
                    let clear = provisional.iter().all(|o| {
                        let c = o.spec.shape.center_xy();
                        o.horizontal_distance([x, y], c, z - pitch, z + pitch).is_none_or(|dist| dist > pitch)
                    });
                    let d = d0 * (1.0 + m.diameter_spread * rng.range(-1.0, 1.0));
                    // Random orientation (uniform quaternion, Shoemake 1992).
                    let (u1, u2, u3) = (rng.uniform(), rng.uniform(), rng.uniform());
                    let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
                    let tau = 2.0 * std::f64::consts::PI;
                    let q = [
                        (a * (tau * u2).sin()) as f32,
                        (a * (tau * u2).cos()) as f32,
                        (b * (tau * u3).sin()) as f32,
                        (b * (tau * u3).cos()) as f32,
                    ];
                    if !clear {
                        continue;
                    }
                    grains.push(Grain { position: [x as f32, y as f32, z as f32], rotation: q, diameter: d as f32 });
                    if grains.len() >= n_target {
                        break 'fill;
                    }
                }
            }
            layer += 1;
        }

        // Settle with everything dynamic.
        // While pouring, the walls reach above the highest grain (the loose pour stands
        // higher than the settled fill).
        let pour_top = grains.iter().map(|g| g.position[2] as f64).fold(0.0, f64::max) + pitch;
        let mut world = World::new(spec, spec.sim.settle_dt_s, spec.sim.settle_substeps, SETTLE_PREDICTION_DISTANCE);
        world.add_box(spec, lz.max(pour_top));
        world.add_objects(&provisional);
        let handles: Vec<RigidBodyHandle> = grains.iter().map(|g| world.add_grain(m, g, true)).collect();
        let min_steps = ((2.0 * (lz.min(2.0 * spec.fill_height_m)) / 9.81).sqrt() / spec.sim.settle_dt_s) as usize + 10;
        let (steps, vmax) =
            settle_loop(&mut world, &handles, spec, min_steps, spec.sim.max_settle_steps, &mut keep_going)?;
        let settled: Vec<Grain> =
            handles.iter().zip(&grains).map(|(h, g)| grain_of(&world.w.bodies[*h], g.diameter)).collect();
        let surface = surface_height(&settled, spec.size_m, d0);
        let objects = spec.objects.iter().map(|o| PlacedObject::new(o.clone(), spec.fill_height_m)).collect();
        Ok(SettledBed {
            spec: spec.clone(),
            grains: settled,
            surface_height_m: surface,
            objects,
            settle_steps: steps,
            final_max_speed_m_s: vmax,
        })
    }
}

/// Steps `world` until the 99.5th percentile of the speed of the grains `handles` falls
/// below `sim.settle_speed_m_s` (checked from `min_steps` on) or `max_steps` ran out,
/// quenching their velocities every `sim.quench_every` steps from `min_steps` on. Calls
/// `keep_going(step, max_steps)` every 25 steps. Returns (steps, final 99.5th-percentile speed).
fn settle_loop(
    world: &mut World,
    handles: &[RigidBodyHandle],
    spec: &BedSpec,
    min_steps: usize,
    max_steps: usize,
    keep_going: &mut impl FnMut(usize, usize) -> bool,
) -> Result<(usize, f64), TestbedError> {
    let mut steps = 0;
    let mut vmax = f64::INFINITY;
    let speed = |world: &World, h: &RigidBodyHandle| world.w.bodies[*h].linvel().length() as f64;
    while steps < max_steps {
        world.w.step();
        steps += 1;
        if steps % 25 == 0 && !keep_going(steps, max_steps) {
            return Err(TestbedError::Interrupted);
        }
        if spec.sim.quench_every > 0 && steps >= min_steps && steps % spec.sim.quench_every == 0 {
            // Kinetic-energy quench: drain the rattling of the pile so it reaches a
            // resting packing in hundreds of steps instead of thousands.
            for h in handles {
                let rb = &mut world.w.bodies[*h];
                rb.set_linvel(Vector::ZERO, false);
                rb.set_angvel(Vector::ZERO, false);
            }
        }
        if steps >= min_steps && steps % 25 == 24 {
            // The 99.5th percentile of speed: a few surface grains rocking in their
            // pockets must not hold up the whole bed.
            let mut v: Vec<f64> = handles.iter().map(|h| speed(world, h)).collect();
            v.sort_by(|a, b| a.total_cmp(b));
            vmax = v.get((v.len() * 995 / 1000).min(v.len().saturating_sub(1))).copied().unwrap_or(0.0);
            if vmax < spec.sim.settle_speed_m_s {
                break;
            }
        }
    }
    if !vmax.is_finite() {
        vmax = handles.iter().map(|h| speed(world, h)).fold(0.0, f64::max);
    }
    Ok((steps, vmax))
}

/// Most steps a burial's resettling may take (4 s at the settling step of 4 ms).
const BURY_MAX_STEPS: usize = 1000;
/// Grains within this many grain diameters (horizontally) of a buried object resettle.
const BURY_REACH_DIAMETERS: f64 = 4.0;

impl SettledBed {
    /// This bed with `objects` buried in it, as if dug in and covered again: the grains that
    /// overlap an object are removed, and the grains within 4 grain diameters of it (across,
    /// at any height) settle again with the object in place, the rest held fixed. A burial
    /// costs a fraction of a second to a few seconds, against tens of seconds for settling a
    /// new bed around the objects; the packing away from the objects is this bed's, grain for
    /// grain. The objects join any already in the bed and are placed as in a new bed (against
    /// the nominal fill height).
    pub fn bury(&self, objects: &[ObjectSpec]) -> Result<SettledBed, TestbedError> {
        self.bury_with(objects, |_, _| true)
    }

    /// [`SettledBed::bury`], calling `keep_going(step, max_steps)` every 25 steps.
    pub fn bury_with(
        &self,
        objects: &[ObjectSpec],
        mut keep_going: impl FnMut(usize, usize) -> bool,
    ) -> Result<SettledBed, TestbedError> {
        let mut spec = self.spec.clone();
        spec.objects.extend(objects.iter().cloned());
        spec.validate()?;
        let m = &spec.material;
        let all_placed: Vec<PlacedObject> =
            spec.objects.iter().map(|o| PlacedObject::new(o.clone(), spec.fill_height_m)).collect();
        let placed = &all_placed[self.spec.objects.len()..];
        // A grain overlaps an object when its bounding sphere reaches into the object's
        // footprint anywhere in the grain's height range.
        let overlap_or_reach = |g: &Grain, extra: f64| {
            let r = m.grain_length(g.diameter as f64) / 2.0;
            let z = g.position[2] as f64;
            placed.iter().any(|o| {
                let c = o.spec.shape.center_xy();
                let p = [g.position[0] as f64, g.position[1] as f64];
                let (lo, hi) = if extra > 0.0 { (f64::NEG_INFINITY, f64::INFINITY) } else { (z - r, z + r) };
                o.horizontal_distance(p, c, lo, hi).is_some_and(|d| d < r + extra)
            })
        };
        let kept: Vec<Grain> = self.grains.iter().filter(|g| !overlap_or_reach(g, 0.0)).copied().collect();
        let reach = BURY_REACH_DIAMETERS * m.grain_diameter_m;
        let mut world = World::new(&spec, spec.sim.settle_dt_s, spec.sim.settle_substeps, SETTLE_PREDICTION_DISTANCE);
        world.add_box(&spec, spec.size_m[2]);
        // The objects hold still while the grains settle around them (a heavy object would
        // sink into the gap under it, and the bed records objects at their placed poses).
        let held: Vec<PlacedObject> = all_placed
            .iter()
            .map(|o| {
                let mut o = o.clone();
                o.spec.density_kg_m3 = None;
                o
            })
            .collect();
        world.add_objects(&held);
        let mut moving = Vec::new();
        let handles: Vec<(RigidBodyHandle, bool)> = kept
            .iter()
            .map(|g| {
                let dynamic = overlap_or_reach(g, reach);
                let h = world.add_grain(m, g, dynamic);
                if dynamic {
                    moving.push(h);
                }
                (h, dynamic)
            })
            .collect();
        let (steps, vmax) = if moving.is_empty() {
            (0, 0.0)
        } else {
            settle_loop(&mut world, &moving, &spec, 50, BURY_MAX_STEPS, &mut keep_going)?
        };
        let grains: Vec<Grain> = handles
            .iter()
            .zip(&kept)
            .map(|((h, dynamic), g)| if *dynamic { grain_of(&world.w.bodies[*h], g.diameter) } else { *g })
            .collect();
        let surface = surface_height(&grains, spec.size_m, m.grain_diameter_m);
        Ok(SettledBed {
            grains,
            surface_height_m: surface,
            objects: all_placed,
            settle_steps: self.settle_steps + steps,
            final_max_speed_m_s: vmax.max(self.final_max_speed_m_s),
            spec,
        })
    }
}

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
    /// Reach of the dynamic region ahead of the probe, m. `None`: 1.5 x depth + 2 grains
    /// (7 cm at 4 cm deep in sand), beyond the failure wedge's measured reach (1.56 depths
    /// in sand, 6.2 cm); the mean drag is the same within 3 % for reaches of 7 to 13 cm, and
    /// a 7 cm region costs 0.82 of an 8 cm one.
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
    /// Grains inside the region at the last update (the rest of the dynamic ones are still
    /// moving outside it).
    pub n_inside: usize,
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
        let active_radius = opts.active_radius_m.unwrap_or((1.5 * opts.depth_m + 2.0 * d).max(r_p + 3.0 * d));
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
            n_inside: 0,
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
            run.world.w.step();
            run.steps += 1;
        }
        run.tip_z = tip_z;
        let rest_steps = (run.opts.rest_s / dt).round() as usize;
        for _ in 0..rest_steps {
            run.move_probe([x0, y0], tip_z);
            run.world.w.step();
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
        self.n_inside = 0;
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
                self.n_inside += 1;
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

    /// Moves the probe one sample (one physics step at dt = 16 ms) in a straight line to `xy`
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
            self.world.w.step();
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

    /// Grain centres at the start of the run (the settled bed).
    pub fn initial_positions(&self) -> &[[f32; 3]] {
        &self.initial
    }

    /// Probe position (x, y) and tip height z, m.
    pub fn probe_position(&self) -> [f64; 3] {
        [self.xy[0], self.xy[1], self.tip_z]
    }

    /// Physics steps so far (insertion included).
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
    use super::*;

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
        // 8 cm of drag through a region reaching 3.25 cm ahead and 1.4 cm behind: most grains
        // it made dynamic on the way are frozen again behind it.
        let (now, _) = run.dynamic_grains();
        let made_dynamic = (run.switches() as usize + now) / 2;
        assert!(now * 2 < made_dynamic, "{now} dynamic now of {made_dynamic} made dynamic");
        assert!(now < bed.grains.len() / 3, "{now} of {}", bed.grains.len());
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
        let opts = RunOptions { depth_m: 0.024, start_xy_m: [0.016, 0.025], ..RunOptions::default() };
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
    fn burying_removes_the_grains_in_the_way_and_keeps_the_rest() {
        let bed = SettledBed::settle(&BedSpec { size_m: [0.10, 0.05, 0.05], ..tiny(3) }).unwrap();
        let cyl = ObjectSpec {
            shape: ObjectShape::Cylinder {
                center_xy_m: [0.05, 0.025],
                radius_m: 0.008,
                top_depth_m: 0.005,
                height_m: None,
            },
            density_kg_m3: None,
        };
        let buried = bed.bury(std::slice::from_ref(&cyl)).unwrap();
        assert_eq!(buried.spec.objects, vec![cyl.clone()]);
        assert_eq!(buried.objects.len(), 1);
        let o = &buried.objects[0];
        let m = &bed.spec.material;
        // As many grains went as the solid fraction of the object's volume, give or take the
        // grains cut by its surface.
        let removed = (bed.grains.len() - buried.grains.len()) as f64;
        let expect =
            PACKING_FRACTION * o.spec.shape.volume(bed.spec.fill_height_m) / m.grain_volume(m.grain_diameter_m);
        assert!(removed > 0.7 * expect && removed < 2.5 * expect, "removed {removed}, expected about {expect}");
        // No grain is left inside the object.
        let c = o.spec.shape.center_xy();
        for g in &buried.grains {
            let z = g.position[2] as f64;
            if let Some(d) = o.horizontal_distance([g.position[0] as f64, g.position[1] as f64], c, z, z) {
                assert!(d > 0.3 * g.diameter as f64 / 2.0, "a grain's centre is {d} m from the cylinder's side");
            }
        }
        // Far from it, the packing is the old one grain for grain; near it, grains moved.
        let reach = (BURY_REACH_DIAMETERS + 1.0) * m.grain_diameter_m;
        let far = |g: &Grain| {
            o.horizontal_distance([g.position[0] as f64, g.position[1] as f64], c, f64::NEG_INFINITY, f64::INFINITY)
                .is_some_and(|d| d > reach)
        };
        let n_far = buried.grains.iter().filter(|g| far(g)).count();
        assert!(n_far > 100, "{n_far}");
        assert!(buried.grains.iter().filter(|g| far(g)).all(|g| bed.grains.contains(g)));
        let moved = buried.grains.iter().filter(|g| !far(g) && !bed.grains.contains(g)).count();
        assert!(moved > 0);
        assert!(buried.final_max_speed_m_s < bed.spec.sim.settle_speed_m_s.max(bed.final_max_speed_m_s) + 1e-12);
        assert!((buried.surface_height_m - bed.surface_height_m).abs() < m.grain_diameter_m);
        // The probe sees it: the gap closes as it approaches.
        let opts = RunOptions { depth_m: 0.015, start_xy_m: [0.012, 0.025], ..RunOptions::default() };
        let mut run = ProbeRun::new(&buried, opts).unwrap();
        let g0 = run.gap();
        run.advance([0.015, 0.025]).unwrap();
        assert!((g0 - (0.05 - 0.008 - 0.012 - PROBE_DIAMETER_M / 2.0)).abs() < 1e-6, "{g0}");
        assert!(run.gap() < g0);
        // An object outside the bed is an error, and the bed is unchanged.
        let mut out = cyl.clone();
        out.shape =
            ObjectShape::Cylinder { center_xy_m: [0.095, 0.025], radius_m: 0.008, top_depth_m: 0.005, height_m: None };
        assert!(matches!(bed.bury(&[out]), Err(TestbedError::InvalidObject { .. })));
    }

    #[test]
    fn bad_depth_and_path_are_errors() {
        let bed = SettledBed::settle(&tiny(0)).unwrap();
        let deep = RunOptions { depth_m: 0.05, start_xy_m: [0.02, 0.025], ..RunOptions::default() };
        assert!(matches!(ProbeRun::new(&bed, deep), Err(TestbedError::InvalidDepth { .. })));
        let nan = RunOptions { depth_m: 0.01, start_xy_m: [f64::NAN, 0.025], ..RunOptions::default() };
        assert!(matches!(ProbeRun::new(&bed, nan), Err(TestbedError::InvalidPath { index: 0, .. })));
        let interrupted = SettledBed::settle_with(&tiny(0), |_, _| false);
        assert_eq!(interrupted.err(), Some(TestbedError::Interrupted));
    }
}
