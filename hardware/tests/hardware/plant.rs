//! `hardware::plant`.

use fofpid_hardware::plant::*;
use fofpid_hardware::Velocity;

#[test]
fn an_empty_file_is_the_ideal_plant() {
    let d = PlantDesc::parse("", "p.toml").unwrap();
    assert!(d.is_ideal());
    assert_eq!(d.describe(), "ideal (every model off)");
}

#[test]
fn the_documented_example_parses() {
    let doc = include_str!("../../src/plant.rs");
    let start = doc.find("//! ```toml").unwrap();
    let end = doc[start + 10..].find("//! ```").unwrap() + start + 10;
    let text: String = doc[start..end]
        .lines()
        .skip(1)
        .map(|l| l.trim_start_matches("//!").trim_start_matches(' '))
        .collect::<Vec<_>>()
        .join("\n");
    let d = PlantDesc::parse(&text, "doc").unwrap();
    assert_eq!(d.sensor.counts_per_rev, Some(4096));
    assert_eq!(d.sensor.delay, 1);
    assert_eq!(d.actuator.lag_s, Some(0.002));
    assert_eq!(d.sensor.velocity, Velocity::Differencing);
    assert!(d.describe().contains("motor lag 2 ms"), "{}", d.describe());
}

#[test]
fn bad_values_name_the_key_and_what_is_allowed() {
    let e = |t: &str| PlantDesc::parse(t, "p.toml").unwrap_err().to_string();
    let m = e("[sensor]\ndelay_samples = 500");
    assert!(
        m.contains("sensor.delay_samples") && m.contains("0 to 100"),
        "{m}"
    );
    let m = e("[actuator]\nlag_ms = -1");
    assert!(
        m.contains("actuator.lag_ms") && m.contains("0.01 to 1000"),
        "{m}"
    );
    let m = e("[arm]\nmasses = [0.1, 0.0, 0.1]");
    assert!(
        m.contains("arm.masses") && m.contains("each from 0.001"),
        "{m}"
    );
    let m = e("[sensor]\nvelocity = \"psychic\"");
    assert!(
        m.contains("sensor.velocity") && m.contains("differencing"),
        "{m}"
    );
    let m = e("[arm]\ninertias = [1, 2, 3]");
    assert!(m.contains("unknown field `inertias`"), "{m}");
    let m = e("[sensor]\ntachometer_noise_rad_s = 0.1");
    assert!(m.contains("only with velocity"), "{m}");
    let m = e("[[fault]]\nkind = \"gremlin\"\nat_s = 1");
    assert!(m.contains("fault.kind") && m.contains("torque-loss"), "{m}");
    let m = e("[[fault]]\nkind = \"nan\"\njoint = 4\nat_s = 1");
    assert!(m.contains("fault.joint") && m.contains("1, 2 or 3"), "{m}");
}

#[test]
fn the_files_arm_takes_the_scenarios_mass_change() {
    let d = PlantDesc::parse("[arm]\nmasses = [0.2, 0.2, 0.2]", "p").unwrap();
    let s = d.apply(&arm::ScenarioId::MassVariation.scenario());
    assert!((s.plant.m[2] - 0.22).abs() < 1e-12 && s.plant.m[0] == 0.2);
    let s = PlantDesc::ideal().apply(&arm::ScenarioId::MassVariation.scenario());
    assert_eq!(s, arm::ScenarioId::MassVariation.scenario());
    // The paper's own arm from a file: every scenario exactly as without the file.
    let paper = PlantDesc::parse("[arm]\nmasses = [0.1, 0.1, 0.1]", "p").unwrap();
    for id in arm::ScenarioId::ALL {
        assert_eq!(paper.apply(&id.scenario()), id.scenario(), "{id}");
    }
}
