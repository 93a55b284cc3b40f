//! The tests of `ops::scene`.

use arm::ArmParams;
use nalgebra::Vector3 as V3;
use ops::scene::*;
use shm_schema::Telemetry;

fn tel(run_id: u64, k: u64) -> Telemetry {
    let t = k as f64 * 1e-3;
    Telemetry {
        run_id,
        seq: k,
        t,
        q: arm::reference::theta(t).into(),
        theta_r: arm::reference::theta(t).into(),
        ..Default::default()
    }
}

#[test]
fn decimates_per_run_and_the_tool_frame_lands_on_the_end_effector() {
    let mut s = Scene::new(ArmParams::NOMINAL, 30.0);
    let due: Vec<u64> = (0..200).filter(|&k| s.due(&tel(1, k))).collect();
    assert_eq!(due, [0, 34, 67, 100, 134, 167]);
    assert!(s.due(&tel(2, 150)), "a new run starts a new update");
    // Composing the four transforms of the actual arm gives eq. (5)-(6)'s point.
    let t = tel(1, 1234);
    let tf = s.transforms(&t, 0);
    assert_eq!(tf.transforms.len(), 8);
    let (mut x, mut y, mut a) = (0.0, 0.0, 0.0f64);
    for f in &tf.transforms[..4] {
        let tr = f.translation.unwrap();
        let r = f.rotation.unwrap();
        x += tr.x * a.cos();
        y += tr.x * a.sin();
        a += 2.0 * r.z.atan2(r.w);
    }
    let (ex, ey) = arm::kinematics::end_effector(&ArmParams::NOMINAL, &V3::from(t.q));
    assert!(
        (x - ex).abs() < 1e-12 && (y - ey).abs() < 1e-12,
        "{x} {y} vs {ex} {ey}"
    );
    let u = s.update(0);
    assert_eq!(u.entities.len(), 8);
    assert_eq!(u.entities[6].lines[0].points.len(), 1001);
}
