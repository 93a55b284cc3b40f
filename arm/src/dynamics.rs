//! Equation (14): `D(q) ddq + P(q, dq²) + R(q, dq_i dq_j) + G(q) = τ`, with `D`, `P`, `R`, `G`
//! exactly as printed in section II of the paper (point masses at the link ends).

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use crate::lanes::{LaneState, Mask, Real};
use crate::math;
use crate::schedule::boundary;

/// Table I: link masses (kg), link lengths (m) and gravity (m/s², along −y).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ArmParams {
    pub m: [f64; 3],
    pub l: [f64; 3],
    pub g: f64,
}

impl ArmParams {
    /// The nominal parameters of Table I, which the controller's model always uses.
    pub const NOMINAL: ArmParams = ArmParams {
        m: [0.1, 0.1, 0.1],
        l: [0.8, 0.4, 0.2],
        g: 9.81,
    };

    /// Nominal parameters with a different end mass `m3` (the mass-variation scenarios).
    pub fn with_m3(m3: f64) -> Self {
        let mut p = Self::NOMINAL;
        p.m[2] = m3;
        p
    }
}

/// Sines and cosines the model needs, computed once per evaluation.
#[derive(Clone, Copy, Debug)]
struct Trig<R> {
    c1: R,
    c12: R,
    c123: R,
    s2: R,
    c2: R,
    s3: R,
    c3: R,
    s23: R,
    c23: R,
}

impl<R: Real> Trig<R> {
    /// Three `sin_cos` calls and the angle-addition formulas, instead of nine trigonometric
    /// calls: the model is evaluated 40 times per control period, so this is the plant's
    /// hot spot. The results differ from direct evaluation by a few ulps.
    #[inline(always)]
    fn new(q: &Vector3<R>) -> Self {
        Self::of(math::sin_cos_n([q[0], q[1], q[2]]))
    }

    /// The combinations, from `(sin, cos)` of the three angles.
    #[inline(always)]
    fn of(sc: [(R, R); 3]) -> Self {
        let [(s1, c1), (s2, c2), (s3, c3)] = sc;
        let c12 = c1 * c2 - s1 * s2;
        let s12 = s1 * c2 + c1 * s2;
        Trig {
            c1,
            c12,
            c123: c12 * c3 - s12 * s3,
            s2,
            c2,
            s3,
            c3,
            s23: s2 * c3 + c2 * s3,
            c23: c2 * c3 - s2 * s3,
        }
    }
}

/// The arm model for one parameter set per lane (one for `f64`), with the parameter products
/// precomputed.
#[derive(Clone, Copy, Debug)]
pub struct Dynamics<R: Real = f64> {
    /// The parameters (in a batch, lane 0's as built: nothing in a batch reads them, and
    /// moving a run between lanes does not change them).
    pub params: ArmParams,
    c: Coefficients<R>,
}

/// Products of masses, lengths and g that the printed terms use, named after the term.
#[derive(Clone, Copy, Debug)]
struct Coefficients<R> {
    d11: R,
    d12: R,
    d22: R,
    d33: R,
    m3l1l3: R,
    m23l1l2: R,
    m3l2l3: R,
    two_m3l1l3: R,
    two_m23l1l2: R,
    two_m3l2l3: R,
    l1m3l3: R,
    l1m23l2: R,
    g1: R,
    g2: R,
    g3: R,
}

crate::lane_fields!(Coefficients {
    d11,
    d12,
    d22,
    d33,
    m3l1l3,
    m23l1l2,
    m3l2l3,
    two_m3l1l3,
    two_m23l1l2,
    two_m3l2l3,
    l1m3l3,
    l1m23l2,
    g1,
    g2,
    g3,
});

impl<R: Real> LaneState for Dynamics<R> {
    fn copy_lane(&mut self, i: usize, src: &Self, j: usize) {
        if R::LANES == 1 {
            self.params = src.params;
        }
        self.c.copy_lane(i, &src.c, j);
    }
}

impl Coefficients<f64> {
    fn of(params: &ArmParams) -> Self {
        let [m1, m2, m3] = params.m;
        let [l1, l2, l3] = params.l;
        let g = params.g;
        Coefficients {
            d11: (m1 + m2 + m3) * l1 * l1 + (m2 + m3) * l2 * l2 + m3 * l3 * l3,
            d12: (m2 + m3) * l2 * l2 + m3 * l3 * l3,
            d22: (m2 + m3) * l2 * l2 + m3 * l3 * l3,
            d33: m3 * l3 * l3,
            m3l1l3: m3 * l1 * l3,
            m23l1l2: (m2 + m3) * l1 * l2,
            m3l2l3: m3 * l2 * l3,
            two_m3l1l3: 2.0 * (m3 * l1 * l3),
            two_m23l1l2: 2.0 * ((m2 + m3) * l1 * l2),
            two_m3l2l3: 2.0 * (m3 * l2 * l3),
            l1m3l3: l1 * m3 * l3,
            l1m23l2: l1 * (m2 + m3) * l2,
            g1: (m1 + m2 + m3) * g * l1,
            g2: (m2 + m3) * g * l2,
            g3: m3 * g * l3,
        }
    }
}

impl Dynamics<f64> {
    pub fn new(params: ArmParams) -> Self {
        Dynamics {
            params,
            c: Coefficients::of(&params),
        }
    }
}

impl<R: Real> Dynamics<R> {
    /// The model with lane `i`'s parameters from `params(i)`.
    pub fn lanes(params: impl Fn(usize) -> ArmParams) -> Self {
        let cs: Vec<Coefficients<f64>> = (0..R::LANES)
            .map(|i| Coefficients::of(&params(i)))
            .collect();
        let f = |g: fn(&Coefficients<f64>) -> f64| R::from_lanes(|i| g(&cs[i]));
        Dynamics {
            params: params(0),
            c: Coefficients {
                d11: f(|c| c.d11),
                d12: f(|c| c.d12),
                d22: f(|c| c.d22),
                d33: f(|c| c.d33),
                m3l1l3: f(|c| c.m3l1l3),
                m23l1l2: f(|c| c.m23l1l2),
                m3l2l3: f(|c| c.m3l2l3),
                two_m3l1l3: f(|c| c.two_m3l1l3),
                two_m23l1l2: f(|c| c.two_m23l1l2),
                two_m3l2l3: f(|c| c.two_m3l2l3),
                l1m3l3: f(|c| c.l1m3l3),
                l1m23l2: f(|c| c.l1m23l2),
                g1: f(|c| c.g1),
                g2: f(|c| c.g2),
                g3: f(|c| c.g3),
            },
        }
    }

    /// Inertia matrix `D(q)`, symmetric positive definite.
    pub fn inertia(&self, q: &Vector3<R>) -> Matrix3<R> {
        self.inertia_t(&Trig::new(q))
    }

    #[inline(always)]
    fn inertia_t(&self, t: &Trig<R>) -> Matrix3<R> {
        let c = &self.c;
        let d11 = c.d11 + c.two_m3l1l3 * t.c23 + c.two_m23l1l2 * t.c2 + c.two_m3l2l3 * t.c3;
        let d12 = c.d12 + c.m3l1l3 * t.c23 + c.m23l1l2 * t.c2 + c.two_m3l2l3 * t.c3;
        let d13 = c.d33 + c.m3l1l3 * t.c23 + c.m3l2l3 * t.c3;
        let d22 = c.d22 + c.two_m3l2l3 * t.c3;
        let d23 = c.d33 + c.m3l2l3 * t.c3;
        Matrix3::new(d11, d12, d13, d12, d22, d23, d13, d23, c.d33)
    }

    /// `P + R + G`: centrifugal, Coriolis and gravity terms.
    pub fn bias(&self, q: &Vector3<R>, dq: &Vector3<R>) -> Vector3<R> {
        self.bias_t(&Trig::new(q), dq)
    }

    /// The printed `P` and `R` share three coefficients, `a = l1 (m3 l3 s23 + (m2 + m3) l2 s2)`
    /// (the paper writes `m2 l2 s2 + m3 l2 s2`), `b = m3 l3 (l1 s23 + l2 s3)` and
    /// `e = m3 l2 l3 s3`:
    ///
    ///   P1 = −a w2² − b w3²,  R1 = −2a w1w2 − 2b w2w3 − 2b w1w3,
    ///   P2 =  a w1² − e w3²,  R2 = −2e w1w3 − 2e w2w3,
    ///   P3 =  b w1² + e w2²,  R3 =  2e w1w2,
    ///
    /// so with `u = w2² + 2 w1w2` and `v = w3² + 2 (w1w3 + w2w3)`:
    /// `P1 + R1 = −a u − b v`, `P2 + R2 = a w1² − e v`, `P3 + R3 = b w1² + e u`.
    /// Gravity is `G3 = g3 c123`, `G2 = g2 c12 + G3`, `G1 = g1 c1 + G2`.
    #[inline(always)]
    fn bias_t(&self, t: &Trig<R>, dq: &Vector3<R>) -> Vector3<R> {
        self.bias_terms(t).at(dq)
    }

    /// The angle-only coefficients of `P + R + G` (see [`Dynamics::bias_t`]).
    #[inline(always)]
    fn bias_terms(&self, t: &Trig<R>) -> BiasTerms<R> {
        let c = &self.c;
        let g3 = c.g3 * t.c123;
        let g2 = c.g2 * t.c12 + g3;
        BiasTerms {
            a: c.l1m3l3 * t.s23 + c.l1m23l2 * t.s2,
            b: c.m3l1l3 * t.s23 + c.m3l2l3 * t.s3,
            e: c.m3l2l3 * t.s3,
            g1: c.g1 * t.c1 + g2,
            g2,
            g3,
        }
    }

    /// `D(q)`, and `P + R + G`, from one trigonometric evaluation.
    #[inline(always)]
    pub fn terms(&self, q: &Vector3<R>, dq: &Vector3<R>) -> (Matrix3<R>, Vector3<R>) {
        let t = Trig::new(q);
        (self.inertia_t(&t), self.bias_t(&t, dq))
    }

    /// Forward dynamics: `ddq` from `D ddq = τ − P − R − G` by Cholesky (never an inverse).
    /// A `D` that is not positive definite (only possible for non-finite `q`) gives NaN.
    #[inline(always)]
    pub fn acceleration(&self, q: &Vector3<R>, dq: &Vector3<R>, tau: &Vector3<R>) -> Vector3<R> {
        self.acceleration_at(&self.geometry(q), dq, tau)
    }

    /// The part of [`Dynamics::acceleration`] that depends on the angles alone: `D(q)` and
    /// the angle-only coefficients of `P + R + G` (the same operations as one whole
    /// evaluation, split where the joint rates come in).
    #[inline(always)]
    pub fn geometry(&self, q: &Vector3<R>) -> Geometry<R> {
        let t = Trig::new(q);
        Geometry {
            d: self.inertia_t(&t),
            bias: self.bias_terms(&t),
        }
    }

    /// [`Dynamics::acceleration`] at angles whose [`Dynamics::geometry`] is `g`: `D`
    /// factorised and solved.
    #[inline(always)]
    pub fn acceleration_at(
        &self,
        g: &Geometry<R>,
        dq: &Vector3<R>,
        tau: &Vector3<R>,
    ) -> Vector3<R> {
        Ldl::of(&g.d).solve(&(tau - g.bias.at(dq)))
    }

    /// One RK4 stage: [`Dynamics::acceleration_at`] the stage's geometry `g`, and
    /// [`Dynamics::geometry`] at the next stage's angles `x_next` (which need this stage's
    /// rates, not its acceleration), the same operations on the same values as those two
    /// calls, in an order that lets them overlap.
    ///
    /// The two are independent chains of about the same length: the factorisation's three
    /// divisions in a row, then the solve; the angles' reduction, the `sin_cos` kernels, then
    /// `D` and `P + R + G`. One after the other, as LLVM schedules them whatever the source's
    /// order, the operations waiting on the divisions fill the core's FP scheduler and the
    /// geometry's ready work waits behind them, so a stage takes about the sum of both. Here
    /// each step of the factorisation is followed, across a [`boundary`], by a step of the
    /// geometry that can run while the division waits (on Zen 3 the AVX2 plant stage took
    /// 0.83× the time; docs/performance.md).
    #[inline(always)]
    pub fn stage(
        &self,
        g: &Geometry<R>,
        v: &Vector3<R>,
        tau: &Vector3<R>,
        x_next: &Vector3<R>,
    ) -> (Vector3<R>, Geometry<R>) {
        let r1 = Ldl::step1(&g.d);
        let b = tau - g.bias.at(v);
        boundary();
        let (big, y, yl) = math::reduce_n([x_next[0], x_next[1], x_next[2]]);
        boundary();
        let s2 = Ldl::step2(&g.d, r1);
        boundary();
        let sy = math::kernel_sin(y, yl);
        boundary();
        let ldl = Ldl::step3(&g.d, r1, s2);
        boundary();
        let cy = math::kernel_cos(y, yl);
        boundary();
        let acc = ldl.solve(&b);
        boundary();
        let t = Trig::of(math::quadrants(big, sy, cy));
        let d = self.inertia_t(&t);
        boundary();
        let bias = self.bias_terms(&t);
        (acc, Geometry { d, bias })
    }

    /// Inverse dynamics: `D(q) v + P + R + G` (the feedback-linearising torque, SPEC §8).
    #[inline(always)]
    pub fn inverse(&self, q: &Vector3<R>, dq: &Vector3<R>, v: &Vector3<R>) -> Vector3<R> {
        let (d, h) = self.terms(q, dq);
        d * v + h
    }
}

impl Dynamics<f64> {
    /// Total mechanical energy: `½ dqᵀ D dq + PE` (eq. 7–11).
    pub fn energy(&self, q: &Vector3<f64>, dq: &Vector3<f64>) -> f64 {
        let [m1, m2, m3] = self.params.m;
        let [l1, l2, l3] = self.params.l;
        let ke = 0.5 * dq.dot(&(self.inertia(q) * dq));
        let y1 = l1 * math::sin(q[0]);
        let y2 = y1 + l2 * math::sin(q[0] + q[1]);
        let y3 = y2 + l3 * math::sin(q[0] + q[1] + q[2]);
        ke + self.params.g * (m1 * y1 + m2 * y2 + m3 * y3)
    }
}

/// The angle-only coefficients of `P + R + G` (see `bias_t`).
#[derive(Clone, Copy, Debug)]
struct BiasTerms<R> {
    a: R,
    b: R,
    e: R,
    g1: R,
    g2: R,
    g3: R,
}

impl<R: Real> BiasTerms<R> {
    /// `P + R + G` at joint rates `dq`.
    #[inline(always)]
    fn at(&self, dq: &Vector3<R>) -> Vector3<R> {
        let two = R::splat(2.0);
        let (w1, w2, w3) = (dq[0], dq[1], dq[2]);
        let (a, b, e) = (self.a, self.b, self.e);
        let w11 = w1 * w1;
        let u = w2 * w2 + two * (w1 * w2);
        let v = w3 * w3 + two * (w1 * w3 + w2 * w3);
        Vector3::new(
            self.g1 - (a * u + b * v),
            self.g2 + (a * w11 - e * v),
            self.g3 + (b * w11 + e * u),
        )
    }
}

/// One evaluation's angle-only part ([`Dynamics::geometry`]).
#[derive(Clone, Copy, Debug)]
pub struct Geometry<R: Real> {
    d: Matrix3<R>,
    bias: BiasTerms<R>,
}

/// The square-root-free Cholesky factorisation `D = L diag(d) Lᵀ` of a symmetric 3 × 3
/// matrix, unrolled, with the reciprocals of `d`: three reciprocals and no square root on the
/// critical path (nalgebra's generic decomposition was half of the plant's run time). A
/// matrix that is not positive definite gives NaN (per lane) in [`Ldl::solve`].
#[derive(Clone, Copy, Debug)]
struct Ldl<R: Real> {
    l21: R,
    l31: R,
    l32: R,
    r1: R,
    r2: R,
    r3: R,
    pd: R::Mask,
}

impl<R: Real> Ldl<R> {
    #[inline(always)]
    fn of(a: &Matrix3<R>) -> Self {
        let r1 = Self::step1(a);
        let s2 = Self::step2(a, r1);
        Self::step3(a, r1, s2)
    }

    /// The factorisation in the three steps of its division chain, each needing the last
    /// one's reciprocal ([`Dynamics::stage`] puts other work between them): `r1 = 1/d1`.
    #[inline(always)]
    fn step1(a: &Matrix3<R>) -> R {
        R::splat(1.0) / a[(0, 0)]
    }

    /// `[l21, l31, d2, r2]`.
    #[inline(always)]
    fn step2(a: &Matrix3<R>, r1: R) -> [R; 4] {
        let l21 = a[(1, 0)] * r1;
        let l31 = a[(2, 0)] * r1;
        let d2 = a[(1, 1)] - l21 * a[(1, 0)];
        [l21, l31, d2, R::splat(1.0) / d2]
    }

    /// `l32, d3, r3`: the factorisation.
    #[inline(always)]
    fn step3(a: &Matrix3<R>, r1: R, [l21, l31, d2, r2]: [R; 4]) -> Self {
        let zero = R::splat(0.0);
        let d1 = a[(0, 0)];
        let l32 = (a[(2, 1)] - l31 * a[(1, 0)]) * r2;
        let d3 = a[(2, 2)] - l31 * a[(2, 0)] - l32 * l32 * d2;
        let r3 = R::splat(1.0) / d3;
        // Not positive definite (NaN included: the comparisons are false): NaN.
        let pd = d1.gt(zero).and(d2.gt(zero)).and(d3.gt(zero));
        Ldl {
            l21,
            l31,
            l32,
            r1,
            r2,
            r3,
            pd,
        }
    }

    /// `x` with `D x = b`: `L y = b`, then `diag(d) Lᵀ x = y`.
    #[inline(always)]
    fn solve(&self, b: &Vector3<R>) -> Vector3<R> {
        let Ldl {
            l21,
            l31,
            l32,
            r1,
            r2,
            r3,
            pd,
        } = *self;
        let y1 = b[0];
        let y2 = b[1] - l21 * y1;
        let y3 = b[2] - l31 * y1 - l32 * y2;
        let x3 = y3 * r3;
        let x2 = y2 * r2 - l32 * x3;
        let x1 = y1 * r1 - l21 * x2 - l31 * x3;
        let nan = R::splat(f64::NAN);
        Vector3::new(
            R::select(pd, x1, nan),
            R::select(pd, x2, nan),
            R::select(pd, x3, nan),
        )
    }
}

/// Solves `D x = b` for symmetric positive definite `D` by the square-root-free Cholesky
/// factorisation (`Ldl`). A matrix that is not positive definite gives NaN (per lane).
#[inline(always)]
pub fn cholesky_solve<R: Real>(a: &Matrix3<R>, b: &Vector3<R>) -> Vector3<R> {
    Ldl::of(a).solve(b)
}
