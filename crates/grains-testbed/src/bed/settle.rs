//! Pouring and settling a bed, and a settled bed rebuilt from cached grains.

use rapier3d::prelude::*;

use super::world::{grain_of, World};
use super::{BedSpec, Grain, SettledBed};
use crate::rng::SplitMix64;
use crate::TestbedError;

/// Solid fraction of a settled random packing of frictional grains, used to choose how many
/// grains reach the fill height (random loose packing ≈ 0.55–0.60).
pub(super) const PACKING_FRACTION: f64 = 0.58;
/// Contact prediction distance while settling, in grain diameters (Rapier's default).
pub(super) const SETTLE_PREDICTION_DISTANCE: f64 = 0.02;

/// Median over columns of the highest grain top, away from the walls.
pub(super) fn surface_height(grains: &[Grain], size: [f64; 3], d: f64) -> f64 {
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
        Ok(SettledBed {
            spec: spec.clone(),
            grains,
            surface_height_m: surface,
            objects: spec.placed_objects(),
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
        let provisional = spec.placed_objects();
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
        Ok(SettledBed {
            spec: spec.clone(),
            grains: settled,
            surface_height_m: surface,
            objects: provisional,
            settle_steps: steps,
            final_max_speed_m_s: vmax,
        })
    }
}

/// Steps `world` until the 99.5th percentile of the speed of the grains `handles` falls
/// below `sim.settle_speed_m_s` (checked from `min_steps` on) or `max_steps` ran out,
/// quenching their velocities every `sim.quench_every` steps from `min_steps` on. Calls
/// `keep_going(step, max_steps)` every 25 steps. Returns (steps, final 99.5th-percentile speed).
pub(super) fn settle_loop(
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

#[cfg(test)]
mod tests {
    use super::super::tiny;
    use super::*;

    #[test]
    fn settling_stops_when_asked_to() {
        let interrupted = SettledBed::settle_with(&tiny(0), |_, _| false);
        assert_eq!(interrupted.err(), Some(TestbedError::Interrupted));
    }
}
