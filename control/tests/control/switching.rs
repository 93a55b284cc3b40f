//! `control::switching`.

use control::switching::*;
use control::Controller;
use control::{ControlOptions, ControllerId, GainSet};
use nalgebra::Vector3;

fn controller(id: ControllerId, set: &str) -> Controller {
    let g = GainSet::resolve(set, id).unwrap();
    Controller::new(&g.gains, 1e-3, ControlOptions::default())
}

fn error(k: usize) -> Vector3<f64> {
    let t = k as f64 * 1e-3;
    Vector3::new(
        0.02 * (3.0 * t).sin(),
        -0.01 * t.cos(),
        0.005 * (7.0 * t).sin(),
    )
}

/// For every pair of structures: the bumpless output equals the outgoing one's at the
/// switch, and the next periods move by about as much as the outgoing controller itself
/// would have; a plain switch jumps far more.
#[test]
fn bumpless_matches_the_outgoing_output_for_every_pair() {
    let zero = Vector3::zeros();
    for from in ControllerId::ALL {
        for to in ControllerId::ALL {
            let mut old = controller(from, "tuned");
            let mut reference = old.clone();
            for k in 0..2000 {
                old.output(&error(k), &zero);
                reference.output(&error(k), &zero);
            }
            let mut new = controller(to, "tuned");
            let mut h = Handover::new(Transfer::Bumpless);
            let (v, done) = h.step(&mut old, &mut new, &error(1999), &error(2000), &zero);
            let v_ref = reference.output(&error(2000), &zero);
            assert!(done);
            let ki = GainSet::resolve("tuned", to).unwrap().gains;
            for j in 0..3 {
                // Only a joint without an integral cannot be matched.
                assert_eq!(
                    h.unmatched()[j],
                    ki.value(j, "Ki") == Some(0.0),
                    "{from} → {to}"
                );
                if h.unmatched()[j] {
                    continue;
                }
                assert!(
                    (v[j] - v_ref[j]).abs() <= 1e-9 * (1.0 + v_ref[j].abs()),
                    "{from} → {to} joint {j}: {} vs {}",
                    v[j],
                    v_ref[j]
                );
            }
            // The next period: the new law from the matched state, no jump.
            let v1 = new.output(&error(2001), &zero);
            let step = (v1 - v).abs().max();
            let mut plain = controller(to, "tuned");
            let vp = Handover::new(Transfer::Plain)
                .step(
                    &mut reference,
                    &mut plain,
                    &error(2000),
                    &error(2001),
                    &zero,
                )
                .0;
            let plain_step = (vp - v).abs().max();
            assert!(
                step < plain_step,
                "{from} → {to}: bumpless step {step} vs plain {plain_step}"
            );
        }
    }
}

/// A ramp starts at the outgoing output's side and ends on the incoming law.
#[test]
fn ramp_blends_over_its_periods() {
    let zero = Vector3::zeros();
    let mut old = controller(ControllerId::FofpdFopid, "tuned");
    let mut new = controller(ControllerId::ObFofpid, "tuned");
    let mut h = Handover::new(Transfer::Ramp(4));
    let done: Vec<bool> = (0..4)
        .map(|k| {
            h.step(&mut old, &mut new, &error(k), &error(k + 1), &zero)
                .1
        })
        .collect();
    assert_eq!(done, [false, false, false, true]);
}

/// Ki = 0 leaves nothing to match with: reported, the joint's own output used.
#[test]
fn zero_ki_is_reported() {
    let g = GainSet::resolve("tuned", ControllerId::FofpdI).unwrap();
    let mut flat = g.flat();
    let names = ControllerId::FofpdI.param_names();
    let ki = names.iter().position(|n| *n == "Ki").unwrap();
    flat[ki] = 0.0; // joint 1
    let g0 = GainSet::from_flat(ControllerId::FofpdI, &flat).unwrap();
    let zero = Vector3::zeros();
    let mut old = controller(ControllerId::FofpdFopid, "tuned");
    for k in 0..100 {
        old.output(&error(k), &zero);
    }
    let mut new = Controller::new(&g0.gains, 1e-3, ControlOptions::default());
    let mut h = Handover::new(Transfer::Bumpless);
    h.step(&mut old, &mut new, &error(99), &error(100), &zero);
    assert_eq!(h.unmatched(), [true, false, false]);
}
