//! `control::gains`.

use control::gains::*;
use control::structures::ControllerId;
use control::ControlError;

#[test]
fn paper_sets_load_for_all_eight() {
    for id in ControllerId::ALL {
        let g = GainSet::resolve("paper", id).unwrap();
        assert_eq!(g.controller(), id);
        assert_eq!(g.flat().len(), 3 * id.param_names().len());
    }
    let g = GainSet::resolve("paper", ControllerId::FofpdFopid).unwrap();
    assert_eq!(g.gains.value(0, "Kp1"), Some(15.7339));
    assert_eq!(g.gains.value(2, "mu2"), Some(0.9375));
    let Gains::FofpdFopid(j) = g.gains else {
        panic!("{:?}", g.gains)
    };
    assert_eq!((j[0].kp1, j[2].mu2), (15.7339, 0.9375));
    assert_eq!(
        GainSet::resolve("paper", ControllerId::IofpdI)
            .unwrap()
            .gains
            .value(2, "Ki"),
        Some(-48.9998)
    );
}

#[test]
fn round_trips_through_toml_and_flat() {
    for id in ControllerId::ALL {
        let g = GainSet::resolve("paper", id).unwrap();
        let back = GainSet::parse(&g.to_toml(), "x", Some(id)).unwrap();
        assert_eq!(back.gains, g.gains);
        assert_eq!(back.source, g.source);
        assert_eq!(GainSet::from_flat(id, &g.flat()).unwrap().gains, g.gains);
    }
    assert!(matches!(
        GainSet::from_flat(ControllerId::FofpdI, &[1.0; 5]),
        Err(ControlError::ParamCount { expected: 18, .. })
    ));
}

/// A filter cut-off in a file is read, written back and range-checked by joint and name;
/// without one the set is the paper's structure exactly.
#[test]
fn derivative_filters_in_files() {
    let g = GainSet::resolve("tuned", ControllerId::ObFofpid).unwrap();
    assert_eq!(g.gains.filters(), [None; 3]);
    assert!(!g.to_toml().contains(FILTER_CUTOFF));
    let f = GainSet::new(g.gains.with_filters([Some(120.0); 3]), "x").unwrap();
    let text = f.to_toml();
    assert_eq!(text.matches("derivative_cutoff_rad_s = 120.0").count(), 3);
    let back = GainSet::parse(&text, "x", None).unwrap();
    assert_eq!(back.gains, f.gains);
    let bad = text.replacen(
        "derivative_cutoff_rad_s = 120.0",
        "derivative_cutoff_rad_s = 0.5",
        1,
    );
    let e = GainSet::parse(&bad, "f.toml", None)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("f.toml") && e.contains("[L1]") && e.contains(FILTER_CUTOFF),
        "{e}"
    );
}

/// Friction compensation terms in a file are read, written back, carried by the wire form
/// (0 for an absent term) and range-checked by joint and name; without them the set is
/// the paper's structure exactly.
#[test]
fn friction_compensation_in_files() {
    let g = GainSet::resolve("tuned", ControllerId::FofpdI).unwrap();
    assert!(!g.gains.compensates_friction());
    assert!(!g.to_toml().contains("friction"));
    let t = |viscous, coulomb| FrictionTerms { viscous, coulomb };
    let terms = [t(Some(0.05), Some(0.1)), t(None, Some(0.25)), t(None, None)];
    let f = GainSet::new(g.gains.with_friction(terms), "x").unwrap();
    assert!(f.gains.compensates_friction());
    let text = f.to_toml();
    assert_eq!(text.matches("friction_viscous_nm_s = 0.05").count(), 1);
    assert_eq!(text.matches("friction_coulomb_nm = ").count(), 2);
    let back = GainSet::parse(&text, "x", None).unwrap();
    assert_eq!(back.gains, f.gains);
    assert_eq!(back.gains.friction(), terms);
    assert_eq!(
        g.gains.with_friction_wire(f.gains.friction_wire()),
        f.gains,
        "the wire form round-trips"
    );
    for (from, to, field) in [
        (
            "friction_coulomb_nm = 0.25",
            "friction_coulomb_nm = -0.25",
            "[L2]",
        ),
        (
            "friction_viscous_nm_s = 0.05",
            "friction_viscous_nm_s = 0.0",
            "[L1]",
        ),
        (
            "friction_viscous_nm_s = 0.05",
            "friction_viscous_nm_s = 101.0",
            "[L1]",
        ),
    ] {
        let bad = text.replacen(from, to, 1);
        let e = GainSet::parse(&bad, "f.toml", None)
            .unwrap_err()
            .to_string();
        let name = from.split(' ').next().unwrap();
        assert!(
            e.contains("f.toml")
                && e.contains(field)
                && e.contains(name)
                && e.contains("omit the field"),
            "{e}"
        );
    }
    let nan = g
        .gains
        .with_friction_wire([[f64::NAN, 0.0], [0.0; 2], [0.0; 2]]);
    assert!(nan.validate().is_err());
}

fn paper_text(id: ControllerId) -> String {
    GainSet::resolve("paper", id).unwrap().to_toml()
}

#[test]
fn missing_extra_and_out_of_range_name_file_joint_field() {
    let base = paper_text(ControllerId::ObFofpid);
    let missing = base.replace("Kd = -10.0103\n", "");
    let e = GainSet::parse(&missing, "g.toml", None)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("g.toml") && e.contains("[L2]") && e.contains("`Kd`"),
        "{e}"
    );

    let extra = base.replacen("[L3]\n", "[L3]\nKp2 = 1.0\n", 1);
    let e = GainSet::parse(&extra, "g.toml", None)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("[L3]") && e.contains("`Kp2`") && e.contains("Kp, Kd, Ki, Ko, mu, lambda"),
        "{e}"
    );

    let bad_order = base.replace("mu = 0.367\n", "mu = 1.0\n");
    let e = GainSet::parse(&bad_order, "g.toml", None).unwrap_err();
    assert!(
        matches!(&e, ControlError::OutOfRange { joint, field, .. } if *joint == "L2" && *field == "mu"),
        "{e}"
    );

    let nan = base.replace("Ko = 63.997\n", "Ko = nan\n");
    let e = GainSet::parse(&nan, "g.toml", None)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("[L3]") && e.contains("`Ko`") && e.contains("out of range"),
        "{e}"
    );

    let text = base.replace("Kp = ", "Kp = \"x\" # ");
    let e = GainSet::parse(&text, "g.toml", None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("[L1]") && e.contains("string"), "{e}");

    let e = GainSet::parse(&base, "g.toml", Some(ControllerId::FofpdI))
        .unwrap_err()
        .to_string();
    assert!(e.contains("ob-fofpid") && e.contains("fofpd-i"), "{e}");

    let e = GainSet::parse(&format!("gain = 1\n{base}"), "g.toml", None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("`gain`"), "{e}");

    let io_with_order =
        paper_text(ControllerId::ObIofpid).replacen("[L1]\n", "[L1]\nmu = 0.5\n", 1);
    let e = GainSet::parse(&io_with_order, "g.toml", None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("`mu`") && e.contains("Kp, Kd, Ki, Ko"), "{e}");

    let no_joint = base.split("\n[L3]").next().unwrap().to_string();
    let e = GainSet::parse(&no_joint, "g.toml", None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("missing table [L3]"), "{e}");
}

/// A misspelt controller is named as such, with the valid ones (not "missing key"),
/// even before the joints are looked at.
#[test]
fn unknown_controller_in_a_file_is_named() {
    let e = GainSet::parse("controller = \"fofpd-foo\"\n", "g.toml", None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("unknown controller `fofpd-foo`"), "{e}");
    let base = paper_text(ControllerId::ObFofpid).replace("\"ob-fofpid\"", "\"fofpd-foo\"");
    let e = GainSet::parse(&base, "g.toml", None)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("g.toml") && e.contains("`fofpd-foo`") && e.contains("fofpd-fopid"),
        "{e}"
    );
}

#[test]
fn every_maker_is_range_checked() {
    let mut x = GainSet::resolve("paper", ControllerId::FofpdI)
        .unwrap()
        .flat();
    x[5] = 1.0; // L1 lambda
    let e = GainSet::from_flat(ControllerId::FofpdI, &x).unwrap_err();
    assert!(
        matches!(
            e,
            ControlError::OutOfRange {
                joint: "L1",
                field: "lambda",
                ..
            }
        ),
        "{e}"
    );
    x[5] = 0.5;
    x[6] = f64::INFINITY; // L2 Kp
    assert!(GainSet::from_flat(ControllerId::FofpdI, &x).is_err());
}

#[test]
fn unknown_builtin_lists_sets() {
    let e = GainSet::resolve("best", ControllerId::FofpdI)
        .unwrap_err()
        .to_string();
    assert!(e.contains("best") && e.contains("paper"), "{e}");
    assert_eq!(builtin_controllers("robust").len(), 4);
}
