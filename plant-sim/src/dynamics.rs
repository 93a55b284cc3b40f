//! Equation (14): `D(q) ddq + P(q, dq²) + R(q, dq_i dq_j) + G(q) = τ`, with `D`, `P`, `R`, `G`
//! exactly as printed in section II of the paper (point masses at the link ends).

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// Table I: link masses (kg), link lengths (m) and gravity (m/s², along −y).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ArmParams {
    pub m: [f64; 3],
    pub l: [f64; 3],
    pub g: f64,
}

impl ArmParams {
    /// The nominal parameters of Table I, which the controller's model always uses.
    pub const NOMINAL: ArmParams = ArmParams { m: [0.1, 0.1, 0.1], l: [0.8, 0.4, 0.2], g: 9.81 };

    /// Nominal parameters with a different end mass `m3` (the mass-variation scenarios).
    pub fn with_m3(m3: f64) -> Self {
        let mut p = Self::NOMINAL;
        p.m[2] = m3;
        p
    }
}

/// Sines and cosines the model needs, computed once per evaluation.
#[derive(Clone, Copy, Debug)]
struct Trig {
    c1: f64,
    c12: f64,
    c123: f64,
    s2: f64,
    c2: f64,
    s3: f64,
    c3: f64,
    s23: f64,
    c23: f64,
}

impl Trig {
    #[inline]
    fn new(q: &Vector3<f64>) -> Self {
        let (s2, c2) = q[1].sin_cos();
        let (s3, c3) = q[2].sin_cos();
        let (s23, c23) = (q[1] + q[2]).sin_cos();
        Trig {
            c1: q[0].cos(),
            c12: (q[0] + q[1]).cos(),
            c123: (q[0] + q[1] + q[2]).cos(),
            s2,
            c2,
            s3,
            c3,
            s23,
            c23,
        }
    }
}

/// The arm model for one parameter set, with the parameter products precomputed.
#[derive(Clone, Copy, Debug)]
pub struct Dynamics {
    pub params: ArmParams,
}

impl Dynamics {
    pub fn new(params: ArmParams) -> Self {
        Dynamics { params }
    }

    /// Inertia matrix `D(q)`, symmetric positive definite.
    pub fn inertia(&self, q: &Vector3<f64>) -> Matrix3<f64> {
        self.inertia_t(&Trig::new(q))
    }

    #[inline]
    fn inertia_t(&self, t: &Trig) -> Matrix3<f64> {
        let [m1, m2, m3] = self.params.m;
        let [l1, l2, l3] = self.params.l;
        let d11 = (m1 + m2 + m3) * l1 * l1
            + (m2 + m3) * l2 * l2
            + m3 * l3 * l3
            + 2.0 * m3 * l1 * l3 * t.c23
            + 2.0 * (m2 + m3) * l1 * l2 * t.c2
            + 2.0 * m3 * l2 * l3 * t.c3;
        let d12 = (m2 + m3) * l2 * l2
            + m3 * l3 * l3
            + m3 * l1 * l3 * t.c23
            + (m2 + m3) * l1 * l2 * t.c2
            + 2.0 * m3 * l2 * l3 * t.c3;
        let d13 = m3 * l3 * l3 + m3 * l1 * l3 * t.c23 + m3 * l2 * l3 * t.c3;
        let d22 = (m2 + m3) * l2 * l2 + m3 * l3 * l3 + 2.0 * m3 * l2 * l3 * t.c3;
        let d23 = m3 * l3 * l3 + m3 * l2 * l3 * t.c3;
        let d33 = m3 * l3 * l3;
        Matrix3::new(d11, d12, d13, d12, d22, d23, d13, d23, d33)
    }

    /// `P + R + G`: centrifugal, Coriolis and gravity terms, as printed.
    pub fn bias(&self, q: &Vector3<f64>, dq: &Vector3<f64>) -> Vector3<f64> {
        self.bias_t(&Trig::new(q), dq)
    }

    #[inline]
    fn bias_t(&self, t: &Trig, dq: &Vector3<f64>) -> Vector3<f64> {
        let [m1, m2, m3] = self.params.m;
        let [l1, l2, l3] = self.params.l;
        let g = self.params.g;
        let (w1, w2, w3) = (dq[0], dq[1], dq[2]);
        let a = l1 * (m3 * l3 * t.s23 + m2 * l2 * t.s2 + m3 * l2 * t.s2);
        let b = m3 * l3 * (l1 * t.s23 + l2 * t.s3);
        let c = m3 * l2 * l3 * t.s3;
        // Centrifugal terms P.
        let p1 = -a * w2 * w2 - b * w3 * w3;
        let p2 = a * w1 * w1 - c * w3 * w3;
        let p3 = b * w1 * w1 + c * w2 * w2;
        // Coriolis terms R.
        let r1 = -2.0 * l1 * (m3 * l3 * t.s23 + (m2 + m3) * l2 * t.s2) * w1 * w2
            - 2.0 * b * w2 * w3
            - 2.0 * b * w1 * w3;
        let r2 = -2.0 * c * w1 * w3 - 2.0 * c * w2 * w3;
        let r3 = 2.0 * c * w1 * w2;
        // Gravity terms G.
        let g3 = m3 * g * l3 * t.c123;
        let g2 = (m2 + m3) * g * l2 * t.c12 + g3;
        let g1 = (m1 + m2 + m3) * g * l1 * t.c1 + g2;
        Vector3::new(p1 + r1 + g1, p2 + r2 + g2, p3 + r3 + g3)
    }

    /// `D(q)`, and `P + R + G`, from one trigonometric evaluation.
    pub fn terms(&self, q: &Vector3<f64>, dq: &Vector3<f64>) -> (Matrix3<f64>, Vector3<f64>) {
        let t = Trig::new(q);
        (self.inertia_t(&t), self.bias_t(&t, dq))
    }

    /// Forward dynamics: `ddq` from `D ddq = τ − P − R − G` by Cholesky (never an inverse).
    /// A `D` that is not positive definite (only possible for non-finite `q`) gives NaN.
    pub fn acceleration(&self, q: &Vector3<f64>, dq: &Vector3<f64>, tau: &Vector3<f64>) -> Vector3<f64> {
        let (d, h) = self.terms(q, dq);
        match d.cholesky() {
            Some(ch) => ch.solve(&(tau - h)),
            None => Vector3::repeat(f64::NAN),
        }
    }

    /// Inverse dynamics: `D(q) v + P + R + G` (the feedback-linearising torque, SPEC §8).
    pub fn inverse(&self, q: &Vector3<f64>, dq: &Vector3<f64>, v: &Vector3<f64>) -> Vector3<f64> {
        let (d, h) = self.terms(q, dq);
        d * v + h
    }

    /// Total mechanical energy: `½ dqᵀ D dq + PE` (eq. 7–11).
    pub fn energy(&self, q: &Vector3<f64>, dq: &Vector3<f64>) -> f64 {
        let [m1, m2, m3] = self.params.m;
        let [l1, l2, l3] = self.params.l;
        let ke = 0.5 * dq.dot(&(self.inertia(q) * dq));
        let y1 = l1 * q[0].sin();
        let y2 = y1 + l2 * (q[0] + q[1]).sin();
        let y3 = y2 + l3 * (q[0] + q[1] + q[2]).sin();
        ke + self.params.g * (m1 * y1 + m2 * y2 + m3 * y3)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn arb_q() -> impl Strategy<Value = Vector3<f64>> {
        (-10.0..10.0f64, -10.0..10.0f64, -10.0..10.0f64).prop_map(|(a, b, c)| Vector3::new(a, b, c))
    }

    proptest! {
        #[test]
        fn inertia_is_symmetric_positive_definite(q in arb_q(), m3 in 0.05..0.2f64) {
            let d = Dynamics::new(ArmParams::with_m3(m3)).inertia(&q);
            prop_assert_eq!(d, d.transpose());
            let eig = d.symmetric_eigenvalues();
            for e in eig.iter() { prop_assert!(*e > 0.0, "eigenvalue {e} of D at {q:?}"); }
        }

        #[test]
        fn forward_and_inverse_dynamics_agree(q in arb_q(), dq in arb_q(), v in arb_q()) {
            let dy = Dynamics::new(ArmParams::NOMINAL);
            let tau = dy.inverse(&q, &dq, &v);
            let back = dy.acceleration(&q, &dq, &tau);
            prop_assert!((back - v).norm() <= 1e-9 * (1.0 + v.norm()), "{back:?} vs {v:?}");
        }
    }

    /// The D, P, R, G terms are consistent with a Lagrangian: `dqᵀ (P + R)` must equal
    /// `½ dqᵀ Ḋ dq` for any state (the skew-symmetry property), which a typo in any printed
    /// centrifugal or Coriolis coefficient breaks.
    #[test]
    fn coriolis_terms_do_no_work_beyond_inertia_change() {
        let dy = Dynamics::new(ArmParams { g: 0.0, ..ArmParams::NOMINAL });
        let q = Vector3::new(0.3, -0.7, 1.1);
        let dq = Vector3::new(0.9, -1.3, 2.1);
        let h = 1e-6;
        let d_dot = (dy.inertia(&(q + dq * h)) - dy.inertia(&(q - dq * h))) / (2.0 * h);
        let lhs = dq.dot(&dy.bias(&q, &dq));
        let rhs = 0.5 * dq.dot(&(d_dot * dq));
        assert!((lhs - rhs).abs() < 1e-8, "{lhs} vs {rhs}");
    }

    #[test]
    fn gravity_matches_potential_gradient() {
        let dy = Dynamics::new(ArmParams::NOMINAL);
        let q = Vector3::new(0.4, -0.2, 0.9);
        let zero = Vector3::zeros();
        let g = dy.bias(&q, &zero);
        for i in 0..3 {
            let mut e = Vector3::zeros();
            e[i] = 1e-6;
            let grad = (dy.energy(&(q + e), &zero) - dy.energy(&(q - e), &zero)) / 2e-6;
            assert!((grad - g[i]).abs() < 1e-7, "joint {i}: {grad} vs {}", g[i]);
        }
    }
}
