//! `hardware::actuator`.

use fofpid_hardware::actuator::*;
use nalgebra::Vector3;
use proptest::prelude::*;

const T: f64 = 1e-3;

#[test]
fn lag_step_response_is_first_order() {
    let tm = 0.002;
    let mut a = Actuator::<f64>::new(
        ActuatorConfig {
            lag_s: Some(tm),
            ..Default::default()
        },
        T,
    );
    let cmd = Vector3::new(10.0, -5.0, 1.0);
    for k in 1..=20 {
        let out = a.step(&cmd);
        let want = 1.0 - (-(k as f64) * T / tm).exp();
        assert!((out[0] / 10.0 - want).abs() < 1e-12, "k {k}: {out}");
        assert!((out[1] / -5.0 - want).abs() < 1e-12);
    }
    // One time constant (two periods): 63.2 % of the step.
    a.reset();
    a.step(&cmd);
    let two = a.step(&cmd);
    assert!((two[0] - 10.0 * (1.0 - (-1.0f64).exp())).abs() < 1e-12);
}

#[test]
fn limits_clamp_the_level_and_the_slope() {
    let mut a = Actuator::<f64>::new(
        ActuatorConfig {
            torque_limit: Some([50.0, 50.0, 5.0]),
            rate_limit: Some([10_000.0, 10_000.0, 10_000.0]),
            ..Default::default()
        },
        T,
    );
    // 10 000 N·m/s is 10 N·m per period.
    let out: Vec<f64> = (0..8)
        .map(|_| a.step(&Vector3::new(200.0, -200.0, 200.0))[0])
        .collect();
    assert_eq!(out, vec![10.0, 20.0, 30.0, 40.0, 50.0, 50.0, 50.0, 50.0]);
    assert_eq!(a.step(&Vector3::new(0.0, 0.0, 0.0))[0], 40.0);
}

#[test]
fn friction_opposes_motion() {
    let f = Friction {
        viscous: [0.5, 0.5, 0.5],
        coulomb: [0.2, 0.2, 0.2],
    };
    let dq = Vector3::new(2.0, -3.0, 0.0);
    let t = f.torque(&dq);
    assert_eq!(t, Vector3::new(1.2, -1.7, 0.0));
    // Against the motion: the friction power −τ_f·q̇ is never positive.
    for j in 0..3 {
        assert!(-t[j] * dq[j] <= 0.0);
    }
}

proptest! {
    #[test]
    fn an_ideal_actuator_changes_nothing(tau in prop::array::uniform3(-500.0f64..500.0)) {
        let mut a = Actuator::<f64>::new(ActuatorConfig::default(), T);
        let out = a.step(&Vector3::from(tau));
        prop_assert_eq!(out.map(f64::to_bits), Vector3::from(tau).map(f64::to_bits));
    }
}
