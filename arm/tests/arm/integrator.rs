//! `arm::integrator`.

use arm::dynamics::{ArmParams, Dynamics};
use arm::integrator::*;
use arm::lanes::Real;
use arm::scenario::Disturbance;
use nalgebra::Vector3;

/// With gravity and torque off the arm is conservative: RK4 at h = 0.1 ms keeps the
/// kinetic energy of a fast tumbling motion constant to high accuracy.
#[test]
fn energy_conserved_without_gravity_and_torque() {
    let params = ArmParams {
        g: 0.0,
        ..ArmParams::NOMINAL
    };
    let mut plant = Plant::new(params, Disturbance::None);
    plant.reset(Vector3::new(0.1, -0.6, -0.9), Vector3::new(1.5, -2.0, 3.0));
    let dy = Dynamics::new(params);
    let e0 = dy.energy(&plant.state().q, &plant.state().dq);
    let mut worst = 0.0f64;
    for _ in 0..5000 {
        let s = plant.step(&Vector3::zeros());
        worst = worst.max(((dy.energy(&s.q, &s.dq) - e0) / e0).abs());
    }
    assert!(worst < 1e-9, "relative energy drift {worst}");
    // And the motion was not trivial.
    assert!((plant.state().q - Vector3::new(0.1, -0.6, -0.9)).norm() > 1.0);
}

/// With gravity on and no torque, total energy (kinetic + potential) is conserved too.
#[test]
fn energy_conserved_with_gravity_free_fall() {
    let params = ArmParams::NOMINAL;
    let mut plant = Plant::new(params, Disturbance::None);
    plant.reset(Vector3::new(0.1, -0.6, -0.9), Vector3::zeros());
    let dy = Dynamics::new(params);
    let e0 = dy.energy(&plant.state().q, &plant.state().dq);
    let scale = params.g * 0.3 * 1.4;
    for _ in 0..3000 {
        let s = plant.step(&Vector3::zeros());
        let e = dy.energy(&s.q, &s.dq);
        assert!(((e - e0) / scale).abs() < 1e-8, "energy {e} vs {e0}");
    }
}

#[test]
fn brakes_hold_the_joints() {
    let mut p = Plant::new(ArmParams::NOMINAL, Disturbance::None);
    p.reset(Vector3::new(0.1, -0.6, -0.9), Vector3::new(1.0, 0.0, 0.0));
    let held = p.hold();
    assert_eq!(held.q, Vector3::new(0.1, -0.6, -0.9));
    assert_eq!(held.dq, Vector3::zeros());
    assert_eq!(p.tick(), 1);
    // Released, gravity acts again.
    assert_ne!(p.step(&Vector3::zeros()).q, held.q);
}

#[test]
fn torque_is_clamped_before_disturbance() {
    let params = ArmParams {
        g: 0.0,
        ..ArmParams::NOMINAL
    };
    let q0 = Vector3::new(0.0, 0.5, 0.5);
    let mut a = Plant::new(params, Disturbance::None);
    let mut b = Plant::new(params, Disturbance::None);
    a.reset(q0, Vector3::zeros());
    b.reset(q0, Vector3::zeros());
    let sa = a.step(&Vector3::new(1e4, -1e4, 300.0));
    let sb = b.step(&Vector3::new(200.0, -200.0, 200.0));
    assert_eq!(sa, sb);
}

/// Four arms in lanes, each with its own mass and disturbance, are bit for bit the four
/// arms run one by one.
#[test]
fn lanes_are_the_scalar_plants() {
    use arm::lanes::F64x4;
    let arm = |i: usize| {
        (
            ArmParams::with_m3(0.1 + 0.01 * i as f64),
            if i.is_multiple_of(2) {
                Disturbance::None
            } else {
                Disturbance::Sine {
                    amplitude: 1.0,
                    omega: 100.0,
                }
            },
        )
    };
    let mut batch = Plant::<F64x4>::lanes(arm);
    let q0 = |i: usize| Vector3::new(0.1 * i as f64, -0.6, -0.9);
    batch.reset(
        Vector3::from_fn(|r, _| F64x4::from_lanes(|i| q0(i)[r])),
        Vector3::zeros(),
    );
    let mut singles: Vec<Plant> = (0..4)
        .map(|i| {
            let (p, d) = arm(i);
            let mut s = Plant::new(p, d);
            s.reset(q0(i), Vector3::zeros());
            s
        })
        .collect();
    for k in 0..500 {
        let tau = |i: usize| Vector3::new((k as f64 * 0.01 + i as f64).sin() * 50.0, 3.0, -1.0);
        let b = batch.step(&Vector3::from_fn(|r, _| F64x4::from_lanes(|i| tau(i)[r])));
        for (i, s) in singles.iter_mut().enumerate() {
            let one = s.step(&tau(i));
            for r in 0..3 {
                assert_eq!(one.q[r].to_bits(), b.q[r].0[i].to_bits(), "k {k} lane {i}");
                assert_eq!(one.dq[r].to_bits(), b.dq[r].0[i].to_bits());
            }
        }
    }
}
