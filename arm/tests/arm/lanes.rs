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

/// Edge values for the operations: signed zeros, halves (rounding), the largest and smallest
/// doubles, subnormals, infinities, NaN.
const EDGES: [f64; 20] = [
    0.0,
    -0.0,
    1.0,
    -1.0,
    0.5,
    -0.5,
    1.5,
    -2.5,
    3.75,
    -1e-300,
    1e300,
    f64::MAX,
    f64::MIN,
    f64::MIN_POSITIVE,
    5e-324,
    f64::EPSILON,
    std::f64::consts::PI,
    f64::INFINITY,
    f64::NEG_INFINITY,
    f64::NAN,
];

/// The same double, or NaN in both (a NaN's payload is not part of any result the engine
/// keeps: a NaN stops a run as divergent).
fn same(x: f64, y: f64) -> bool {
    x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan())
}

/// Every operation of lane type `R`, lane by lane, against the `f64` operation, over every
/// pair of edge values (lane `i` of the `k`-th pair of values shifted by `i`, so the lanes of
/// one value differ): the arithmetic to the bit or NaN for NaN, what picks, flips or works on
/// the representation (select, min/max, clamps, sign, abs, neg, the bit operations) to the
/// very bits.
fn every_op_is_f64s_in_each_lane<R: Real>(name: &str) {
    let n = EDGES.len();
    for k in 0..n * n {
        let (ka, kb) = (k % n, k / n);
        let av: Vec<f64> = (0..R::LANES).map(|i| EDGES[(ka + i) % n]).collect();
        let bv: Vec<f64> = (0..R::LANES).map(|i| EDGES[(kb + 3 * i) % n]).collect();
        let a = std::hint::black_box(R::from_lanes(|i| av[i]));
        let b = std::hint::black_box(R::from_lanes(|i| bv[i]));
        // `exact`: the very bits, NaN patterns included (what picks, flips or works on the
        // representations); otherwise the same double, or NaN for NaN.
        let compare = |op: &str, got: R, want: &dyn Fn(f64, f64) -> f64, exact: bool| {
            for i in 0..R::LANES {
                let (g, w) = (got.lane(i), want(av[i], bv[i]));
                let ok = if exact {
                    g.to_bits() == w.to_bits()
                } else {
                    same(g, w)
                };
                assert!(
                    ok,
                    "{name} {op}({}, {}) lane {i}: {g} ({:#x}) against f64's {w} ({:#x})",
                    av[i],
                    bv[i],
                    g.to_bits(),
                    w.to_bits()
                );
            }
        };
        let check =
            |op: &str, got: R, want: &dyn Fn(f64, f64) -> f64| compare(op, got, want, false);
        let check_bits =
            |op: &str, got: R, want: &dyn Fn(f64, f64) -> f64| compare(op, got, want, true);
        let check_mask = |op: &str, got: R::Mask, want: &dyn Fn(f64, f64) -> bool| {
            for i in 0..R::LANES {
                assert_eq!(
                    got.lane(i),
                    want(av[i], bv[i]),
                    "{name} {op}({}, {}) lane {i}",
                    av[i],
                    bv[i]
                );
            }
        };
        check("add", a + b, &|x, y| x + y);
        check("sub", a - b, &|x, y| x - y);
        check("mul", a * b, &|x, y| x * y);
        check("div", a / b, &|x, y| x / y);
        check_bits("neg", -a, &|x, _| -x);
        let (mut c, mut d, mut e) = (a, a, a);
        c += b;
        d -= b;
        e *= b;
        check("add_assign", c, &|x, y| x + y);
        check("sub_assign", d, &|x, y| x - y);
        check("mul_assign", e, &|x, y| x * y);
        check_bits("abs", a.abs(), &|x, _| x.abs());
        check("round", a.round(), &|x, _| x.round_ties_even());
        check("round_half_away", a.round_half_away(), &|x, _| x.round());
        check("floor", a.floor(), &|x, _| x.floor());
        check_bits("sign", a.sign(), &|x, _| Real::sign(x));
        check_bits("pick_lt", a.pick_lt(b), &|x, y| if x < y { x } else { y });
        check_bits("pick_gt", a.pick_gt(b), &|x, y| if x > y { x } else { y });
        check_bits("min", Real::min(a, b), &|x, y| Real::min(x, y));
        check_bits("max", Real::max(a, b), &|x, y| Real::max(x, y));
        check_bits("clamp", Real::clamp(a, -1.0, 2.0), &|x, _| {
            Real::clamp(x, -1.0, 2.0)
        });
        check_bits("clamp_to", a.clamp_to(-b.abs(), b.abs()), &|x, y| {
            x.clamp_to(-y.abs(), y.abs())
        });
        check("zip_lanes", a.zip_lanes(b, f64::atan2), &f64::atan2);
        check_bits("xor_bits", a.xor_bits(b), &|x, y| {
            f64::from_bits(x.to_bits() ^ y.to_bits())
        });
        check_bits("bits_and", a.bits_and(0x800f_ffff_ffff_ffff), &|x, _| {
            f64::from_bits(x.to_bits() & 0x800f_ffff_ffff_ffff)
        });
        check_bits("bits_sub", a.bits_sub(b), &|x, y| {
            f64::from_bits(x.to_bits().wrapping_sub(y.to_bits()))
        });
        check_bits("bits_shr", a.bits_shr::<52>(), &|x, _| {
            f64::from_bits(x.to_bits() >> 52)
        });
        check_bits("bits_shl", a.bits_shl::<11>(), &|x, _| {
            f64::from_bits(x.to_bits() << 11)
        });
        let lt = a.lt(b);
        let gt = a.gt(b);
        check_mask("lt", lt, &|x, y| x < y);
        check_mask("gt", gt, &|x, y| x > y);
        check_mask("eq_mask", a.eq_mask(b), &|x, y| x == y);
        check_mask("is_nan", a.is_nan(), &|x, _| x.is_nan());
        check_mask("is_finite", a.is_finite(), &|x, _| x.is_finite());
        check_mask(
            "bits_eq",
            a.bits_eq(0x7ff0_0000_0000_0000, 0x7ff0_0000_0000_0000),
            &|x, _| x.to_bits() & 0x7ff0_0000_0000_0000 == 0x7ff0_0000_0000_0000,
        );
        check_mask("and", lt.and(b.is_nan().not()), &|x, y| {
            x < y && !y.is_nan()
        });
        check_mask("or", gt.or(a.is_nan()), &|x, y| x > y || x.is_nan());
        assert_eq!(lt.any(), (0..R::LANES).any(|i| av[i] < bv[i]), "{name} any");
        check_bits("select", R::select(lt, a, b), &|x, y| {
            if x < y {
                x
            } else {
                y
            }
        });
    }
    let s = R::splat(-2.5);
    let f = R::from_bits_splat(0x4004_0000_0000_0000);
    for i in 0..R::LANES {
        assert_eq!(s.lane(i).to_bits(), (-2.5f64).to_bits(), "{name} splat");
        assert_eq!(f.lane(i), 2.5, "{name} from_bits_splat");
    }
}

#[test]
fn every_lane_type_does_each_operation_as_f64_does() {
    every_op_is_f64s_in_each_lane::<f64>("f64");
    every_op_is_f64s_in_each_lane::<F64x4>("F64x4");
    every_op_is_f64s_in_each_lane::<F64x8>("F64x8");
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") {
            every_op_is_f64s_in_each_lane::<x86::Avx2x4>("Avx2x4");
            every_op_is_f64s_in_each_lane::<x86::Avx2x8>("Avx2x8");
        } else {
            eprintln!("SKIP Avx2x4, Avx2x8: this CPU has no AVX2");
        }
        if std::arch::is_x86_feature_detected!("avx512f") {
            every_op_is_f64s_in_each_lane::<x86::Avx512x8>("Avx512x8");
        } else {
            eprintln!("SKIP Avx512x8: this CPU has no AVX-512F (the engine does not use it here)");
        }
    }
}
