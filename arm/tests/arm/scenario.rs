//! `arm::scenario`.

use arm::scenario::*;

#[test]
fn ids_round_trip_and_unknown_lists_valid() {
    for id in ScenarioId::ALL {
        assert_eq!(id.as_str().parse::<ScenarioId>().unwrap(), id);
    }
    let err = "track".parse::<ScenarioId>().unwrap_err().to_string();
    assert!(
        err.contains("track") && err.contains("mass-variation"),
        "{err}"
    );
}

#[test]
fn table_values() {
    let c = Scenario::of(ScenarioId::Combined);
    assert_eq!(c.q0, [0.2, -0.5, -0.8]);
    assert_eq!(c.plant.m[2], 0.11);
    assert!((c.disturbance.at(0.01) - 1.0f64.sin()).abs() < 1e-15);
    assert_eq!(
        Scenario::of(ScenarioId::Tracking).disturbance,
        Disturbance::None
    );
}
