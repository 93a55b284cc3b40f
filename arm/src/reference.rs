//! Reference trajectory, eq. (31)–(33): `θr1 = sin(0.2πt)`, `θr2 = sin(0.2πt − π/4)`,
//! `θr3 = sin(0.2πt − π/2)`, with analytic first and second derivatives.

use std::f64::consts::PI;

use nalgebra::Vector3;

const W: f64 = 0.2 * PI;
const PHASE: [f64; 3] = [0.0, PI / 4.0, PI / 2.0];

use crate::math::{cos, sin};

/// `θr(t)`.
pub fn theta(t: f64) -> Vector3<f64> {
    Vector3::from_fn(|i, _| sin(W * t - PHASE[i]))
}

/// `dθr/dt`.
pub fn dtheta(t: f64) -> Vector3<f64> {
    Vector3::from_fn(|i, _| W * cos(W * t - PHASE[i]))
}

/// `d²θr/dt²`.
pub fn ddtheta(t: f64) -> Vector3<f64> {
    Vector3::from_fn(|i, _| -W * W * sin(W * t - PHASE[i]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derivatives_match_finite_differences() {
        for &t in &[0.0, 1.3, 7.7] {
            let h = 1e-5;
            let fd = (theta(t + h) - theta(t - h)) / (2.0 * h);
            assert!((fd - dtheta(t)).norm() < 1e-9);
            let fd2 = (dtheta(t + h) - dtheta(t - h)) / (2.0 * h);
            assert!((fd2 - ddtheta(t)).norm() < 1e-9);
        }
    }

    #[test]
    fn initial_reference() {
        let r = theta(0.0);
        assert_eq!(r[0], 0.0);
        assert!((r[1] + (PI / 4.0).sin()).abs() < 1e-15);
        assert_eq!(r[2], -1.0);
    }
}
