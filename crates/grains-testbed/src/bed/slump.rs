//! The slump test (dam break): a settled column released by taking away one wall, flowing out
//! over a rough floor. Its final slope is the bed's angle of repose, measured by the
//! validation suite (`grains validate-bed`).

use rapier3d::prelude::*;

use super::settle::settle_loop;
use super::world::{grain_of, v3, World};
use super::{Grain, SettledBed};
use crate::rng::SplitMix64;
use crate::TestbedError;

/// What a slump left: the grains at rest, the steps it took and the final speed.
#[derive(Clone, Debug)]
pub struct Slump {
    /// The grains after the flow stopped.
    pub grains: Vec<Grain>,
    /// Steps of `sim.settle_dt_s` the flow took.
    pub steps: usize,
    /// 99.5th percentile of grain speed at the end, m/s.
    pub final_max_speed_m_s: f64,
}

impl SettledBed {
    /// Releases this bed as a column: its +x wall is taken away and the grains flow out over a
    /// floor that runs `run_out_m` beyond it, between the bed's two side walls (extended), until
    /// 99.5 % of them are slower than `sim.settle_speed_m_s` (no quenching: the flow is free)
    /// or `max_steps` ran out. The run-out floor is rough: a layer of fixed balls of the grain
    /// diameter, half sunk, on a jittered grid. Objects are not allowed.
    pub fn slump(&self, run_out_m: f64, max_steps: usize) -> Result<Slump, TestbedError> {
        self.slump_with(run_out_m, max_steps, |_, _| true)
    }

    /// [`SettledBed::slump`], calling `keep_going(step, max_steps)` every 25 steps.
    pub fn slump_with(
        &self,
        run_out_m: f64,
        max_steps: usize,
        mut keep_going: impl FnMut(usize, usize) -> bool,
    ) -> Result<Slump, TestbedError> {
        if !self.spec.objects.is_empty() {
            return Err(TestbedError::InvalidOption { what: "a slump test takes a bed without objects".into() });
        }
        let d = self.spec.material.grain_diameter_m;
        if !(run_out_m.is_finite() && run_out_m >= 4.0 * d && run_out_m <= 1.0) {
            return Err(TestbedError::InvalidOption {
                what: format!("run_out_m = {run_out_m} must be between 4 grains and 1 m"),
            });
        }
        if !(1..=1_000_000).contains(&max_steps) {
            return Err(TestbedError::InvalidOption { what: "max_steps must be in 1..=1000000".into() });
        }
        let mut spec = self.spec.clone();
        spec.sim.quench_every = 0;
        let [lx, ly, _] = spec.size_m;
        let top = self.grains.iter().map(|g| g.position[2] as f64).fold(0.0, f64::max) + d;
        let mut world =
            World::new(&spec, spec.sim.settle_dt_s, spec.sim.settle_substeps, spec.sim.settle_prediction_distance);
        let t = 0.01;
        let fr: Real = 0.5;
        let len = lx + run_out_m;
        let parts = [
            // floor, the back wall at x = 0, the two side walls along the whole run.
            ([len / 2.0, ly / 2.0, -t], [len / 2.0 + 2.0 * t, ly / 2.0 + 2.0 * t, t]),
            ([-t, ly / 2.0, top / 2.0], [t, ly / 2.0 + 2.0 * t, top / 2.0]),
            ([len / 2.0, -t, top / 2.0], [len / 2.0 + 2.0 * t, t, top / 2.0]),
            ([len / 2.0, ly + t, top / 2.0], [len / 2.0 + 2.0 * t, t, top / 2.0]),
        ];
        let body = world.add_fixed_boxes(&parts, fr);
        // The rough run-out floor.
        let mut rng = SplitMix64::new(spec.seed, 4);
        let (nx, ny) = ((run_out_m / d).floor() as usize, (ly / d).floor() as usize);
        for i in 0..nx {
            for j in 0..ny {
                let x = lx + (i as f64 + 0.5 + rng.range(-0.2, 0.2)) * d;
                let y = (j as f64 + 0.5 + rng.range(-0.2, 0.2)) * d;
                let col = ColliderBuilder::ball((d / 2.0) as Real)
                    .translation(v3(x, y, 0.0))
                    .friction(spec.material.friction as Real);
                world.w.insert_collider(col, Some(body));
            }
        }
        let handles: Vec<RigidBodyHandle> =
            self.grains.iter().map(|g| world.add_grain(&spec.material, g, true)).collect();
        let min_steps = spec.sim.settle_steps(0.3);
        let (steps, vmax) = settle_loop(&mut world, &handles, &spec, min_steps, max_steps, &mut keep_going)?;
        let grains = handles.iter().zip(&self.grains).map(|(h, g)| grain_of(&world.w.bodies[*h], g)).collect();
        Ok(Slump { grains, steps, final_max_speed_m_s: vmax })
    }
}
