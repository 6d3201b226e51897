//! The spiral trajectory of the paper, section *Motion Control*.
//!
//! The probe circles with radius CR around a centre that advances by AV per loop along the
//! direction from the start point to the end point (eq:path_xi):
//!
//! ```text
//! x(θ) = x_s + (CR + θ/(2π)·AV)·û + CR·[cos(θ_u + π + θ), sin(θ_u + π + θ)]
//! ```
//!
//! so that x(0) = x_s, and after k whole loops the probe is at x_s + k·AV·û.
//!
//! # Loop length l_p
//! eq:path_length_one_spiral sums the chords of one loop discretised into H segments. We use its
//! limit H → ∞, the arc length of one loop,
//!
//! ```text
//! l_p = ∫₀^{2π} |dx/dθ| dθ,   |dx/dθ|² = CR² + a² + 2·a·CR·sin θ,   a = AV/(2π),
//! ```
//!
//! because it is the distance the probe really travels per loop when it moves at constant speed
//! along the path, so it gives the period of the force pattern exactly (the integrand is smooth
//! and periodic, so the trapezoidal rule converges to machine precision). For CR = 0.02 m,
//! AV = 0.01 m, l_p = 0.125862 m and T = 438.6, 292.4, 219.3, 175.4, 146.2, 125.3 samples for
//! MV = 0.2 … 0.7, within one sample of the paper's Table 1 (439, 293, 220, 176, 146, 125).
//! [`SpiralTrajectory::discrete_loop_length_m`] gives the chord sum for a finite H.

use crate::error::{check_positive, GrainsError, Result};
use std::f64::consts::PI;

/// Default maximum end-effector speed of the paper's UR5 set-up, m/s.
pub const DEFAULT_MAX_SPEED_M_S: f64 = 0.08968;
/// Default F/T sample rate of the paper's set-up, Hz.
pub const DEFAULT_SAMPLE_RATE_HZ: f64 = 62.5;

/// Number of trapezoid nodes for the loop-length integral (exact to rounding).
const LOOP_NODES: usize = 4096;
/// Gauss–Legendre nodes and weights on [-1, 1], 8 points.
const GL8: [(f64, f64); 8] = [
    (-0.960_289_856_497_536_3, 0.101_228_536_290_376_26),
    (-0.796_666_477_413_626_7, 0.222_381_034_453_374_47),
    (-0.525_532_409_916_329, 0.313_706_645_877_887_27),
    (-0.183_434_642_495_649_8, 0.362_683_783_378_361_96),
    (0.183_434_642_495_649_8, 0.362_683_783_378_361_96),
    (0.525_532_409_916_329, 0.313_706_645_877_887_27),
    (0.796_666_477_413_626_7, 0.222_381_034_453_374_47),
    (0.960_289_856_497_536_3, 0.101_228_536_290_376_26),
];
/// Panels of the arc-length integral inside one loop.
const ARC_PANELS: usize = 32;
/// Most points a path may have (160 MB of coordinates): about 44 hours of samples at 62.5 Hz.
pub const MAX_POINTS: usize = 10_000_000;

/// Most samples [`SpiralTrajectory::sample_positions`] returns: 10⁶, 4.4 hours at 62.5 Hz (each
/// costs tens of µs, so the largest path takes under a minute instead of hours).
pub const MAX_SAMPLE_POSITIONS: usize = 1_000_000;

/// `floor(x)` as a point count, or an error naming what to change when it is too many.
fn point_count(x: f64, what: &str) -> Result<usize> {
    if x.is_finite() && x >= 0.0 && x < MAX_POINTS as f64 {
        Ok(x.floor() as usize)
    } else {
        Err(GrainsError::InvalidArgument {
            name: "end_xy",
            reason: format!(
                "the path would have {x:.3e} {what}, more than {MAX_POINTS}; use a shorter path, a larger advance \
                 or fewer points per loop"
            ),
        })
    }
}

/// A spiral trajectory: circle radius CR, advance AV per loop, speed fraction MV.
#[derive(Debug, Clone, PartialEq)]
pub struct SpiralTrajectory {
    circle_radius_m: f64,
    advance_m: f64,
    speed_fraction: f64,
    max_speed_m_s: f64,
    sample_rate_hz: f64,
    loop_length_m: f64,
}

/// The straight line a spiral advances along.
#[derive(Debug, Clone, Copy)]
struct Line {
    start: [f64; 2],
    unit: [f64; 2],
    angle: f64,
    length: f64,
}

impl SpiralTrajectory {
    /// A spiral with circle radius `circle_radius_m` (CR), advance per loop `advance_m` (AV) and
    /// speed `speed_fraction · max_speed_m_s` (MV · V_max), sampled at `sample_rate_hz` (f_s).
    pub fn new(
        circle_radius_m: f64,
        advance_m: f64,
        speed_fraction: f64,
        max_speed_m_s: f64,
        sample_rate_hz: f64,
    ) -> Result<Self> {
        check_positive("circle_radius_m", circle_radius_m)?;
        check_positive("advance_m", advance_m)?;
        check_positive("max_speed_m_s", max_speed_m_s)?;
        check_positive("sample_rate_hz", sample_rate_hz)?;
        if !(speed_fraction.is_finite() && speed_fraction > 0.0 && speed_fraction <= 1.0) {
            return Err(GrainsError::InvalidArgument {
                name: "speed_fraction",
                reason: format!("must be in (0, 1] (MV is a fraction of the arm's top speed), got {speed_fraction}"),
            });
        }
        let mut s =
            Self { circle_radius_m, advance_m, speed_fraction, max_speed_m_s, sample_rate_hz, loop_length_m: 0.0 };
        let h = 2.0 * PI / LOOP_NODES as f64;
        s.loop_length_m = (0..LOOP_NODES).map(|k| s.arc_speed(k as f64 * h)).sum::<f64>() * h;
        Ok(s)
    }

    /// Circle radius CR, m.
    pub fn circle_radius_m(&self) -> f64 {
        self.circle_radius_m
    }
    /// Advance AV per loop, m.
    pub fn advance_m(&self) -> f64 {
        self.advance_m
    }
    /// Speed fraction MV.
    pub fn speed_fraction(&self) -> f64 {
        self.speed_fraction
    }
    /// Maximum speed V_max, m/s.
    pub fn max_speed_m_s(&self) -> f64 {
        self.max_speed_m_s
    }
    /// Sample rate f_s, Hz.
    pub fn sample_rate_hz(&self) -> f64 {
        self.sample_rate_hz
    }
    /// Probe speed along the path, MV · V_max, m/s.
    pub fn speed_m_s(&self) -> f64 {
        self.speed_fraction * self.max_speed_m_s
    }

    /// Arc length of one loop, l_p (the H → ∞ limit of eq:path_length_one_spiral), m.
    pub fn loop_length_m(&self) -> f64 {
        self.loop_length_m
    }

    /// eq:path_length_one_spiral: the sum of the H chords of one loop, m.
    pub fn discrete_loop_length_m(&self, points_per_loop: usize) -> Result<f64> {
        check_points_per_loop(points_per_loop)?;
        let line = Line { start: [0.0, 0.0], unit: [1.0, 0.0], angle: 0.0, length: 1.0 };
        let step = 2.0 * PI / points_per_loop as f64;
        let mut prev = self.point(&line, 0.0);
        let mut total = 0.0;
        for i in 1..=points_per_loop {
            let p = self.point(&line, i as f64 * step);
            total += ((p[0] - prev[0]).powi(2) + (p[1] - prev[1]).powi(2)).sqrt();
            prev = p;
        }
        Ok(total)
    }

    /// eq:T_equation: the period of the force pattern, T = l_p / (V_max · MV) · f_s, in samples.
    pub fn period_samples(&self) -> f64 {
        self.loop_length_m / self.speed_m_s() * self.sample_rate_hz
    }

    /// |dx/dθ| at loop angle θ.
    fn arc_speed(&self, theta: f64) -> f64 {
        let a = self.advance_m / (2.0 * PI);
        let cr = self.circle_radius_m;
        (cr * cr + a * a + 2.0 * a * cr * theta.sin()).max(0.0).sqrt()
    }

    /// eq:path_xi on `line` at angle θ.
    fn point(&self, line: &Line, theta: f64) -> [f64; 2] {
        path_xi(line.start, line.unit, line.angle, self.circle_radius_m, self.advance_m, theta)
    }

    /// The point of eq:path_xi at loop angle θ ≥ 0 (θ may exceed 2π: loops continue) on the
    /// spiral from `start_xy` towards `end_xy`; the path's waypoints and samples are points of it.
    pub fn point_at_angle(&self, start_xy: [f64; 2], end_xy: [f64; 2], theta: f64) -> Result<[f64; 2]> {
        if !theta.is_finite() {
            return Err(GrainsError::InvalidArgument { name: "theta", reason: format!("must be finite, got {theta}") });
        }
        Ok(self.point(&line_between(start_xy, end_xy)?, theta))
    }

    /// Arc length from θ = 0 to θ.
    fn arc_length_to(&self, theta: f64) -> f64 {
        let loops = (theta / (2.0 * PI)).floor();
        let phi = theta - loops * 2.0 * PI;
        let panel = phi / ARC_PANELS as f64;
        let mut partial = 0.0;
        for p in 0..ARC_PANELS {
            let mid = (p as f64 + 0.5) * panel;
            for (x, w) in GL8 {
                partial += w * self.arc_speed(mid + 0.5 * panel * x);
            }
        }
        loops * self.loop_length_m + 0.5 * panel * partial
    }

    /// The loop angle at which the spiral from `start` towards `end` ends: the circle centre has
    /// advanced by |end − start|, i.e. |end − start| / AV loops.
    fn end_angle(&self, line: &Line) -> f64 {
        2.0 * PI * line.length / self.advance_m
    }

    /// Waypoints of eq:path_xi with `points_per_loop` (H) segments per loop, from `start_xy`
    /// until the centre has advanced by |end − start|; the last waypoint is the end of the path
    /// (it is `end_xy` when |end − start| is a whole number of advances AV).
    pub fn waypoints(&self, start_xy: [f64; 2], end_xy: [f64; 2], points_per_loop: usize) -> Result<Vec<[f64; 2]>> {
        check_points_per_loop(points_per_loop)?;
        let line = line_between(start_xy, end_xy)?;
        let theta_end = self.end_angle(&line);
        let step = 2.0 * PI / points_per_loop as f64;
        let n = point_count(theta_end / step * (1.0 + 1e-12), "waypoints")?;
        let mut out: Vec<[f64; 2]> = (0..=n).map(|i| self.point(&line, i as f64 * step)).collect();
        if theta_end - n as f64 * step > 1e-9 * step {
            out.push(self.point(&line, theta_end));
        }
        Ok(out)
    }

    /// The probe position at every sample instant k / f_s, k = 0, 1, …, while it moves along the
    /// path at the constant speed MV · V_max: the stream an arm or the test bed follows.
    pub fn sample_positions(&self, start_xy: [f64; 2], end_xy: [f64; 2]) -> Result<Vec<[f64; 2]>> {
        let line = line_between(start_xy, end_xy)?;
        let theta_end = self.end_angle(&line);
        let total = self.arc_length_to(theta_end);
        let ds = self.speed_m_s() / self.sample_rate_hz;
        let n = point_count(total / ds * (1.0 + 1e-12), "samples")?;
        if n >= MAX_SAMPLE_POSITIONS {
            return Err(GrainsError::InvalidArgument {
                name: "end_xy",
                reason: format!(
                    "the path would take {n} samples, more than {MAX_SAMPLE_POSITIONS} (4.4 h at 62.5 Hz); use a \
                     shorter path or a faster speed"
                ),
            });
        }
        let mut out = Vec::with_capacity(n + 1);
        let mut theta = 0.0_f64;
        for k in 0..=n {
            let target = k as f64 * ds;
            // Newton on s(θ) = target from the previous angle; s is strictly increasing.
            for _ in 0..50 {
                let f = self.arc_length_to(theta) - target;
                let step = f / self.arc_speed(theta);
                theta = (theta - step).clamp(0.0, theta_end);
                if step.abs() < 1e-15 * (1.0 + theta) {
                    break;
                }
            }
            out.push(self.point(&line, theta));
        }
        Ok(out)
    }
}

/// eq:path_xi: the spiral's point at loop angle θ,
///
/// ```text
/// x(θ) = x_s + (CR + θ/(2π)·AV)·û + CR·[cos(θ_u + π + θ), sin(θ_u + π + θ)]
/// ```
///
/// with x_s = `start_xy`, û = `unit` the direction from the start to the end point, θ_u =
/// `theta_u` its angle, CR = `circle_radius_m` and AV = `advance_m` (θ_u + π + θ is the
/// global angle of eq:global_angle). x(0) = x_s, and after k whole loops the probe is at
/// x_s + k·AV·û.
pub fn path_xi(
    start_xy: [f64; 2],
    unit: [f64; 2],
    theta_u: f64,
    circle_radius_m: f64,
    advance_m: f64,
    theta: f64,
) -> [f64; 2] {
    // eq:path_xi
    let along = circle_radius_m + theta / (2.0 * PI) * advance_m;
    let big = theta_u + PI + theta; // eq:global_angle
    [
        start_xy[0] + along * unit[0] + circle_radius_m * big.cos(),
        start_xy[1] + along * unit[1] + circle_radius_m * big.sin(),
    ]
}

/// Most segments per loop [`SpiralTrajectory::discrete_loop_length_m`] takes (10⁷, ≈ 0.1 s):
/// the chord sum has converged to the arc length long before (to 1e-12 at 10⁴ segments).
pub const MAX_POINTS_PER_LOOP: usize = 10_000_000;

fn check_points_per_loop(points_per_loop: usize) -> Result<()> {
    if !(3..=MAX_POINTS_PER_LOOP).contains(&points_per_loop) {
        return Err(GrainsError::InvalidArgument {
            name: "points_per_loop",
            reason: format!(
                "needs at least 3 and no more than {MAX_POINTS_PER_LOOP} segments per loop, got {points_per_loop}"
            ),
        });
    }
    Ok(())
}

fn line_between(start: [f64; 2], end: [f64; 2]) -> Result<Line> {
    for (name, p) in [("start_xy", start), ("end_xy", end)] {
        if !(p[0].is_finite() && p[1].is_finite()) {
            return Err(GrainsError::InvalidArgument { name, reason: format!("must be finite, got {p:?}") });
        }
    }
    let (xu, yu) = (end[0] - start[0], end[1] - start[1]);
    let length = xu.hypot(yu);
    if !length.is_finite() {
        return Err(GrainsError::InvalidArgument {
            name: "end_xy",
            reason: format!("the distance from start_xy to end_xy overflows ({xu}, {yu})"),
        });
    }
    if length <= 0.0 {
        return Err(GrainsError::InvalidArgument {
            name: "end_xy",
            reason: "must differ from start_xy: the spiral advances from start to end".into(),
        });
    }
    Ok(Line { start, unit: [xu / length, yu / length], angle: yu.atan2(xu), length })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper(mv: f64) -> SpiralTrajectory {
        SpiralTrajectory::new(0.02, 0.01, mv, DEFAULT_MAX_SPEED_M_S, DEFAULT_SAMPLE_RATE_HZ).unwrap()
    }

    #[test]
    fn periods_match_table_1() {
        let table = [(0.2, 439.0), (0.3, 293.0), (0.4, 220.0), (0.5, 176.0), (0.6, 146.0), (0.7, 125.0)];
        for (mv, t) in table {
            let got = paper(mv).period_samples();
            assert!((got - t).abs() <= 1.0, "MV {mv}: T = {got}, table {t}");
        }
    }

    #[test]
    fn discrete_length_converges_to_arc_length() {
        let s = paper(0.2);
        let d100 = s.discrete_loop_length_m(100).unwrap();
        let d10000 = s.discrete_loop_length_m(10_000).unwrap();
        assert!(d100 < d10000 && d10000 <= s.loop_length_m() + 1e-15);
        assert!((d10000 - s.loop_length_m()).abs() < 1e-8); // chords fall short by ≈ (2π/H)²/24
        assert!((s.loop_length_m() - 0.125_862).abs() < 1e-6, "{}", s.loop_length_m());
    }

    /// eq:path_xi written out independently of the implementation.
    #[test]
    fn waypoints_follow_eq_path_xi() {
        let s = paper(0.3);
        let (xs, xe) = ([0.31, -0.07], [0.12, 0.05]);
        let h = 36;
        let wp = s.waypoints(xs, xe, h).unwrap();
        let (xu, yu) = (xe[0] - xs[0], xe[1] - xs[1]);
        let norm = (xu * xu + yu * yu).sqrt();
        let (ux, uy) = (xu / norm, yu / norm);
        let theta_u = yu.atan2(xu);
        let (cr, av) = (0.02, 0.01);
        for (i, p) in wp.iter().enumerate().take(wp.len() - 1) {
            let th = i as f64 * 2.0 * PI / h as f64;
            let ex = xs[0] + (cr + th / (2.0 * PI) * av) * ux + cr * (theta_u + PI + th).cos();
            let ey = xs[1] + (cr + th / (2.0 * PI) * av) * uy + cr * (theta_u + PI + th).sin();
            assert!((p[0] - ex).abs() < 1e-14 && (p[1] - ey).abs() < 1e-14, "waypoint {i}");
        }
        assert!((wp[0][0] - xs[0]).abs() < 1e-15 && (wp[0][1] - xs[1]).abs() < 1e-15);
        // |xe - xs| = 0.2247 m is 22.47 advances: 22 whole loops plus a partial one.
        assert_eq!(wp.len(), (norm / av * h as f64).floor() as usize + 2);
        // The public eq:path_xi gives the same points.
        let unit = [xu / xu.hypot(yu), yu / xu.hypot(yu)];
        let step = 2.0 * PI / h as f64;
        for (i, p) in wp.iter().enumerate().take(wp.len() - 1) {
            let th = i as f64 * step;
            assert_eq!(*p, s.point_at_angle(xs, xe, th).unwrap());
            assert_eq!(*p, path_xi(xs, unit, theta_u, cr, av, th));
        }
        assert!(s.point_at_angle(xs, xe, f64::NAN).is_err());
    }

    #[test]
    fn whole_loops_end_at_end_point() {
        let s = paper(0.2);
        let wp = s.waypoints([0.0, 0.0], [0.0, 0.05], 50).unwrap();
        let last = wp.last().unwrap();
        assert!(last[0].abs() < 1e-12 && (last[1] - 0.05).abs() < 1e-12, "{last:?}");
        assert_eq!(wp.len(), 5 * 50 + 1);
    }

    #[test]
    fn samples_move_at_constant_speed_with_the_period() {
        let s = paper(0.4);
        let pos = s.sample_positions([0.1, 0.1], [0.16, 0.1]).unwrap();
        let ds = s.speed_m_s() / s.sample_rate_hz();
        for w in pos.windows(2) {
            let chord = ((w[1][0] - w[0][0]).powi(2) + (w[1][1] - w[0][1]).powi(2)).sqrt();
            // A chord is shorter than the arc by a relative O((ds·κ)²) ≈ 1e-4 here.
            assert!(chord <= ds * (1.0 + 1e-12) && chord > ds * (1.0 - 1e-3), "{chord} vs {ds}");
        }
        // Six loops of the path, sampled every ds, give 6·l_p/ds samples, and the chords of
        // one period of samples add up to one loop length.
        let expect_n = 6.0 * s.loop_length_m() / ds;
        assert!((pos.len() as f64 - 1.0 - expect_n.floor()).abs() <= 1.0);
        let t = s.period_samples();
        let k = t.floor() as usize;
        let chords: f64 = pos[..=k]
            .windows(2)
            .map(|w| ((w[1][0] - w[0][0]).powi(2) + (w[1][1] - w[0][1]).powi(2)).sqrt())
            .sum::<f64>()
            + (t - k as f64) * ds;
        assert!((chords / s.loop_length_m() - 1.0).abs() < 2e-4, "{chords}");
        assert_eq!(pos[0], [0.1, 0.1]);
    }

    #[test]
    fn bad_arguments_are_errors() {
        assert!(SpiralTrajectory::new(0.0, 0.01, 0.2, 0.1, 62.5).is_err());
        assert!(SpiralTrajectory::new(0.02, f64::NAN, 0.2, 0.1, 62.5).is_err());
        assert!(SpiralTrajectory::new(0.02, 0.01, 1.5, 0.1, 62.5).is_err());
        let s = paper(0.2);
        assert!(s.waypoints([0.0, 0.0], [0.0, 0.0], 10).is_err());
        assert!(s.waypoints([0.0, 0.0], [1.0, 0.0], 2).is_err());
        assert!(s.sample_positions([f64::NAN, 0.0], [1.0, 0.0]).is_err());
        assert!(s.waypoints([0.0, 0.0], [1.0, 0.0], 1_000_000_000).is_err());
        assert!(s.sample_positions([-1e308, 0.0], [1e308, 0.0]).is_err());
        let slow = SpiralTrajectory::new(0.02, 0.01, 0.2, 1e-300, 62.5).unwrap();
        assert!(slow.sample_positions([0.0, 0.0], [0.01, 0.0]).is_err());
        // Size limits: an error instead of hours of work.
        assert!(s.discrete_loop_length_m(1_000_000_000_000).is_err());
        assert!(s.discrete_loop_length_m(MAX_POINTS_PER_LOOP).is_ok());
        assert!(matches!(s.sample_positions([0.0, 0.0], [100.0, 0.0]), Err(GrainsError::InvalidArgument { .. })));
        let tiny = SpiralTrajectory::new(0.02, 1e-300, 0.2, 0.1, 62.5).unwrap();
        assert!(tiny.waypoints([0.0, 0.0], [0.01, 0.0], 10).is_err());
    }
}
