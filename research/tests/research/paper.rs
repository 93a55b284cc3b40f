//! `research::paper`.

use arm::ScenarioId;
use control::ControllerId;
use research::paper::*;

#[test]
fn every_cell_present() {
    for c in ControllerId::ALL {
        for s in ScenarioId::ALL {
            assert!(itse(c, s) > 0.0);
        }
        let r = tracking_row(c);
        assert!(r.rise_s.iter().all(|x| *x > 0.0));
    }
    assert_eq!(
        itse(ControllerId::FofpdFopid, ScenarioId::Tracking),
        2.742e-6
    );
    assert_eq!(
        itse(ControllerId::ObFofpid, ScenarioId::InitialCondition),
        1.6253e-4
    );
}
