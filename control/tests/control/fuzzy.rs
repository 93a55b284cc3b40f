//! `control::fuzzy`.

use control::fuzzy::check::{self, PRUNE};
use control::fuzzy::*;
use proptest::prelude::*;

#[test]
fn spec_check_values() {
    let f = FuzzyPd::new();
    let a = f.eval(3.0, -2.0);
    let b = f.eval(10.0, 10.0);
    assert!((a - 0.935078267142907).abs() < 1e-12, "{a:.17}");
    assert!((b - 8.932404907648596).abs() < 1e-12, "{b:.17}");
    assert_eq!(f.eval(0.0, 0.0), 0.0);
}

#[test]
fn neighbours_cross_at_one_half() {
    let f = FuzzyPd::new();
    let m = f.fuzzify(5.0);
    assert!(
        (m[4] - 0.5).abs() < 1e-12 && (m[5] - 0.5).abs() < 1e-12,
        "{m:?}"
    );
}

#[test]
fn inputs_are_clamped_to_the_universe() {
    let f = FuzzyPd::new();
    assert_eq!(f.eval(1e6, -3.0), f.eval(10.0, -3.0));
    assert_eq!(f.eval(2.0, f64::INFINITY), f.eval(2.0, 10.0));
}

#[test]
fn every_vector_unit_gives_the_same_bits() {
    let f = FuzzyPd::new();
    let variants = check::variants();
    for k in 0..20_000 {
        let a = (k as f64 * 0.37).sin() * 11.0;
        let b = (k as f64 * 0.11).cos() * 10.5;
        let w = f.rule_strengths(a, b);
        let want = check::defuzzify_portable(&f, &w);
        for (name, v) in &variants {
            assert_eq!(v(&f, &w).to_bits(), want.to_bits(), "{name} at ({a}, {b})");
        }
    }
}

#[test]
fn nan_in_nan_out() {
    let f = FuzzyPd::new();
    assert!(f.eval(f64::NAN, 1.0).is_nan());
    assert!(f.eval(1.0, f64::NAN).is_nan());
}

#[test]
fn the_written_out_prune_table_is_the_computed_one() {
    assert_eq!(PRUNE, check::prune_table(&FuzzyPd::new()));
}

#[test]
fn the_written_out_whole_table_is_the_computed_one() {
    assert_eq!(check::WHOLE, check::whole_table(&FuzzyPd::new()));
}

#[test]
fn the_written_out_middle_point_table_is_the_computed_one() {
    assert_eq!(check::MID, check::mid_table(&FuzzyPd::new()));
}

/// Every firing strength and output membership is positive, inputs clamped or not (what the
/// rule maxima and the centroid's, which start from their first term instead of 0, rest on).
#[test]
fn every_firing_strength_and_membership_is_positive() {
    let f = FuzzyPd::new();
    let mut inputs: Vec<f64> = (0..=600).map(|i| -12.0 + 0.04 * i as f64).collect();
    inputs.extend([-1e300, -1e6, 1e6, 1e300, 0.0, -0.0]);
    for &a in &inputs {
        for &b in &inputs {
            let w = f.rule_strengths(a, b);
            assert!(w.iter().all(|&x| x > 0.0), "{a} {b}: {w:?}");
        }
    }
    assert!(check::out_mf(&f).iter().flatten().all(|&m| m > 0.0));
}

/// Some output set always fires at least [`FIRES`] (what the centroid's pruning rests
/// on), over the whole universe and past it.
#[test]
fn some_set_always_fires_at_least_the_bound() {
    let f = FuzzyPd::new();
    let mut worst = f64::INFINITY;
    for i in 0..=600 {
        for j in 0..=600 {
            let (a, b) = (-12.0 + 0.04 * i as f64, -12.0 + 0.04 * j as f64);
            let w = f.rule_strengths(a, b);
            worst = worst.min(w.iter().fold(0.0f64, |m, &x| m.max(x)));
        }
    }
    assert!((FIRES..0.51).contains(&worst), "{worst}");
}

/// The blocked, vectorised, pruned sums are the straightforward per-point definition over
/// all seven sets (pair `n` into partial sum `n mod 8`), written out plainly here, on a
/// grid over the universe and past it.
#[test]
fn blocked_centroid_is_the_plain_definition() {
    let f = FuzzyPd::new();
    let inputs: Vec<(f64, f64)> = (0..=84)
        .flat_map(|i| (0..=84).map(move |j| (-10.5 + 0.25 * i as f64, -10.5 + 0.25 * j as f64)))
        .chain([
            (3.0, -2.0),
            (10.0, 10.0),
            (0.3, 0.1),
            (-7.5, 2.25),
            (0.0, 0.0),
            (1e-9, -3e-12),
        ])
        .collect();
    for (a, b) in inputs {
        let w = f.rule_strengths(a, b);
        let agg: Vec<f64> = (0..POINTS)
            .map(|n| (0..SETS).fold(0.0f64, |m, s| w[s].min(check::out_mf(&f)[s][n]).max(m)))
            .collect();
        let (mut num, mut den) = ([0.0f64; 8], [0.0f64; 8]);
        for n in 0..POINTS / 2 {
            let m = POINTS - 1 - n;
            num[n % 8] += check::grid(n) * agg[n] + check::grid(m) * agg[m];
            den[n % 8] += agg[n] + agg[m];
        }
        let t = |v: [f64; 8]| ((v[0] + v[1]) + (v[2] + v[3])) + ((v[4] + v[5]) + (v[6] + v[7]));
        let u = t(num) / (t(den) + agg[POINTS / 2]);
        assert_eq!(
            f.eval(a, b).to_bits(),
            if a == 0.0 && b == 0.0 {
                0.0f64.to_bits()
            } else {
                u.to_bits()
            },
            "({a}, {b})"
        );
    }
}

proptest! {
    #[test]
    fn odd_symmetry_exact(a in -15.0..15.0f64, b in -15.0..15.0f64) {
        let f = FuzzyPd::new();
        prop_assert_eq!(f.eval(-a, -b), -f.eval(a, b));
    }

    #[test]
    fn output_bounded(a in -100.0..100.0f64, b in -100.0..100.0f64) {
        let u = FuzzyPd::new().eval(a, b);
        prop_assert!(u.abs() <= 8.9325, "{u}");
    }
}
