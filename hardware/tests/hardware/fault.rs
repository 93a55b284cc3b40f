//! `hardware::fault`.

use fofpid_hardware::fault::*;
use nalgebra::Vector3;

fn fault(kind: FaultKind, at: f64, dur: f64, value: f64) -> Fault {
    Fault {
        kind,
        joint: 1,
        at_s: at,
        for_s: dur,
        value,
    }
}

#[test]
fn each_fault_acts_in_its_window_only() {
    let mut f = Faults::<f64>::new(&[
        fault(FaultKind::SensorFreeze, 0.002, 0.003, 0.0),
        fault(FaultKind::Spike, 0.010, 0.001, 0.5),
        fault(FaultKind::Nan, 0.020, 0.001, 0.0),
        fault(FaultKind::TorqueLoss, 0.030, f64::INFINITY, 0.0),
        fault(FaultKind::Dropout, 0.040, 0.002, 0.0),
    ]);
    let mut seen = Vec::new();
    for k in 0..50 {
        let t = k as f64 * 1e-3;
        let (mut q, mut dq) = (Vector3::repeat(k as f64), Vector3::repeat(-(k as f64)));
        f.measure(t, &mut q, &mut dq);
        let mut tau = Vector3::repeat(1.0);
        f.actuate(t, &mut tau);
        seen.push((q[1], dq[1], tau[1], f.dropout(t), q[0]));
    }
    // Frozen at k = 2's value for k = 2, 3, 4, then free again.
    assert_eq!(
        (seen[2].0, seen[4].0, seen[4].1, seen[5].0),
        (2.0, 2.0, -2.0, 5.0)
    );
    assert_eq!(seen[10].0, 10.5);
    assert_eq!(seen[11].0, 11.0);
    assert!(seen[20].0.is_nan() && !seen[21].0.is_nan());
    assert_eq!((seen[29].2, seen[30].2, seen[49].2), (1.0, 0.0, 0.0));
    assert!(!seen[39].3 && seen[40].3 && seen[41].3 && !seen[42].3);
    // Joint 1 only.
    assert!(seen.iter().enumerate().all(|(k, s)| s.4 == k as f64));
}

#[test]
fn codes_and_names_round_trip() {
    for k in FaultKind::ALL {
        assert_eq!(FaultKind::from_code(k.code()), Some(k));
        assert_eq!(FaultKind::parse(k.as_str()), Some(k));
    }
    assert_eq!(FaultKind::from_code(0), None);
}
