//! `control::operators`.

use control::operators::*;
use proptest::prelude::*;

const TS: f64 = 1e-3;

proptest! {
    /// The backward difference is exact on straight lines (after the start-up kick) and
    /// the trapezoid is exact on straight lines from rest.
    #[test]
    fn integer_operators_exact_on_lines(a in -5.0..5.0f64, b in -5.0..5.0f64) {
        let mut d = BackwardDifference::new(TS);
        let mut i = Trapezoid::new(TS);
        // x(t) = a + b t; the integrator sees x from k = 0 with x_{-1} = 0, so integrate
        // b t (which is 0 at k = 0) for the exact check.
        for k in 0..2000 {
            let t = k as f64 * TS;
            let dx = d.step(a + b * t);
            if k > 0 { prop_assert!((dx - b).abs() < 1e-9 * (1.0 + a.abs() / TS), "{dx} vs {b}"); }
            let y = i.step(b * t);
            prop_assert!((y - b * t * t / 2.0).abs() < 1e-12 * (1.0 + b.abs()), "{y}");
        }
    }

    /// Trapezoid of a quadratic: error is the known `Ts²/12 · x''·t` term, so the
    /// integral of `t²` is `t³/3 + Ts² t/6`, exactly.
    #[test]
    fn trapezoid_on_quadratic_has_known_error(c in -3.0..3.0f64) {
        let mut i = Trapezoid::new(TS);
        let mut y = 0.0;
        for k in 0..3000 {
            let t = k as f64 * TS;
            y = i.step(c * t * t);
        }
        let t = 2999.0 * TS;
        let exact = c * (t * t * t / 3.0 + TS * TS * t / 6.0);
        prop_assert!((y - exact).abs() < 1e-11 * (1.0 + c.abs()), "{y} vs {exact}");
    }
}

#[test]
fn backward_difference_kicks_at_start() {
    let mut d = BackwardDifference::new(TS);
    assert_eq!(d.step(0.5), 500.0);
}

/// GL of order 1 is the backward difference; of order −1 a rectangle-rule integral.
#[test]
fn gl_integer_orders() {
    let mut gl = GrunwaldLetnikov::new(1.0, TS, 10);
    let mut bd = BackwardDifference::new(TS);
    for k in 0..50 {
        let x = (k as f64 * 0.1).sin();
        assert!((gl.step(x) - bd.step(x)).abs() < 1e-9);
    }
    let mut gi = GrunwaldLetnikov::new(-1.0, TS, 10_000);
    let mut y = 0.0;
    for _ in 0..1000 {
        y = gi.step(1.0);
    }
    assert!((y - 1.0).abs() < 1e-12, "{y}");
}

/// GL of order α on `t` approximates `t^(1−α)/Γ(2−α)`: for α = 0.5, `2 sqrt(t/π)`.
#[test]
fn gl_half_derivative_of_ramp() {
    let mut gl = GrunwaldLetnikov::new(0.5, TS, 100_000);
    let mut y = 0.0;
    for k in 0..=2000 {
        y = gl.step(k as f64 * TS);
    }
    let t = 2.0f64;
    let exact = 2.0 * (t / std::f64::consts::PI).sqrt();
    assert!((y - exact).abs() < 2e-3, "{y} vs {exact}");
}

/// Oustaloup `I^λ` of a unit step approximates `t^λ/Γ(1+λ)` inside the fitted band.
#[test]
fn oustaloup_integral_of_step() {
    let lambda = 0.5;
    let mut i = Integral::fractional(lambda, TS, FractionalMethod::Oustaloup);
    let mut y = 0.0;
    for _ in 0..1000 {
        y = i.step(1.0);
    }
    let exact = 2.0 * (1.0f64 / std::f64::consts::PI).sqrt();
    assert!((y / exact - 1.0).abs() < 0.02, "{y} vs {exact}");
}
