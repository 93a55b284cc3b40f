//! Forward kinematics, eq. (5)–(6) and (15)–(16): the end-effector position in the x–y plane.

use nalgebra::Vector3;

use crate::dynamics::ArmParams;

/// End-effector `(x, y)` in metres for joint angles `q` (θ1 absolute, θ2 and θ3 relative).
pub fn end_effector(params: &ArmParams, q: &Vector3<f64>) -> (f64, f64) {
    let [l1, l2, l3] = params.l;
    let a1 = q[0];
    let a2 = a1 + q[1];
    let a3 = a2 + q[2];
    let (s1, c1) = crate::math::sin_cos(a1);
    let (s2, c2) = crate::math::sin_cos(a2);
    let (s3, c3) = crate::math::sin_cos(a3);
    (l1 * c1 + l2 * c2 + l3 * c3, l1 * s1 + l2 * s2 + l3 * s3)
}
