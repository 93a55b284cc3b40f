//! Reference trajectory, eq. (31)–(33): `θr1 = sin(0.2πt)`, `θr2 = sin(0.2πt − π/4)`,
//! `θr3 = sin(0.2πt − π/2)`, with analytic first and second derivatives.

use std::f64::consts::PI;

use nalgebra::Vector3;

const W: f64 = 0.2 * PI;
const PHASE: [f64; 3] = [0.0, PI / 4.0, PI / 2.0];

use crate::math::sin_cos_n;

/// `θr`, `dθr/dt` and `d²θr/dt²` at one time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reference {
    pub theta: Vector3<f64>,
    pub dtheta: Vector3<f64>,
    pub ddtheta: Vector3<f64>,
}

/// The reference and its derivatives at `t`, from one `sin_cos` per joint (the same bits as
/// [`theta`], [`dtheta`] and [`ddtheta`]).
#[inline]
pub fn at(t: f64) -> Reference {
    let [a0, a1, a2] = sin_cos_n([W * t - PHASE[0], W * t - PHASE[1], W * t - PHASE[2]]);
    let (s, c) = (
        Vector3::new(a0.0, a1.0, a2.0),
        Vector3::new(a0.1, a1.1, a2.1),
    );
    Reference {
        theta: s,
        dtheta: c.map(|c| W * c),
        ddtheta: s.map(|s| -W * W * s),
    }
}

/// `θr(t)`.
pub fn theta(t: f64) -> Vector3<f64> {
    at(t).theta
}

/// `dθr/dt`.
pub fn dtheta(t: f64) -> Vector3<f64> {
    at(t).dtheta
}

/// `d²θr/dt²`.
pub fn ddtheta(t: f64) -> Vector3<f64> {
    at(t).ddtheta
}
