//! `control::linearisation`.

use arm::{ArmParams, Dynamics};
use control::linearisation::*;
use nalgebra::Vector3;

/// Against the nominal plant, the linearised arm follows the commanded acceleration.
#[test]
fn nominal_plant_realises_commanded_acceleration() {
    let fl = FeedbackLinearisation::<f64>::default();
    let q = Vector3::new(0.1, -0.6, -0.9);
    let dq = Vector3::new(0.2, 0.1, -0.3);
    let v = Vector3::new(1.0, -2.0, 0.5);
    let tau = fl.torque(&q, &dq, &Vector3::zeros(), &v);
    let ddq = Dynamics::new(ArmParams::NOMINAL).acceleration(&q, &dq, &tau);
    assert!((ddq - v).norm() < 1e-12);
}

#[test]
fn command_is_clamped() {
    let fl = FeedbackLinearisation::<f64>::default();
    let big = Vector3::repeat(1e6);
    let z = Vector3::zeros();
    assert_eq!(fl.torque(&z, &z, &z, &big), Vector3::repeat(200.0));
    assert_eq!(fl.torque(&z, &z, &z, &-big), Vector3::repeat(-200.0));
}

/// The compensation adds `b̂·θ̇r + f̂c·sign(θ̇r)` on the joints that have it, nothing on
/// the others, and nothing at all without it.
#[test]
fn friction_compensation_adds_its_nominal_friction() {
    use control::gains::FrictionTerms;
    use control::{ControllerId, GainSet};
    let g = GainSet::resolve("paper", ControllerId::FofpdI)
        .unwrap()
        .gains;
    let t = |b, c| FrictionTerms {
        viscous: Some(b),
        coulomb: Some(c),
    };
    let comp = g.with_friction([t(0.5, 0.25), FrictionTerms::default(), t(0.125, 2.0)]);
    let plain = FeedbackLinearisation::<f64>::default().with_friction(&[g]);
    let fl = FeedbackLinearisation::<f64>::default().with_friction(&[comp]);
    let q = Vector3::new(0.1, -0.6, -0.9);
    let dq = Vector3::new(0.2, 0.1, -0.3);
    let v = Vector3::new(1.0, -2.0, 0.5);
    let dr = Vector3::new(2.0, -1.0, -4.0);
    let base = FeedbackLinearisation::<f64>::default().torque(&q, &dq, &dr, &v);
    assert_eq!(plain.torque(&q, &dq, &dr, &v), base);
    let tau = fl.torque(&q, &dq, &dr, &v);
    assert_eq!(tau[0], base[0] + (0.5 * 2.0 + 0.25));
    assert_eq!(tau[1], base[1]);
    assert_eq!(tau[2], base[2] + (0.125 * -4.0 - 2.0));
    let at_rest = fl.torque(&q, &dq, &Vector3::zeros(), &v);
    assert_eq!(at_rest[0], base[0] + 0.0);
}
