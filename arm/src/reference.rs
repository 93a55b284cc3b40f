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
