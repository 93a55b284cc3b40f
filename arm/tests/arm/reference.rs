//! `arm::reference`.

use arm::reference::*;
use std::f64::consts::PI;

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
