//! The filters' tests: designs against scipy, the runtime filter against the difference
//! equation, the stages.

use super::*;
use crate::error::GrainsError;

// Reference designs, generated once with scipy 1.17.1 / numpy 2.4.6:
//   from scipy.signal import butter
//   for (n, fc, fs) in cases:
//       print(butter(n, fc, btype="low", fs=fs, output="sos").tolist())
// (values printed with repr, i.e. to the last bit).
#[rustfmt::skip]
const SCIPY_SOS: &[(usize, f64, f64, &[[f64; 6]])] = &[
    (1, 5.0, 62.5, &[
        [0.20430082430026447, 0.20430082430026447, 0.0, 1.0, -0.5913983513994712, 0.0],
    ]),
    (1, 20.0, 62.5, &[
        [0.6117632414485745, 0.6117632414485745, 0.0, 1.0, 0.22352648289714913, 0.0],
    ]),
    (1, 0.5, 1000.0, &[
        [0.0015683340832809845, 0.0015683340832809845, 0.0, 1.0, -0.996863331833438, 0.0],
    ]),
    (4, 5.0, 62.5, &[
        [0.002234891698082326, 0.004469783396164652, 0.002234891698082326, 1.0, -1.2128120926202186, 0.3840041622865537],
        [1.0, 2.0, 1.0, 1.0, -1.479798894397217, 0.6886769530538618],
    ]),
    (4, 25.0, 62.5, &[
        [0.43284664499029185, 0.8656932899805837, 0.43284664499029185, 1.0, 1.0485995763626113, 0.2961403575616694],
        [1.0, 2.0, 1.0, 1.0, 1.320913430819426, 0.6327387928852763],
    ]),
    (4, 0.5, 1000.0, &[
        [6.063149717621949e-12, 1.2126299435243898e-11, 6.063149717621949e-12, 1.0, -1.9942020618642575, 0.9942119028974503],
        [1.0, 2.0, 1.0, 1.0, -1.997588562550215, 0.9975984202951876],
    ]),
    (5, 10.0, 62.5, &[
        [0.009003633431614057, 0.018007266863228115, 0.009003633431614057, 1.0, -0.2905268567319164, 0.0],
        [1.0, 2.0, 1.0, 1.0, -0.636723367705371, 0.18830072268097264],
        [1.0, 1.0, 0.0, 1.0, -0.8499037710739065, 0.5861539195836989],
    ]),
    (16, 3.0, 62.5, &[
        [1.7206163466070672e-14, 3.4412326932141345e-14, 1.7206163466070672e-14, 1.0, -1.4739985444011263, 0.5436729246159482],
        [1.0, 2.0, 1.0, 1.0, -1.4870371790327066, 0.5573278819638932],
        [1.0, 2.0, 1.0, 1.0, -1.5132952405984987, 0.584827134826779],
        [1.0, 2.0, 1.0, 1.0, -1.5531098366297802, 0.626523725458747],
        [1.0, 2.0, 1.0, 1.0, -1.6069193111523183, 0.682876717952374],
        [1.0, 2.0, 1.0, 1.0, -1.6751650538860456, 0.754348366061201],
        [1.0, 2.0, 1.0, 1.0, -1.7581313650070012, 0.841236408535298],
        [1.0, 2.0, 1.0, 1.0, -1.8557000731039281, 0.9434170881235375],
    ]),
];

// scipy.signal.sosfilt_zi(butter(n, fc, fs=fs, output="sos")).tolist(), same session.
#[rustfmt::skip]
const SCIPY_ZI: &[(usize, f64, f64, &[[f64; 2]])] = &[
    (4, 5.0, 62.5, &[
        [0.04998462296607895, -0.01781761928553933],
        [0.9477804853358396, -0.6364574383897011],
    ]),
    (5, 10.0, 62.5, &[
        [0.0417587302578141, 0.009003633431614057],
        [0.31736271056546805, -0.018555853829755525],
        [0.6318749257451038, -0.586153919583699],
    ]),
];

/// Relative closeness with a floor for coefficients that are (near) zero.
fn close(a: f64, b: f64, rtol: f64) -> bool {
    (a - b).abs() <= rtol * a.abs().max(b.abs()).max(1.0)
}

#[test]
fn designs_match_scipy() {
    for &(order, fc, fs, want) in SCIPY_SOS {
        let got = butterworth_low_pass(order, fc, fs).unwrap();
        assert_eq!(got.len(), want.len(), "sections of order {order}");
        for (si, (g, w)) in got.sections().iter().zip(want).enumerate() {
            for c in 0..6 {
                // The gain section's b is tiny for low cutoffs: compare it relatively.
                let ok =
                    if si == 0 && c < 3 { (g[c] - w[c]).abs() <= 1e-12 * w[c].abs() } else { close(g[c], w[c], 1e-12) };
                assert!(ok, "order {order}, fc {fc}, fs {fs}: section {si}[{c}] = {} vs scipy {}", g[c], w[c]);
            }
        }
    }
}

#[test]
fn steady_state_matches_sosfilt_zi() {
    for &(order, fc, fs, want) in SCIPY_ZI {
        let zi = butterworth_low_pass(order, fc, fs).unwrap().steady_state_unit();
        for (g, w) in zi.iter().zip(want) {
            for c in 0..2 {
                assert!(close(g[c], w[c], 1e-12), "order {order}: {g:?} vs {w:?}");
            }
        }
    }
}

#[test]
fn dc_gain_one_and_cutoff_gain_half_power() {
    for order in 1..=MAX_ORDER {
        for &(fc, fs) in &[(5.0, 62.5), (0.5, 62.5), (15.0, 62.5), (30.0, 62.5), (100.0, 1000.0)] {
            let f = ButterworthLowPass::new(order, fc, fs).unwrap();
            let dc = f.gain_at_hz(0.0);
            assert!((dc - 1.0).abs() < 1e-9, "order {order}, fc {fc}: DC gain {dc}");
            let at_fc = f.gain_at_hz(fc);
            assert!(
                (at_fc - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-9,
                "order {order}, fc {fc}: gain at cutoff {at_fc}"
            );
            // Monotone fall-off: below the cutoff above 1/√2, above it below.
            assert!(f.gain_at_hz(fc * 0.5) > at_fc && f.gain_at_hz((fc * 1.5).min(fs / 2.0)) < at_fc);
        }
    }
}

#[test]
fn every_order_is_stable_and_sections_are_scipy_shaped() {
    for order in 1..=MAX_ORDER {
        let sos = butterworth_low_pass(order, 7.0, 62.5).unwrap();
        assert_eq!(sos.len(), order.div_ceil(2));
        for s in sos.sections() {
            assert_eq!(s[3], 1.0);
            // Poles inside the unit circle: |a2| < 1 and |a1| < 1 + a2 (stability triangle).
            assert!(s[5].abs() < 1.0 && s[4].abs() < 1.0 + s[5], "order {order}: {s:?}");
        }
    }
}

/// The difference equation of the whole cascade, written out directly for comparison.
fn reference_filter(sos: &Sos, xs: &[f64]) -> Vec<f64> {
    let mut signal = xs.to_vec();
    for s in sos.sections() {
        let mut out = vec![0.0; signal.len()];
        for n in 0..signal.len() {
            let x = |k: usize| if n >= k { signal[n - k] } else { 0.0 };
            let y = |k: usize| if n >= k { out[n - k] } else { 0.0 };
            out[n] = s[0] * x(0) + s[1] * x(1) + s[2] * x(2) - s[4] * y(1) - s[5] * y(2);
        }
        signal = out;
    }
    signal
}

/// A small deterministic generator (splitmix64) for test signals.
fn signal(seed: u64, n: usize) -> Vec<f64> {
    let mut state = seed;
    (0..n)
        .map(|i| {
            state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = state;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^= z >> 31;
            let u = (z >> 11) as f64 / (1u64 << 53) as f64;
            5.0 + (0.3 * i as f64).sin() + (u - 0.5)
        })
        .collect()
}

#[test]
fn per_sample_equals_batch_equals_difference_equation() {
    let xs = signal(7, 500);
    for &(order, fc) in &[(1, 5.0), (4, 5.0), (5, 12.0)] {
        let mut f = ButterworthLowPass::new(order, fc, 62.5).unwrap();
        let per_sample: Vec<f64> = xs.iter().map(|&x| f.process(x).unwrap()).collect();
        f.reset();
        let batch = f.filter(&xs).unwrap();
        assert_eq!(per_sample, batch);
        // Batch in two pieces continues the state.
        f.reset();
        let mut pieces = f.filter(&xs[..123]).unwrap();
        pieces.extend(f.filter(&xs[123..]).unwrap());
        assert_eq!(per_sample, pieces);
        let want = reference_filter(f.sos(), &xs);
        let tol = 1e-10 * 6.0 * xs.len() as f64;
        for (g, w) in per_sample.iter().zip(&want) {
            assert!((g - w).abs() < tol, "order {order}: {g} vs {w}");
        }
    }
}

#[test]
fn steady_state_start_does_not_ring_on_a_constant() {
    let mut f = ButterworthLowPass::new(4, 5.0, 62.5).unwrap().with_initial_state(InitialState::SteadyState);
    for _ in 0..200 {
        let y = f.process(12.5).unwrap();
        assert!((y - 12.5).abs() < 1e-10 * 12.5, "{y}");
    }
    // After a reset the steady state is taken from the new first sample.
    f.reset();
    assert!((f.process(-3.0).unwrap() + 3.0).abs() < 1e-12);
    // With zero state the same input starts from zero.
    let mut g = ButterworthLowPass::new(4, 5.0, 62.5).unwrap();
    assert!(g.process(12.5).unwrap() < 0.1);
}

#[test]
fn step_response_settles_to_one() {
    let mut f = ButterworthLowPass::new(6, 3.0, 62.5).unwrap();
    let ys = f.filter(&vec![1.0; 2000]).unwrap();
    assert!((ys[1999] - 1.0).abs() < 1e-9);
}

#[test]
fn non_finite_input_is_an_error_and_keeps_the_state() {
    let xs = signal(3, 50);
    let mut f = ButterworthLowPass::new(4, 5.0, 62.5).unwrap();
    let mut g = f.clone();
    f.filter(&xs[..10]).unwrap();
    g.filter(&xs[..10]).unwrap();
    assert!(matches!(f.process(f64::NAN), Err(GrainsError::NonFinite { index: 10, .. })));
    let mut bad = xs[10..].to_vec();
    bad[5] = f64::INFINITY;
    assert!(matches!(f.filter(&bad), Err(GrainsError::NonFinite { name: "xs", index: 5, .. })));
    assert_eq!(f.filter(&xs[10..]).unwrap(), g.filter(&xs[10..]).unwrap());
}

#[test]
fn bad_designs_are_errors() {
    let bad = [
        (0, 5.0, 62.5, "order"),
        (17, 5.0, 62.5, "order"),
        (4, 0.0, 62.5, "cutoff_hz"),
        (4, -1.0, 62.5, "cutoff_hz"),
        (4, 31.25, 62.5, "cutoff_hz"),
        (4, 40.0, 62.5, "cutoff_hz"),
        (4, f64::NAN, 62.5, "cutoff_hz"),
        (4, 5.0, 0.0, "sample_rate_hz"),
        (4, 5.0, f64::INFINITY, "sample_rate_hz"),
    ];
    for (order, fc, fs, name) in bad {
        match butterworth_low_pass(order, fc, fs) {
            Err(GrainsError::InvalidArgument { name: got, .. }) => assert_eq!(got, name),
            other => {
                panic!("({order}, {fc}, {fs}): expected an error on `{name}`, got {other:?}")
            }
        }
    }
    assert!(Sos::from_sections(vec![]).is_err());
    assert!(Sos::from_sections(vec![[1.0, 0.0, 0.0, 2.0, 0.0, 0.0]]).is_err());
    assert!(Sos::from_sections(vec![[1.0, f64::NAN, 0.0, 1.0, 0.0, 0.0]]).is_err());
    assert!(Sos::from_sections(vec![[1.0, 0.0, 0.0, 1.0, 0.5, 0.0]]).is_ok());
}

#[test]
fn zeroing_averages_the_still_period_per_channel() {
    let mut z = Zeroing::<2>::new(3).unwrap();
    assert_eq!(z.remaining_still(), 3);
    assert_eq!(z.push([1.0, 10.0]).unwrap(), None);
    assert_eq!(z.push([2.0, 20.0]).unwrap(), None);
    assert!(!z.is_ready());
    assert_eq!(z.push([3.0, 30.0]).unwrap(), None);
    assert_eq!(z.offset(), Some([2.0, 20.0]));
    assert_eq!(z.push([5.0, 25.0]).unwrap(), Some([3.0, 5.0]));
    assert!(z.push([f64::NAN, 0.0]).is_err());
    assert_eq!(z.push([2.0, 20.0]).unwrap(), Some([0.0, 0.0]));
    z.reset();
    assert_eq!(z.offset(), None);
    assert_eq!(z.push([7.0, 7.0]).unwrap(), None);
    assert!(matches!(Zeroing::<2>::new(0), Err(GrainsError::InvalidArgument { name: "n_still", .. })));
    // A NaN during the still period does not poison the offset.
    let mut z = Zeroing::<1>::new(2).unwrap();
    z.push([1.0]).unwrap();
    assert!(z.push([f64::NAN]).is_err());
    z.push([3.0]).unwrap();
    assert_eq!(z.offset(), Some([2.0]));
}

#[test]
fn force_pipeline_is_zeroing_then_per_channel_low_pass() {
    let fx = signal(11, 300);
    let fy: Vec<f64> = signal(12, 300).iter().map(|v| -2.0 * v).collect();
    let n_still = 40;
    let mut pipe = ForcePipeline::force(n_still, 4, 5.0, 62.5).unwrap();
    let mut out = Vec::new();
    for (i, (&x, &y)) in fx.iter().zip(&fy).enumerate() {
        let o = pipe.push_xy(x, y).unwrap();
        assert_eq!(o.is_none(), i < n_still);
        out.extend(o);
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let (ox, oy) = (mean(&fx[..n_still]), mean(&fy[..n_still]));
    let mut lx = ButterworthLowPass::new(4, 5.0, 62.5).unwrap();
    let mut ly = lx.clone();
    let want_x = lx.filter(&fx[n_still..].iter().map(|v| v - ox).collect::<Vec<_>>()).unwrap();
    let want_y = ly.filter(&fy[n_still..].iter().map(|v| v - oy).collect::<Vec<_>>()).unwrap();
    assert_eq!(out.len(), want_x.len());
    for (k, &(x, y)) in out.iter().enumerate() {
        assert!((x - want_x[k]).abs() < 1e-12 && (y - want_y[k]).abs() < 1e-12);
    }
    // reset() starts a new still period on both stages.
    Stage::reset(&mut pipe);
    assert_eq!(pipe.push_xy(1.0, 1.0).unwrap(), None);
    assert_eq!(pipe.second.channels()[0].samples_seen(), 0);
}
