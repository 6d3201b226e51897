//! Pouring and settling a bed, and a settled bed rebuilt from cached grains.

use rapier3d::prelude::*;

use super::world::{grain_of, World};
use super::{BedSpec, Grain, SettledBed};
use crate::material::ClumpShape;
use crate::rng::SplitMix64;
use crate::TestbedError;

/// Solid fraction of a random loose packing of frictional grains (≈ 0.55–0.60): what a
/// burial's tests expect an object to displace.
#[cfg(test)]
pub(super) const PACKING_FRACTION: f64 = 0.58;
/// Solid fraction the pour is sized for: above what any preset settles to (0.58–0.70 over a
/// whole box, walls included), so the settled grains stand above the fill height and the
/// strike-off levels them at it.
pub(super) const POUR_PACKING_FRACTION: f64 = 0.76;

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

    /// Pours more grains than the fill needs by random sequential insertion (no lattice, no
    /// overlaps: see [`pour`]), lets them fall and settle
    /// under gravity with every grain dynamic, quenching their velocities every
    /// `sim.quench_every` steps once landed, until 99.5 % are slower than
    /// `sim.settle_speed_m_s` or `sim.max_settle_steps` ran out, and strikes off the grains
    /// whose centres lie above the fill height. Deterministic for a spec.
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
        let shapes = m.shapes();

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
        let n_target =
            ((POUR_PACKING_FRACTION * (lx * ly * spec.fill_height_m - objects_volume)) / mean_v).round() as usize;
        let grains = pour(spec, &shapes, &provisional, n_target, &mut rng)?;

        // Settle with everything dynamic.
        // While pouring, the walls reach above the highest grain (the loose pour stands
        // higher than the settled fill).
        let pour_top = grains.iter().map(|g| g.position[2] as f64).fold(0.0, f64::max)
            + m.grain_length(d0 * (1.0 + m.diameter_spread));
        let mut world =
            World::new(spec, spec.sim.settle_dt_s, spec.sim.settle_substeps, spec.sim.settle_prediction_distance);
        world.add_box(spec, lz.max(pour_top));
        world.add_objects(&provisional);
        let handles: Vec<RigidBodyHandle> = grains.iter().map(|g| world.add_grain(m, g, true)).collect();
        let min_steps = ((2.0 * (lz.min(2.0 * spec.fill_height_m)) / 9.81).sqrt() / spec.sim.settle_dt_s) as usize + 10;
        let (steps, vmax) =
            settle_loop(&mut world, &handles, spec, min_steps, spec.sim.max_settle_steps, &mut keep_going)?;
        // Strike-off, as a laboratory levels a bed: the grains whose centres settled above the
        // fill height are taken away.
        let settled: Vec<Grain> = handles
            .iter()
            .zip(&grains)
            .map(|(h, g)| grain_of(&world.w.bodies[*h], g))
            .filter(|g| (g.position[2] as f64) <= spec.fill_height_m)
            .collect();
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

/// Centres and radii, in the bed's frame, of the spheres of grain `g` (shapes at unit size).
pub(super) fn balls_of<'a>(shapes: &'a [ClumpShape], g: &'a Grain) -> impl Iterator<Item = ([f64; 3], f64)> + 'a {
    let c = &shapes[(g.shape as usize).min(shapes.len() - 1)];
    let d = g.diameter as f64;
    let [qx, qy, qz, qw] = g.rotation.map(|v| v as f64);
    c.balls.iter().map(move |(p, r)| {
        // v' = v + 2 w (q x v) + 2 q x (q x v), q the vector part.
        let v = [p[0] * d, p[1] * d, p[2] * d];
        let t = [2.0 * (qy * v[2] - qz * v[1]), 2.0 * (qz * v[0] - qx * v[2]), 2.0 * (qx * v[1] - qy * v[0])];
        let rot = [
            v[0] + qw * t[0] + (qy * t[2] - qz * t[1]),
            v[1] + qw * t[1] + (qz * t[0] - qx * t[2]),
            v[2] + qw * t[2] + (qx * t[1] - qy * t[0]),
        ];
        let o = g.position.map(|v| v as f64);
        ([o[0] + rot[0], o[1] + rot[1], o[2] + rot[2]], r * d)
    })
}

/// The settled grains' spheres in world coordinates, binned by grain centre in cells as long as
/// the longest grain: a grain's spheres lie within half its length of its centre, so a point
/// inside a grain, or a grain touching it, is at most one cell away on each axis, and the 27
/// cells around it hold every grain it can be in or touch.
struct GrainGrid {
    cell: f64,
    cells: std::collections::HashMap<(i64, i64, i64), Vec<usize>>,
    balls: Vec<Vec<([f64; 3], f64)>>,
}

impl GrainGrid {
    fn new(bed: &SettledBed) -> Self {
        let m = &bed.spec.material;
        let shapes = m.shapes();
        // The bed's own grains, not the material's nominal largest: a bed from cached grains
        // may hold others.
        let longest = bed.grains.iter().map(|g| m.grain_length(g.diameter as f64)).fold(0.0, f64::max);
        let cell = longest.max(m.grain_length(m.grain_diameter_m));
        let mut grid = GrainGrid { cell, cells: Default::default(), balls: Vec::with_capacity(bed.grains.len()) };
        for (i, g) in bed.grains.iter().enumerate() {
            let k = grid.key(g.position.map(|v| v as f64));
            grid.cells.entry(k).or_default().push(i);
            grid.balls.push(balls_of(&shapes, g).collect());
        }
        grid
    }

    fn key(&self, p: [f64; 3]) -> (i64, i64, i64) {
        let f = |v: f64| (v / self.cell).floor() as i64;
        (f(p[0]), f(p[1]), f(p[2]))
    }

    /// The grains whose centres lie in the 27 cells around `p`'s.
    fn near(&self, p: [f64; 3]) -> impl Iterator<Item = usize> + '_ {
        let (a, b, c) = self.key(p);
        (-1..=1)
            .flat_map(move |da| (-1..=1).flat_map(move |db| (-1..=1).map(move |dc| (a + da, b + db, c + dc))))
            .filter_map(|k| self.cells.get(&k))
            .flatten()
            .copied()
    }
}

fn dist(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// Most points [`SettledBed::solid_fraction`] takes (about a minute of a core in a large bed).
pub const MAX_SOLID_FRACTION_POINTS: usize = 1_000_000_000;

impl SettledBed {
    /// Overlap of the grains' spheres where they touch: (mean, largest) over the touching pairs
    /// of spheres of different grains, as fractions of the mean grain diameter, and the number
    /// of touching pairs. Soft contacts carry load by overlapping; a converged bed keeps the mean
    /// small (the validation suite's band: <= 0.5 %).
    pub fn overlap_stats(&self) -> (f64, f64, usize) {
        let d0 = self.spec.material.grain_diameter_m;
        let grid = GrainGrid::new(self);
        let (mut sum, mut max, mut n) = (0.0, 0.0f64, 0usize);
        for (i, g) in self.grains.iter().enumerate() {
            for j in grid.near(g.position.map(|v| v as f64)).filter(|&j| j > i) {
                for (c1, r1) in &grid.balls[i] {
                    for (c2, r2) in &grid.balls[j] {
                        let o = r1 + r2 - dist(c1, c2);
                        if o > 0.0 {
                            sum += o;
                            max = max.max(o);
                            n += 1;
                        }
                    }
                }
            }
        }
        if n == 0 {
            return (0.0, 0.0, 0);
        }
        (sum / n as f64 / d0, max / d0, n)
    }

    /// The solid fraction of the box `lo`–`hi` by Monte Carlo over `n_points` uniform points
    /// (seeded): (the share of points inside some grain, the mean number of grains a point is
    /// inside). The first is the volume the grains fill, each place once; the second counts a
    /// place where two grains overlap twice, as a sum of the grains' volumes does. Their
    /// difference is the share of the box where grains overlap (a soft contact's overlap). A
    /// grain's own spheres overlap each other, and count once.
    pub fn solid_fraction(
        &self,
        lo: [f64; 3],
        hi: [f64; 3],
        n_points: usize,
        seed: u64,
    ) -> Result<(f64, f64), TestbedError> {
        let ordered = (0..3).all(|k| lo[k].is_finite() && hi[k].is_finite() && lo[k] < hi[k]);
        if !ordered || !(1..=MAX_SOLID_FRACTION_POINTS).contains(&n_points) {
            return Err(TestbedError::InvalidOption {
                what: format!(
                    "solid_fraction needs a box with lo < hi on each axis and 1 to {MAX_SOLID_FRACTION_POINTS} \
                     points, got {lo:?}, {hi:?}, {n_points} points"
                ),
            });
        }
        let grid = GrainGrid::new(self);
        let mut rng = SplitMix64::new(seed, 11);
        let (mut covered, mut grains) = (0usize, 0usize);
        for _ in 0..n_points {
            let p = [rng.range(lo[0], hi[0]), rng.range(lo[1], hi[1]), rng.range(lo[2], hi[2])];
            let k = grid.near(p).filter(|&i| grid.balls[i].iter().any(|(c, r)| dist(c, &p) < *r)).count();
            covered += usize::from(k > 0);
            grains += k;
        }
        Ok((covered as f64 / n_points as f64, grains as f64 / n_points as f64))
    }
}

/// Random sequential insertion of `n` grains into the box, bottom up: each grain (its size,
/// shape and orientation drawn first) is tried at up to 100 uniformly random places in a slab
/// two grains high, and kept at the first where none of its spheres overlaps a sphere of an
/// earlier grain (with 1 % of a grain of clearance), a wall or an object; when 100 tries fail
/// the slab rises by a quarter grain. The slab fills close to the jamming density of random
/// sequential insertion (about 0.38 for spheres), with no lattice: the settled bed is a random
/// packing, not a crystal.
fn pour(
    spec: &BedSpec,
    shapes: &[ClumpShape],
    objects: &[crate::object::PlacedObject],
    n: usize,
    rng: &mut SplitMix64,
) -> Result<Vec<Grain>, TestbedError> {
    use std::collections::HashMap;
    let m = &spec.material;
    let [lx, ly, lz] = spec.size_m;
    let d0 = m.grain_diameter_m;
    let lmax = m.grain_length(d0 * (1.0 + m.diameter_spread));
    let cell = lmax;
    let key = |p: [f64; 3]| ((p[0] / cell).floor() as i64, (p[1] / cell).floor() as i64, (p[2] / cell).floor() as i64);
    let mut grid: HashMap<(i64, i64, i64), Vec<usize>> = HashMap::new();
    let mut grains: Vec<Grain> = Vec::with_capacity(n);
    let mut z_lo = lmax / 2.0;
    let slab = 2.0 * lmax;
    let tau = 2.0 * std::f64::consts::PI;
    while grains.len() < n {
        let d = d0 * (1.0 + m.diameter_spread * rng.range(-1.0, 1.0));
        let shape = (rng.next_u64() % shapes.len() as u64) as u16;
        // Random orientation (uniform quaternion, Shoemake 1992).
        let (u1, u2, u3) = (rng.uniform(), rng.uniform(), rng.uniform());
        let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
        let q = [
            (a * (tau * u2).sin()) as f32,
            (a * (tau * u2).cos()) as f32,
            (b * (tau * u3).sin()) as f32,
            (b * (tau * u3).cos()) as f32,
        ];
        let half = m.grain_length(d) / 2.0;
        let mut placed = false;
        while !placed {
            if z_lo + slab > 4.0 * lz {
                // The pour would overflow far above the wall: the fill cannot be reached.
                return Err(TestbedError::InvalidBed {
                    what: format!("cannot pour {n} grains into size_m = {:?}; lower fill_height_m", spec.size_m),
                });
            }
            for _ in 0..100 {
                let p =
                    [rng.range(half, lx - half), rng.range(half, ly - half), rng.range(z_lo.max(half), z_lo + slab)];
                let g = Grain { position: p.map(|v| v as f32), rotation: q, diameter: d as f32, shape };
                let clear_of_objects = objects.iter().all(|o| {
                    let c = o.spec.shape.center_xy();
                    o.horizontal_distance([p[0], p[1]], c, p[2] - half, p[2] + half).is_none_or(|dist| dist > half)
                });
                if !clear_of_objects {
                    continue;
                }
                let (i, j, k) = key(p);
                let mine: Vec<([f64; 3], f64)> = balls_of(shapes, &g).collect();
                let clear = (-1..=1).all(|di| {
                    (-1..=1).all(|dj| {
                        (-1..=1).all(|dk| {
                            grid.get(&(i + di, j + dj, k + dk)).is_none_or(|ids| {
                                ids.iter().all(|&o| {
                                    balls_of(shapes, &grains[o]).all(|(c2, r2)| {
                                        mine.iter().all(|(c1, r1)| {
                                            let dist2 = (c1[0] - c2[0]).powi(2)
                                                + (c1[1] - c2[1]).powi(2)
                                                + (c1[2] - c2[2]).powi(2);
                                            dist2 > (r1 + r2 + 0.01 * d0).powi(2)
                                        })
                                    })
                                })
                            })
                        })
                    })
                });
                if clear {
                    grid.entry((i, j, k)).or_default().push(grains.len());
                    grains.push(g);
                    placed = true;
                    break;
                }
            }
            if !placed {
                z_lo += lmax / 4.0;
            }
        }
    }
    Ok(grains)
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
        world.step();
        steps += 1;
        if steps % 25 == 0 && !keep_going(steps, max_steps) {
            return Err(TestbedError::Interrupted);
        }
        if spec.sim.quench_every > 0 && steps >= min_steps && steps % spec.sim.quench_every == 0 {
            // Kinetic-energy quench: drain the rattling of the pile so it reaches a
            // resting packing in a second or two of settling instead of many.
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
    fn the_pour_has_no_overlaps_and_no_lattice() {
        let spec = tiny(5);
        let shapes = spec.material.shapes();
        let n = 600;
        let grains = pour(&spec, &shapes, &[], n, &mut SplitMix64::new(5, 1)).unwrap();
        assert_eq!(grains.len(), n);
        let balls: Vec<Vec<([f64; 3], f64)>> = grains.iter().map(|g| balls_of(&shapes, g).collect()).collect();
        for i in 0..n {
            for (c, r) in &balls[i] {
                assert!(c[0] >= r - 1e-6 && c[1] >= r - 1e-6 && c[2] >= r - 1e-6, "a sphere pokes through the box");
                assert!(c[0] <= spec.size_m[0] - r + 1e-6 && c[1] <= spec.size_m[1] - r + 1e-6);
            }
            for j in i + 1..n {
                for (c1, r1) in &balls[i] {
                    for (c2, r2) in &balls[j] {
                        let dist = ((c1[0] - c2[0]).powi(2) + (c1[1] - c2[1]).powi(2) + (c1[2] - c2[2]).powi(2)).sqrt();
                        assert!(dist > r1 + r2, "grains {i} and {j} overlap");
                    }
                }
            }
        }
        // No lattice: the x positions fill their range evenly (a lattice puts them on a few
        // columns), and sizes and shapes vary.
        let mut hist = [0usize; 20];
        for g in &grains {
            hist[((g.position[0] as f64 / spec.size_m[0]) * 20.0).min(19.0) as usize] += 1;
        }
        assert!(hist[1..19].iter().all(|&k| k > n / 40), "{hist:?}");
        assert!(grains.iter().any(|g| g.shape != grains[0].shape));
        assert!(grains.iter().any(|g| (g.diameter - grains[0].diameter).abs() > 1e-4));
    }

    #[test]
    fn the_solid_fraction_counts_an_overlap_once_and_a_grains_own_spheres_once() {
        use crate::material::GrainShape;
        let grain = |x: f32, shape: u16| Grain {
            position: [x, 0.02, 0.02],
            rotation: [0.0, 0.0, 0.0, 1.0],
            diameter: 0.006,
            shape,
        };
        let mut spec = tiny(0);
        spec.size_m = [0.1, 0.1, 0.05];
        spec.material.shape = GrainShape::Sphere;
        // Two spheres of radius 3 mm, 5 mm apart: a lens of π·1²·(25 + 60)/60 mm³ = 4.45 mm³.
        let two = SettledBed::from_grains(&spec, vec![grain(0.02, 0), grain(0.025, 0)], 0, 0.0).unwrap();
        let (lo, hi) = ([0.0155, 0.0155, 0.0155], [0.0315, 0.0245, 0.0245]); // 16 × 9 × 9 mm
        let (net, counted) = two.solid_fraction(lo, hi, 400_000, 7).unwrap();
        let ball = 4.0 / 3.0 * std::f64::consts::PI * 27.0;
        let lens = std::f64::consts::PI * 85.0 / 60.0;
        let box_mm3 = 16.0 * 9.0 * 9.0;
        // standard errors: 0.0006 on each, 0.0001 on their difference (the overlap's share)
        assert!((counted - 2.0 * ball / box_mm3).abs() < 0.003, "{counted}");
        assert!((net - (2.0 * ball - lens) / box_mm3).abs() < 0.003, "{net}");
        assert!(((counted - net) - lens / box_mm3).abs() < 0.0006, "{}", counted - net);
        // A two-sphere clump alone: its own spheres overlap, and that is no overlap of grains.
        spec.material.shape = GrainShape::Clump { aspect: 1.5 };
        let clump = SettledBed::from_grains(&spec, vec![grain(0.0235, 0)], 0, 0.0).unwrap();
        let (net, counted) = clump.solid_fraction(lo, hi, 400_000, 7).unwrap();
        assert_eq!(net, counted);
        let volume = spec.material.grain_volume(0.006) * 1e9;
        assert!((net - volume / box_mm3).abs() < 0.003, "{net} vs {}", volume / box_mm3);
        // A box that is not one, or no points: a typed error.
        assert!(matches!(two.solid_fraction(hi, lo, 10, 0), Err(TestbedError::InvalidOption { .. })));
        assert!(matches!(two.solid_fraction(lo, hi, 0, 0), Err(TestbedError::InvalidOption { .. })));
        assert!(two.solid_fraction(lo, hi, MAX_SOLID_FRACTION_POINTS + 1, 0).is_err());
        assert!(two.solid_fraction([f64::NAN, 0.0, 0.0], hi, 10, 0).is_err());
    }

    #[test]
    fn the_grid_finds_every_grain_a_point_is_in_even_the_longest_at_a_cells_face() {
        use crate::material::GrainShape;
        // Cassia seed's clumps (aspect 1.6), the largest of their spread and larger, long axes
        // along x, centres either side of cell faces: a brute force over every grain agrees.
        let mut spec = tiny(0);
        spec.size_m = [0.1, 0.1, 0.05];
        spec.material.shape = GrainShape::Clump { aspect: 1.6 };
        let m = &spec.material;
        let big = (m.grain_diameter_m * (1.0 + m.diameter_spread)) as f32;
        let cell = m.grain_length(big as f64) as f32;
        let at =
            |x: f32, d: f32| Grain { position: [x, 0.02, 0.02], rotation: [0.0, 0.0, 0.0, 1.0], diameter: d, shape: 0 };
        let grains = vec![
            at(4.0 * cell - 0.001, big),
            at(4.0 * cell + 0.45 * cell, big),
            at(6.0 * cell - 0.0001, 2.5 * big), // reaching more than a nominal cell past its own
            at(7.5 * cell, big),
        ];
        let bed = SettledBed::from_grains(&spec, grains, 0, 0.0).unwrap();
        let grid = GrainGrid::new(&bed);
        let mut rng = SplitMix64::new(3, 0);
        let (mut inside, mut touching) = (0, 0);
        for _ in 0..20_000 {
            let p = [rng.range(3.0, 8.0) * cell as f64, rng.range(0.01, 0.03), rng.range(0.01, 0.03)];
            let brute: Vec<usize> =
                (0..grid.balls.len()).filter(|&i| grid.balls[i].iter().any(|(c, r)| dist(c, &p) < *r)).collect();
            let mut found: Vec<usize> =
                grid.near(p).filter(|&i| grid.balls[i].iter().any(|(c, r)| dist(c, &p) < *r)).collect();
            found.sort_unstable();
            assert_eq!(found, brute, "at {p:?}");
            inside += usize::from(!brute.is_empty());
            touching += usize::from(brute.len() > 1);
        }
        // The points probed grains and their overlaps.
        assert!(inside > 1000 && touching > 10, "{inside} {touching}");
        // Each grain finds its overlapping neighbour across the cell face.
        let (_, _, pairs) = bed.overlap_stats();
        assert!(pairs >= 2, "{pairs}");
    }

    #[test]
    fn settling_stops_when_asked_to() {
        let interrupted = SettledBed::settle_with(&tiny(0), |_, _| false);
        assert_eq!(interrupted.err(), Some(TestbedError::Interrupted));
    }
}
