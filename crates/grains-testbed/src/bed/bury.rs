//! Burying objects in a settled bed: dig the grains out, resettle those near the objects.

use rapier3d::prelude::*;

use super::settle::{settle_loop, surface_height};
use super::world::{grain_of, World};
use super::{Grain, SettledBed};
use crate::object::{ObjectSpec, PlacedObject};
use crate::TestbedError;

/// Longest a burial's resettling may take, s of settling steps.
const BURY_MAX_S: f64 = 4.0;
/// Shortest a burial's resettling takes before it may stop, s.
const BURY_MIN_S: f64 = 0.2;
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
        keep_going: impl FnMut(usize, usize) -> bool,
    ) -> Result<SettledBed, TestbedError> {
        self.dig(objects, false, keep_going)
    }

    /// A sham burial: the bed dug as [`SettledBed::bury`] digs it for `objects`, and filled
    /// again with the grains taken out instead of the objects (they are dropped back at random
    /// into the hole, no two overlapping), then the grains within 4 grain diameters settle as
    /// in a burial. The control of a trial: the same disturbance of the packing, no object. The
    /// bed's objects stay those it had.
    pub fn sham_bury(&self, objects: &[ObjectSpec]) -> Result<SettledBed, TestbedError> {
        self.dig(objects, true, |_, _| true)
    }

    fn dig(
        &self,
        objects: &[ObjectSpec],
        sham: bool,
        mut keep_going: impl FnMut(usize, usize) -> bool,
    ) -> Result<SettledBed, TestbedError> {
        let mut spec = self.spec.clone();
        spec.objects.extend(objects.iter().cloned());
        spec.validate()?;
        let m = &spec.material;
        let all_placed = spec.placed_objects();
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
        let mut kept: Vec<Grain> = self.grains.iter().filter(|g| !overlap_or_reach(g, 0.0)).copied().collect();
        if sham {
            // Fill the hole again with the grains dug out.
            let out: Vec<Grain> = self.grains.iter().filter(|g| overlap_or_reach(g, 0.0)).copied().collect();
            refill(&spec, placed, &mut kept, &out)?;
        }
        let reach = BURY_REACH_DIAMETERS * m.grain_diameter_m;
        let mut world =
            World::new(&spec, spec.sim.settle_dt_s, spec.sim.settle_substeps, spec.sim.settle_prediction_distance);
        world.add_box(&spec, spec.size_m[2]);
        // The objects hold still while the grains settle around them (a heavy object would
        // sink into the gap under it, and the bed records objects at their placed poses).
        let in_world: &[PlacedObject] = if sham { &all_placed[..self.spec.objects.len()] } else { &all_placed };
        let held: Vec<PlacedObject> = in_world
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
            let (min_steps, max_steps) = (spec.sim.settle_steps(BURY_MIN_S), spec.sim.settle_steps(BURY_MAX_S));
            settle_loop(&mut world, &moving, &spec, min_steps, max_steps, &mut keep_going)?
        };
        let grains: Vec<Grain> = handles
            .iter()
            .zip(&kept)
            .map(|((h, dynamic), g)| if *dynamic { grain_of(&world.w.bodies[*h], g) } else { *g })
            .collect();
        let surface = surface_height(&grains, spec.size_m, m.grain_diameter_m);
        let objects = if sham { all_placed[..self.spec.objects.len()].to_vec() } else { all_placed.clone() };
        Ok(SettledBed {
            grains,
            surface_height_m: surface,
            objects,
            settle_steps: self.settle_steps + steps,
            final_max_speed_m_s: vmax.max(self.final_max_speed_m_s),
            spec: if sham { self.spec.clone() } else { spec },
        })
    }
}

/// Drops the grains `out` (their sizes, shapes and orientations) back into the space of the
/// objects `holes`, at random places where none of their spheres overlaps a grain of `kept` or
/// one dropped before, rising above the surface when the hole is full (they then settle into
/// it). Appends them to `kept`.
fn refill(
    spec: &super::BedSpec,
    holes: &[PlacedObject],
    kept: &mut Vec<Grain>,
    out: &[Grain],
) -> Result<(), TestbedError> {
    use super::settle::balls_of;
    use crate::rng::SplitMix64;
    let m = &spec.material;
    let shapes = m.shapes();
    let mut rng = SplitMix64::new(spec.seed, 5);
    let d0 = m.grain_diameter_m;
    let overlaps = |g: &Grain, others: &[Grain]| {
        let mine: Vec<([f64; 3], f64)> = balls_of(&shapes, g).collect();
        let reach = m.grain_length(d0 * (1.0 + m.diameter_spread));
        others.iter().any(|o| {
            let dx = (o.position[0] - g.position[0]) as f64;
            let dy = (o.position[1] - g.position[1]) as f64;
            let dz = (o.position[2] - g.position[2]) as f64;
            dx * dx + dy * dy + dz * dz < reach * reach
                && balls_of(&shapes, o).any(|(c2, r2)| {
                    mine.iter().any(|(c1, r1)| {
                        (c1[0] - c2[0]).powi(2) + (c1[1] - c2[1]).powi(2) + (c1[2] - c2[2]).powi(2)
                            <= (r1 + r2 + 0.01 * d0).powi(2)
                    })
                })
        })
    };
    // Only the grains near the holes can collide with a dropped one.
    let near_holes = |g: &Grain| {
        holes.iter().any(|o| {
            let c = o.spec.shape.center_xy();
            o.horizontal_distance([g.position[0] as f64, g.position[1] as f64], c, f64::NEG_INFINITY, f64::INFINITY)
                .is_some_and(|dist| dist < 5.0 * d0)
        })
    };
    let mut local: Vec<Grain> = kept.iter().filter(|g| near_holes(g)).copied().collect();
    let [lx, ly, lz] = spec.size_m;
    // Above the surface the grains may land anywhere within 3 grains of the hole (they then
    // settle into it: the burial's resettling reaches 4 grains around it).
    let spread = 3.0 * d0;
    for (k, g0) in out.iter().enumerate() {
        let o = &holes[k % holes.len()];
        let c = o.spec.shape.center_xy();
        let half = m.grain_length(g0.diameter as f64) / 2.0;
        let mut z_top = spec.fill_height_m;
        let mut placed = false;
        while !placed {
            if z_top > 4.0 * lz {
                return Err(TestbedError::InvalidBed { what: "a sham burial could not drop its grains back".into() });
            }
            for _ in 0..200 {
                // A random point of the object's plan bounding box (widened above the surface),
                // inside its section below the surface.
                let above = z_top > spec.fill_height_m;
                let [w, h] = o.spec.shape.half_extent_xy();
                let (w, h) = if above { (w + spread, h + spread) } else { (w, h) };
                let z_lo = if above { spec.fill_height_m } else { o.z_bottom_m.max(half) };
                let p = [c[0] + rng.range(-w, w), c[1] + rng.range(-h, h), rng.range(z_lo, z_top.max(z_lo + half))];
                if p[0] < half || p[1] < half || p[0] > lx - half || p[1] > ly - half {
                    continue;
                }
                let inside = o.horizontal_distance([p[0], p[1]], c, p[2], p[2]).is_none_or(|dist| dist < 0.0)
                    || (above
                        && o.horizontal_distance([p[0], p[1]], c, f64::NEG_INFINITY, f64::INFINITY)
                            .is_none_or(|dist| dist < spread));
                if !inside {
                    continue;
                }
                let g = Grain { position: p.map(|v| v as f32), ..*g0 };
                if !overlaps(&g, &local) {
                    local.push(g);
                    kept.push(g);
                    placed = true;
                    break;
                }
            }
            z_top += d0;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::super::probe::{ProbeRun, RunOptions};
    use super::super::settle::PACKING_FRACTION;
    use super::super::{tiny, BedSpec, PROBE_DIAMETER_M};
    use super::*;
    use crate::object::ObjectShape;

    /// A 10 x 5 cm sand bed and a cylinder to dig into its middle.
    fn dug_bed() -> (SettledBed, ObjectSpec) {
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
        (bed, cyl)
    }

    #[test]
    fn burying_removes_the_grains_in_the_way_and_keeps_the_rest() {
        let (bed, cyl) = dug_bed();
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
    fn a_sham_burial_digs_and_refills_without_the_object() {
        let (bed, cyl) = dug_bed();
        let sham = bed.sham_bury(std::slice::from_ref(&cyl)).unwrap();
        let real = bed.bury(std::slice::from_ref(&cyl)).unwrap();
        // No object, every grain back, and the hole is full again.
        assert!(sham.objects.is_empty() && sham.spec.objects.is_empty());
        assert_eq!(sham.grains.len(), bed.grains.len());
        assert!(real.grains.len() < bed.grains.len());
        let o = &real.objects[0];
        let c = o.spec.shape.center_xy();
        let in_hole = |g: &&Grain| {
            let z = g.position[2] as f64;
            o.horizontal_distance([g.position[0] as f64, g.position[1] as f64], c, z, z).is_some_and(|d| d < 0.0)
        };
        let n_before = bed.grains.iter().filter(in_hole).count();
        let n_after = sham.grains.iter().filter(in_hole).count();
        assert!(n_after as f64 > 0.6 * n_before as f64, "{n_after} grains in the hole, {n_before} before");
        assert!((sham.surface_height_m - bed.surface_height_m).abs() < bed.spec.material.grain_diameter_m);
        // Far from the hole the packing is the old one.
        let reach = (BURY_REACH_DIAMETERS + 1.0) * bed.spec.material.grain_diameter_m;
        let far = |g: &&Grain| {
            o.horizontal_distance([g.position[0] as f64, g.position[1] as f64], c, f64::NEG_INFINITY, f64::INFINITY)
                .is_some_and(|d| d > reach)
        };
        assert!(sham.grains.iter().filter(far).all(|g| bed.grains.contains(g)));
        let (mean, _, _) = sham.overlap_stats();
        let (mean0, _, _) = bed.overlap_stats();
        assert!(mean < 2.0 * mean0 + 0.01, "overlap {mean} vs {mean0}");
    }
}
