//! `arm::dynamics`.

use arm::dynamics::*;
use nalgebra::Vector3;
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
    fn unrolled_cholesky_matches_nalgebra(q in arb_q(), b in arb_q()) {
        let d = Dynamics::new(ArmParams::NOMINAL).inertia(&q);
        let ours = cholesky_solve(&d, &b);
        let theirs = d.cholesky().expect("SPD").solve(&b);
        prop_assert!((ours - theirs).norm() <= 1e-10 * (1.0 + theirs.norm()), "{ours:?} vs {theirs:?}");
    }

    /// `stage` is `acceleration_at` at this stage's geometry and `geometry` at the next
    /// stage's angles, interleaved: the same bits as the two calls (the geometries compared
    /// whole through `Debug`, which prints each f64 so that it reads back to its bits).
    #[test]
    fn a_stage_is_the_solve_and_the_next_geometry_bit_for_bit(
        q in arb_q(), v in arb_q(), tau in arb_q(), x in arb_q(), m3 in 0.05..0.2f64,
    ) {
        let dy = Dynamics::new(ArmParams::with_m3(m3));
        let g = dy.geometry(&q);
        let (acc, next) = dy.stage(&g, &v, &tau, &x);
        let bits = |a: Vector3<f64>| a.map(f64::to_bits);
        prop_assert_eq!(bits(acc), bits(dy.acceleration_at(&g, &v, &tau)));
        prop_assert_eq!(format!("{next:?}"), format!("{:?}", dy.geometry(&x)));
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
    let dy = Dynamics::new(ArmParams {
        g: 0.0,
        ..ArmParams::NOMINAL
    });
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
