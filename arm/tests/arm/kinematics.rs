//! `arm::kinematics`.

use arm::dynamics::ArmParams;
use arm::kinematics::*;
use nalgebra::Vector3;

#[test]
fn paper_initial_reference_position() {
    // Section V: θr(0) = (0, −0.7, −1) rad gives (x, y) = (1.0769, −0.4580) m.
    let (x, y) = end_effector(&ArmParams::NOMINAL, &arm::reference::theta(0.0));
    assert!(
        (x - 1.0769).abs() < 5e-5 && (y + 0.4580).abs() < 5e-5,
        "({x}, {y})"
    );
}

#[test]
fn stretched_arm_reaches_total_length() {
    let (x, y) = end_effector(&ArmParams::NOMINAL, &Vector3::zeros());
    assert!((x - 1.4).abs() < 1e-15 && y.abs() < 1e-15);
}
