//! `control::oustaloup`.

use control::oustaloup::*;
use proptest::prelude::*;

const TS: f64 = 1e-3;

fn log_grid() -> impl Iterator<Item = f64> {
    (0..=80).map(|i| 10f64.powf(-2.0 + 4.0 * i as f64 / 80.0))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    /// Within 0.05 dB and 6° of `(jω)^α` over [1e-2, 1e2] rad/s, continuous and discrete.
    #[test]
    fn matches_ideal_fractional_operator(alpha in 0.001..0.999f64) {
        let d = OustaloupDesign::new(alpha);
        let f = d.discretise(TS);
        for w in log_grid() {
            let ideal_db = 20.0 * alpha * w.log10();
            let ideal_deg = 90.0 * alpha;
            for (label, h) in [("continuous", d.response(w)), ("discrete", f.response(w, TS))] {
                let (db, deg) = bode(h);
                prop_assert!((db - ideal_db).abs() <= 0.05, "{label} α={alpha} ω={w}: {db} dB vs {ideal_db}");
                prop_assert!((deg - ideal_deg).abs() <= 6.0, "{label} α={alpha} ω={w}: {deg}° vs {ideal_deg}");
            }
        }
    }
}

#[test]
fn corner_frequencies_interleave_and_span_the_band() {
    let d = OustaloupDesign::new(0.5);
    for i in 0..SECTIONS {
        assert!(d.omega_z[i] < d.omega_p[i]);
        if i + 1 < SECTIONS {
            assert!(d.omega_p[i] < d.omega_z[i + 1]);
        }
    }
    assert!(d.omega_z[0] > OMEGA_B && d.omega_p[SECTIONS - 1] < OMEGA_H);
    assert!((d.gain - 1e3f64.sqrt()).abs() < 1e-12);
}

/// The time-domain cascade realises the response it claims: a sinusoid through it comes
/// out with the discrete response's gain once transients die out.
#[test]
fn cascade_step_matches_its_frequency_response() {
    let alpha = 0.4;
    let mut f = OustaloupFilter::new(alpha, TS);
    let w = 20.0;
    let expected = f.response(w, TS).norm();
    let mut peak = 0.0f64;
    for k in 0..200_000 {
        let y = f.step((w * k as f64 * TS).sin());
        if k > 190_000 {
            peak = peak.max(y.abs());
        }
    }
    assert!((peak / expected - 1.0).abs() < 2e-3, "{peak} vs {expected}");
}

#[test]
fn starts_at_rest_and_resets() {
    let mut f = OustaloupFilter::new(0.3, TS);
    assert_eq!(f.step(0.0), 0.0);
    let a = f.step(1.0);
    f.step(2.0);
    f.reset();
    assert_eq!(f.step(0.0), 0.0);
    assert_eq!(f.step(1.0), a);
}
