//! `control::structures`.

use control::fuzzy::FuzzyPd;
use control::gains::{Gains, PdiIo};
use control::operators::FractionalMethod;
use control::structures::*;

#[test]
fn ids_parse_and_twins_pair_up() {
    for id in ControllerId::ALL {
        assert_eq!(id.as_str().parse::<ControllerId>().unwrap(), id);
        assert_eq!(id.twin().twin(), id);
        assert_ne!(id.is_fractional(), id.twin().is_fractional());
        assert_eq!(id.structure(), id.twin().structure());
    }
    let err = "pid".parse::<ControllerId>().unwrap_err().to_string();
    assert!(
        err.contains("fofpd-fopid") && err.contains("iofpd-i"),
        "{err}"
    );
    assert_eq!(
        ControllerId::IofpdIopid.param_names(),
        &["Kp1", "Kp2", "Kd1", "Kd2", "Ki"]
    );
    assert_eq!(ControllerId::FofpdFopid.param_names().len(), 8);
    assert_eq!(
        ControllerId::ObIofpid.param_names(),
        &["Kp", "Kd", "Ki", "Ko"]
    );
}

/// Every structure is odd in `e`: negating the error sequence negates the output exactly.
#[test]
fn structures_are_odd() {
    let f = FuzzyPd::new();
    for id in ControllerId::ALL {
        let names = id.param_names();
        let gains = Gains::from_lookup(id, |_, n| {
            let k = names.iter().position(|m| *m == n).unwrap_or(0);
            Ok::<_, ()>(if ControllerId::is_order(n) {
                0.3 + 0.1 * k as f64
            } else {
                1.5 - k as f64
            })
        })
        .unwrap();
        let mut a = JointController::new(&gains, 1, 1e-3, FractionalMethod::Oustaloup);
        let mut b = a.clone();
        for k in 0..500 {
            let e = (k as f64 * 0.01).sin() * 0.3 + 0.05;
            assert_eq!(a.step(&f, e), -b.step(&f, -e), "{id} at k={k}");
        }
    }
}

/// The IO one-block with Ki = 0 and Ko = 1 is the bare fuzzy PD with a backward difference.
#[test]
fn io_one_block_reduces_to_fuzzy_pd() {
    let f = FuzzyPd::new();
    let j = PdiIo {
        kp: 2.0,
        kd: 0.01,
        ki: 0.0,
        ko: 1.0,
        filter: None,
        friction_viscous: None,
        friction_coulomb: None,
    };
    let mut c = JointController::new(
        &Gains::ObIofpid([j; 3]),
        0,
        1e-3,
        FractionalMethod::Oustaloup,
    );
    let u0 = c.step(&f, 0.5);
    assert_eq!(u0, f.eval(1.0, 0.01 * 500.0));
    let u1 = c.step(&f, 0.4);
    assert!((u1 - f.eval(0.8, 0.01 * (-100.0))).abs() < 1e-12);
}

/// The derivative filter is `ω/(s + ω)` by Tustin: unit gain at DC, a step's response
/// rising monotonically to it, and nothing at all when absent.
#[test]
fn derivative_filter_is_a_unit_low_pass() {
    use control::operators::LowPass;
    let mut f = LowPass::<f64>::lanes(100.0, 1e-3);
    let ys: Vec<f64> = (0..2000).map(|_| f.step(1.0)).collect();
    assert!(ys.windows(2).all(|w| w[1] >= w[0]), "monotone");
    assert!((ys[1999] - 1.0).abs() < 1e-12, "DC gain {}", ys[1999]);
    // About one time constant (10 ms): 1 − e^−1.
    assert!((ys[9] - 0.632).abs() < 0.03, "{}", ys[9]);
    let g = control::GainSet::resolve("tuned", ControllerId::FofpdFopid)
        .unwrap()
        .gains;
    let run = |g: &Gains| {
        let mut c = JointController::new(g, 0, 1e-3, FractionalMethod::Oustaloup);
        let f = FuzzyPd::new();
        (0..50)
            .map(|k| c.step(&f, (k as f64 * 0.1).sin() * 1e-3))
            .collect::<Vec<_>>()
    };
    let plain = run(&g);
    assert_eq!(plain, run(&g.with_filters([None; 3])));
    assert_ne!(plain, run(&g.with_filters([Some(200.0); 3])));
}
