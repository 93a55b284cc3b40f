//! `arm::lanes`.

use arm::lanes::*;

#[test]
fn min_max_clamp_follow_f64_for_every_pair() {
    let vals = [
        -2.5,
        -0.0,
        0.0,
        1.0,
        3.0,
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
    ];
    for &a in &vals {
        for &b in &vals {
            let same = |x: f64, y: f64| x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan());
            // Signed zeros may come out either way in f64::min; elsewhere exactly equal.
            if a == 0.0 && b == 0.0 {
                continue;
            }
            assert!(same(Real::min(a, b), a.min(b)), "min({a}, {b})");
            assert!(same(Real::max(a, b), a.max(b)), "max({a}, {b})");
            let v = F64x4([a, b, a, b]);
            let w = F64x4([b, a, b, a]);
            assert!(same(Real::min(v, w).0[0], a.min(b)));
        }
        let c = Real::clamp(a, -1.0, 2.0);
        assert!(
            c.to_bits() == a.clamp(-1.0, 2.0).to_bits() || (c.is_nan() && a.is_nan()),
            "{a}"
        );
    }
}
