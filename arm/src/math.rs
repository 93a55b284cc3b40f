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

/// `[e(0), …, e(N − 1)]` (`each!(|i| e)`): one step of a computation for each of `N`
/// independent arguments, written out in place (a loop over a constant `N`, unrolled) so that
/// it compiles inside each per-ISA kernel with that kernel's instructions.
macro_rules! each {
    (|$i:ident| $e:expr) => {{
        let mut out = [R::zero(); N];
        for ($i, o) in out.iter_mut().enumerate() {
            *o = $e;
        }
        out
    }};
}

/// sin on [−π/4, π/4] of `y + yl` (`yl` the tail of the reduced argument), for each of `N`
/// arguments.
#[inline(always)]
pub(crate) fn kernel_sin<R: Real, const N: usize>(y: [R; N], yl: [R; N]) -> [R; N] {
    let s = R::splat;
    let z = each!(|i| y[i] * y[i]);
    let w = each!(|i| z[i] * z[i]);
    let r = each!(|i| s(S2) + z[i] * (s(S3) + z[i] * s(S4)) + z[i] * w[i] * (s(S5) + z[i] * s(S6)));
    let v = each!(|i| z[i] * y[i]);
    each!(|i| y[i] - ((z[i] * (s(0.5) * yl[i] - v[i] * r[i]) - yl[i]) - v[i] * s(S1)))
}

/// cos on [−π/4, π/4] of `y + yl`, for each of `N` arguments.
#[inline(always)]
pub(crate) fn kernel_cos<R: Real, const N: usize>(y: [R; N], yl: [R; N]) -> [R; N] {
    let s = R::splat;
    let z = each!(|i| y[i] * y[i]);
    let w = each!(|i| z[i] * z[i]);
    let r = each!(|i| z[i] * (s(C1) + z[i] * (s(C2) + z[i] * s(C3)))
        + w[i] * w[i] * (s(C4) + z[i] * (s(C5) + z[i] * s(C6))));
    let hz = each!(|i| s(0.5) * z[i]);
    let one_minus = each!(|i| s(1.0) - hz[i]);
    each!(|i| one_minus[i] + (((s(1.0) - one_minus[i]) - hz[i]) + (z[i] * r[i] - y[i] * yl[i])))
}

/// `(sin x, cos x)`.
#[inline(always)]
pub fn sin_cos<R: Real>(x: R) -> (R, R) {
    let [sc] = sin_cos_n([x]);
    sc
}

/// `(sin x, cos x)` of each of `N` angles, every step done for all of them before the next:
/// `N` independent dependency chains side by side in the instruction stream, so that a
/// CPU's out-of-order window holds all of them at once (the arm model's three angles).
/// Each result is [`sin_cos`]'s, bit for bit (the same operations on each angle).
#[inline(always)]
pub fn sin_cos_n<R: Real, const N: usize>(x: [R; N]) -> [(R, R); N] {
    let (big, y, yl) = reduce_n(x);
    quadrants(big, kernel_sin(y, yl), kernel_cos(y, yl))
}

/// The first step of [`sin_cos_n`]: each `x` reduced by π/2, as `big` (whose low bits hold the
/// quadrant) and the reduced argument `y + yl`.
#[inline(always)]
pub(crate) fn reduce_n<R: Real, const N: usize>(x: [R; N]) -> ([R; N], [R; N], [R; N]) {
    let s = R::splat;
    let big = each!(|i| x[i] * s(INV_PIO2) + s(MAGIC));
    let n = each!(|i| big[i] - s(MAGIC));
    // x − n·π/2 in two Cody–Waite steps; n·PIO2_1 and n·PIO2_2 are exact for |n| < 2^20.
    let t = each!(|i| x[i] - n[i] * s(PIO2_1));
    let w = each!(|i| n[i] * s(PIO2_2));
    let r = each!(|i| t[i] - w[i]);
    let w = each!(|i| n[i] * s(PIO2_2T) - ((t[i] - r[i]) - w[i]));
    let y = each!(|i| r[i] - w[i]);
    let yl = each!(|i| (r[i] - y[i]) - w[i]);
    (big, y, yl)
}

/// The last step of [`sin_cos_n`]: `(sin x, cos x)` from the quadrant and the kernels' values.
#[inline(always)]
pub(crate) fn quadrants<R: Real, const N: usize>(
    big: [R; N],
    sy: [R; N],
    cy: [R; N],
) -> [(R, R); N] {
    let mut out = [(R::zero(), R::zero()); N];
    for (i, o) in out.iter_mut().enumerate() {
        let (q1, q2, q3) = (
            big[i].bits_eq(3, 1),
            big[i].bits_eq(3, 2),
            big[i].bits_eq(3, 3),
        );
        let (sy, cy) = (sy[i], cy[i]);
        let sin = R::select(q1, cy, R::select(q2, -sy, R::select(q3, -cy, sy)));
        let cos = R::select(q1, -sy, R::select(q2, -cy, R::select(q3, sy, cy)));
        *o = (sin, cos);
    }
    out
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
    exp_n([x])[0]
}

/// [`exp`] of each of `N` values, every step done for all of them before the next (as
/// [`sin_cos_n`]): the same bits as `N` calls, in `N` chains side by side.
#[inline(always)]
pub fn exp_n<R: Real, const N: usize>(x: [R; N]) -> [R; N] {
    let s = R::splat;
    // Keep the reduction in range; the result is fixed up below for the ends.
    let xc = each!(|i| x[i].clamp(-746.0, 710.0));
    let big = each!(|i| xc[i] * s(INV_LN2) + s(MAGIC));
    let k = each!(|i| big[i] - s(MAGIC));
    let hi = each!(|i| xc[i] - k[i] * s(LN2_HI));
    let lo = each!(|i| k[i] * s(LN2_LO));
    let r = each!(|i| hi[i] - lo[i]);
    let t = each!(|i| r[i] * r[i]);
    let c =
        each!(|i| r[i]
            - t[i] * (s(P1) + t[i] * (s(P2) + t[i] * (s(P3) + t[i] * (s(P4) + t[i] * s(P5))))));
    let y = each!(|i| s(1.0) - ((lo[i] - (r[i] * c[i]) / (s(2.0) - c[i])) - hi[i]));
    // y · 2^k, 2^k in two factors built from k's bits (so that k down to −1076 stays
    // exact): kb = k + 2048 > 0 from `big`'s mantissa, h1 = kb/2, h2 = kb − h1, each factor
    // 2^(h − 1024), in plain 64-bit integer steps.
    const BIAS: u64 = (1u64 << 51) - 2048;
    let one = R::from_bits_splat(1);
    let kb = each!(|i| big[i]
        .bits_and((1u64 << 52) - 1)
        .bits_sub(R::from_bits_splat(BIAS)));
    let h1 = each!(|i| kb[i].bits_shr::<1>());
    let f1 = each!(|i| h1[i].bits_sub(one).bits_shl::<52>());
    let f2 = each!(|i| kb[i].bits_sub(h1[i]).bits_sub(one).bits_shl::<52>());
    each!(|i| {
        let v = y[i] * f1[i] * f2[i];
        let v = R::select(x[i].gt(s(709.782712893383973096)), s(f64::INFINITY), v);
        let v = R::select(x[i].lt(s(-745.13321910194110842)), s(0.0), v);
        R::select(x[i].is_nan(), x[i], v)
    })
}
