//! `arm::math`.

use arm::lanes::F64x4;
use arm::math::*;

/// Distance in units in the last place.
fn ulps(a: f64, b: f64) -> u64 {
    if a == b {
        return 0;
    }
    let (ia, ib) = (a.to_bits() as i64, b.to_bits() as i64);
    let (ia, ib) = (
        if ia < 0 { i64::MIN - ia } else { ia },
        if ib < 0 { i64::MIN - ib } else { ib },
    );
    ia.abs_diff(ib)
}

/// A cheap deterministic spread of points (xorshift).
fn points(n: usize, lo: f64, hi: f64, seed: u64) -> impl Iterator<Item = f64> {
    let mut x = seed | 1;
    (0..n).map(move |_| {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        lo + (hi - lo) * ((x >> 11) as f64 / (1u64 << 53) as f64)
    })
}

#[test]
fn sin_cos_within_one_ulp_of_std_over_the_arms_range() {
    let mut worst = 0;
    for x in points(4_000_000, -12.0, 12.0, 1).chain(points(1_000_000, -1100.0, 1100.0, 2)) {
        let (s, c) = sin_cos(x);
        worst = worst.max(ulps(s, x.sin())).max(ulps(c, x.cos()));
    }
    assert!(worst <= 1, "worst {worst} ulp");
}

#[test]
fn special_points() {
    for x in [
        0.0,
        -0.0,
        1e-300,
        -1e-20,
        core::f64::consts::FRAC_PI_2,
        core::f64::consts::PI,
    ] {
        let (s, c) = sin_cos(x);
        assert!(
            ulps(s, x.sin()) <= 1 && ulps(c, x.cos()) <= 1,
            "{x}: {s} {c}"
        );
    }
    let (s, c) = sin_cos(f64::NAN);
    assert!(s.is_nan() && c.is_nan());
    assert!(sin_cos(f64::INFINITY).0.is_nan());
}

#[test]
fn exp_within_one_ulp_and_ends() {
    let mut worst = 0;
    for x in points(2_000_000, -120.0, 20.0, 3).chain(points(200_000, -745.0, 709.0, 4)) {
        worst = worst.max(ulps(exp(x), x.exp()));
    }
    assert!(worst <= 1, "worst {worst} ulp");
    assert_eq!(exp(0.0), 1.0);
    assert_eq!(exp(800.0), f64::INFINITY);
    assert_eq!(exp(-800.0), 0.0);
    assert!(exp(f64::NAN).is_nan());
    assert_eq!(exp(f64::NEG_INFINITY), 0.0);
}

/// Each lane of the SIMD version is the scalar version, bit for bit.
#[test]
fn lanes_equal_scalar() {
    let xs: Vec<f64> = points(40_000, -1100.0, 1100.0, 5).collect();
    for c in xs.chunks(4) {
        let v = F64x4([c[0], c[1], c[2], c[3]]);
        let (s4, c4) = sin_cos(v);
        let e4 = exp(v * F64x4([0.1; 4]));
        for (i, &x) in c.iter().enumerate() {
            let (s, co) = sin_cos(x);
            assert_eq!(s.to_bits(), s4.0[i].to_bits());
            assert_eq!(co.to_bits(), c4.0[i].to_bits());
            assert_eq!(exp(x * 0.1).to_bits(), e4.0[i].to_bits());
        }
    }
}
