//! Property tests over the core's constructors and `push`: random settings and samples (NaN,
//! ±∞, negative, huge) never panic, every failure is a typed `GrainsError`, and a latched stop
//! stays latched until `reset`.

use grains_core::detector::{DetectorConfig, ForceThresholdDetector, ProximityDetector, State};
use grains_core::kernel::Hyper;
use proptest::prelude::*;

fn wild() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -10.0..10.0f64,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => Just(0.0),
        1 => prop::num::f64::ANY,
    ]
}

/// threshold, hyperparameters, window, horizon, stride, optimize, optional settings, two-sided.
type Settings = (f64, (f64, f64, f64, f64), usize, usize, usize, bool, [Option<f64>; 4], bool);

fn config() -> impl Strategy<Value = Settings> {
    (
        wild(),
        (wild(), wild(), 1.0..200.0f64, wild()),
        0usize..80,
        0usize..40,
        0usize..40,
        any::<bool>(),
        [prop::option::of(wild()), prop::option::of(wild()), prop::option::of(wild()), prop::option::of(wild())],
        any::<bool>(),
    )
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn random_settings_and_samples_never_panic_and_stops_stay_latched(
        (threshold, h, window, horizon, stride, optimize, opt, two_sided) in config(),
        dead in prop::option::of(0usize..30),
        samples in prop::collection::vec((0.0..0.05f64, wild(), wild(), any::<bool>()), 0..200),
    ) {
        let Ok(hyper) = Hyper::new(h.0, h.1, h.2, h.3) else { return Ok(()) };
        let Ok(mut c) = DetectorConfig::new(threshold, hyper) else { return Ok(()) };
        (c.window, c.horizon, c.stride, c.optimize, c.two_sided) = (window, horizon, stride, optimize, two_sided);
        (c.max_gap_s, c.force_limit_n, c.stuck_spread_n, c.unstable_window_mads) = (opt[0], opt[1], opt[2], opt[3]);
        c.dead_samples = dead;
        c.refit_budget_s = Some(0.5);
        let Ok(mut d) = ProximityDetector::new(c) else { return Ok(()) };
        let mut base = ForceThresholdDetector::new(15.0, Some(0.04)).unwrap();
        let mut t = 0.0;
        let mut latched = None;
        for (dt, fx, fy, jump) in samples {
            // Mostly increasing time with gaps and repeats.
            t += if jump { dt * 20.0 } else { dt };
            match d.push(t, fx, fy) {
                Ok(dec) => {
                    if let Some(a) = latched {
                        prop_assert_eq!(dec.alarm, Some(a));
                        prop_assert_eq!(dec.state, State::Proximity);
                    }
                    if dec.alarm.is_some() {
                        prop_assert_eq!(dec.state, State::Proximity);
                    }
                }
                Err(e) => { let _ = e.to_string(); }
            }
            latched = d.alarm();
            let _ = base.push(t, fx, fy);
        }
        d.reset();
        prop_assert!(d.alarm().is_none());
    }
}
