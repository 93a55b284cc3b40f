//! The transcendental functions of every model and controller path, written once over
//! [`Real`] so that the plant process, the controller's nominal model, the offline loop and the
//! tuner's SIMD lanes all compute the same bits, on any platform (they no longer call the
//! platform's libm).
//!
//! - `sin_cos`: Cody–Waite reduction by π/2 with two 33-bit pieces of π/2 and their tails
//!   (always both steps, so there is no branch on the value), then the classic minimax kernels
//!   on [−π/4, π/4] (the published coefficients of Sun's fdlibm `k_sin`/`k_cos`). Within 1 ulp
//!   of the true value for |x| < 2¹⁹·π/2; the tests compare it with the standard library over
//!   millions of points.
//! - `exp`: reduction by ln 2 (`k = round(x/ln 2)`), the fdlibm rational approximation on
//!   [−ln2/2, ln2/2], and the scale by 2^k built from its bits (two steps below 2^−1022).
//!
//! Design-time functions (the Oustaloup corners, the Grünwald–Letnikov scale) use the `libm`
//! crate, which is the same code on every platform.

#![allow(clippy::excessive_precision, clippy::approx_constant)] // the fdlibm constants, as published

use crate::lanes::Real;

const INV_PIO2: f64 = 6.36619772367581382433e-01;
/// 1.5·2^52: `x + MAGIC − MAGIC` rounds `x` to the nearest integer, ties to even, for
/// |x| < 2^51 (the sum's unit in the last place is 1), with two plain additions that need no
/// SSE4.1 `round` instruction; and the sum's low mantissa bits are that integer, modulo
/// powers of two.
const MAGIC: f64 = 6755399441055744.0;
/// π/2 in pieces: 33 bits, the next 33 bits, and the tails of each.
const PIO2_1: f64 = 1.57079632673412561417e+00;
const PIO2_2: f64 = 6.07710050630396597660e-11;
const PIO2_2T: f64 = 2.02226624879595063154e-21;

const S1: f64 = -1.66666666666666324348e-01;
const S2: f64 = 8.33333333332248946124e-03;
const S3: f64 = -1.98412698298579493134e-04;
const S4: f64 = 2.75573137070700676789e-06;
const S5: f64 = -2.50507602534068634195e-08;
const S6: f64 = 1.58969099521155010221e-10;

const C1: f64 = 4.16666666666666019037e-02;
const C2: f64 = -1.38888888888741095749e-03;
const C3: f64 = 2.48015872894767294178e-05;
const C4: f64 = -2.75573143513906633035e-07;
const C5: f64 = 2.08757232129817482790e-09;
const C6: f64 = -1.13596475577881948265e-11;

/// sin on [−π/4, π/4] of `y + yl` (`yl` the tail of the reduced argument).
#[inline(always)]
fn kernel_sin<R: Real>(y: R, yl: R) -> R {
    let s = R::splat;
    let z = y * y;
    let w = z * z;
    let r = s(S2) + z * (s(S3) + z * s(S4)) + z * w * (s(S5) + z * s(S6));
    let v = z * y;
    y - ((z * (s(0.5) * yl - v * r) - yl) - v * s(S1))
}

/// cos on [−π/4, π/4] of `y + yl`.
#[inline(always)]
fn kernel_cos<R: Real>(y: R, yl: R) -> R {
    let s = R::splat;
    let z = y * y;
    let w = z * z;
    let r = z * (s(C1) + z * (s(C2) + z * s(C3))) + w * w * (s(C4) + z * (s(C5) + z * s(C6)));
    let hz = s(0.5) * z;
    let one_minus = s(1.0) - hz;
    one_minus + (((s(1.0) - one_minus) - hz) + (z * r - y * yl))
}

/// `(sin x, cos x)`.
#[inline(always)]
pub fn sin_cos<R: Real>(x: R) -> (R, R) {
    let s = R::splat;
    let big = x * s(INV_PIO2) + s(MAGIC);
    let n = big - s(MAGIC);
    // x − n·π/2 in two Cody–Waite steps; n·PIO2_1 and n·PIO2_2 are exact for |n| < 2^20.
    let t = x - n * s(PIO2_1);
    let w = n * s(PIO2_2);
    let r = t - w;
    let w = n * s(PIO2_2T) - ((t - r) - w);
    let y = r - w;
    let yl = (r - y) - w;
    let (sy, cy) = (kernel_sin(y, yl), kernel_cos(y, yl));
    let (q1, q2, q3) = (big.bits_eq(3, 1), big.bits_eq(3, 2), big.bits_eq(3, 3));
    let sin = R::select(q1, cy, R::select(q2, -sy, R::select(q3, -cy, sy)));
    let cos = R::select(q1, -sy, R::select(q2, -cy, R::select(q3, sy, cy)));
    (sin, cos)
}

#[inline(always)]
pub fn sin<R: Real>(x: R) -> R {
    sin_cos(x).0
}

#[inline(always)]
pub fn cos<R: Real>(x: R) -> R {
    sin_cos(x).1
}

const LN2_HI: f64 = 6.93147180369123816490e-01;
const LN2_LO: f64 = 1.90821492927058770002e-10;
const INV_LN2: f64 = 1.44269504088896338700e+00;
const P1: f64 = 1.66666666666666019037e-01;
const P2: f64 = -2.77777777770155933842e-03;
const P3: f64 = 6.61375632143793436117e-05;
const P4: f64 = -1.65339022054652515390e-06;
const P5: f64 = 4.13813679705723846039e-08;

/// `e^x`: `inf` above 709.78, 0 below −745.13, NaN for NaN.
#[inline(always)]
pub fn exp<R: Real>(x: R) -> R {
    let s = R::splat;
    // Keep the reduction in range; the result is fixed up below for the ends.
    let xc = x.clamp(-746.0, 710.0);
    let big = xc * s(INV_LN2) + s(MAGIC);
    let k = big - s(MAGIC);
    let hi = xc - k * s(LN2_HI);
    let lo = k * s(LN2_LO);
    let r = hi - lo;
    let t = r * r;
    let c = r - t * (s(P1) + t * (s(P2) + t * (s(P3) + t * (s(P4) + t * s(P5)))));
    let y = s(1.0) - ((lo - (r * c) / (s(2.0) - c)) - hi);
    // y · 2^k, 2^k in two factors built from k's bits (so that k down to −1076 stays
    // exact): kb = k + 2048 > 0 from `big`'s mantissa, h1 = kb/2, h2 = kb − h1, each factor
    // 2^(h − 1024), in plain 64-bit integer steps.
    const BIAS: u64 = (1u64 << 51) - 2048;
    let one = R::from_bits_splat(1);
    let kb = big
        .bits_and((1u64 << 52) - 1)
        .bits_sub(R::from_bits_splat(BIAS));
    let h1 = kb.bits_shr::<1>();
    let f1 = h1.bits_sub(one).bits_shl::<52>();
    let f2 = kb.bits_sub(h1).bits_sub(one).bits_shl::<52>();
    let v = y * f1 * f2;
    let v = R::select(x.gt(s(709.782712893383973096)), s(f64::INFINITY), v);
    let v = R::select(x.lt(s(-745.13321910194110842)), s(0.0), v);
    R::select(x.is_nan(), x, v)
}
