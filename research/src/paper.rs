//! The paper's published results (Tables IV–VIII), compiled in for comparison.

use arm::ScenarioId;
use control::ControllerId;

const TEXT: &str = include_str!("../data/paper-results.toml");

/// The paper's Table IV row for one controller on `tracking`.
#[derive(Clone, Debug, PartialEq)]
pub struct TrackingRow {
    pub itse: f64,
    pub settling_s: [f64; 3],
    pub rise_s: [f64; 3],
    pub overshoot_rad: [f64; 3],
}

fn table() -> toml::Table {
    TEXT.parse()
        .expect("compiled-in paper-results.toml is valid")
}

/// The paper's ITSE for `controller` on `scenario`.
pub fn itse(controller: ControllerId, scenario: ScenarioId) -> f64 {
    let t = table();
    let s = &t[scenario.as_str()];
    let v = match scenario {
        ScenarioId::Tracking => &s[controller.as_str()]["itse"],
        _ => &s[controller.as_str()],
    };
    v.as_float().expect("number")
}

/// Table IV's row for `controller`.
pub fn tracking_row(controller: ControllerId) -> TrackingRow {
    let t = table();
    let r = &t["tracking"][controller.as_str()];
    let three = |k: &str| -> [f64; 3] {
        let a = r[k].as_array().expect("array");
        std::array::from_fn(|i| a[i].as_float().expect("number"))
    };
    TrackingRow {
        itse: r["itse"].as_float().expect("number"),
        settling_s: three("settling_s"),
        rise_s: three("rise_s"),
        overshoot_rad: three("overshoot_rad"),
    }
}
