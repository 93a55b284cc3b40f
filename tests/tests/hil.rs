//! The hardware stand-in over IPC: plant-sim with a plant file (encoders, noise, differencing,
//! delay, motor lag, friction all on) and fofpidd in lockstep give the same bits as
//! `fofpidctl simulate --plant` offline.

use e2e_tests::{bin, ctl, start_with, SystemOptions};
use serde_json::Value;

fn plant_file(name: &str) -> String {
    format!(
        "{}/../deploy/plants/{name}.toml",
        env!("CARGO_MANIFEST_DIR")
    )
}

fn json_of(out: &std::process::Output) -> Value {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn realistic_plant_offline_equals_lockstep_bit_for_bit() {
    let plant = plant_file("realistic");
    let sys = start_with(
        "hil",
        SystemOptions {
            plant_args: vec!["--plant".into(), plant.clone()],
            ..SystemOptions::default()
        },
    );
    for (c, s) in [
        ("fofpd-fopid", "tracking"),
        ("fofpd-i", "combined"),
        ("tb-iofpid", "mass-variation"),
    ] {
        let ipc = json_of(&ctl(
            &sys,
            &[
                "run",
                "--controller",
                c,
                "--scenario",
                s,
                "--sync",
                "lockstep",
                "--pace",
                "asap",
                "--json",
            ],
        ));
        let off = json_of(
            &bin("fofpidctl")
                .args([
                    "simulate",
                    "--controller",
                    c,
                    "--scenario",
                    s,
                    "--plant",
                    &plant,
                    "--json",
                ])
                .output()
                .unwrap(),
        );
        assert_eq!(ipc["valid"], true, "{c}/{s}: {ipc}");
        assert!(
            off["plant"].as_str().unwrap().contains("encoder 4096"),
            "{off}"
        );
        let (a, b) = (ipc["itse"].as_f64(), off["itse"].as_f64());
        assert_eq!(
            a.map(f64::to_bits),
            b.map(f64::to_bits),
            "{c}/{s}: IPC {a:?} vs offline {b:?}"
        );
        assert_eq!(ipc["joints"], off["joints"], "{c}/{s}");
        assert_eq!(ipc["stop_s"], off["stop_s"], "{c}/{s}");
        // And the models did something: the ideal plant scores differently.
        let ideal = json_of(
            &bin("fofpidctl")
                .args(["simulate", "--controller", c, "--scenario", s, "--json"])
                .output()
                .unwrap(),
        );
        assert_ne!(ideal["itse"], off["itse"], "{c}/{s}");
    }
}

#[test]
fn a_bad_plant_file_stops_plant_sim_with_the_key_named() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("bad.toml");
    std::fs::write(&p, "[sensor]\ndelay_samples = 1000\n").unwrap();
    let out = bin("plant-sim")
        .args(["--check-config", "--plant"])
        .arg(&p)
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && e.contains("sensor.delay_samples") && e.contains("0 to 100"),
        "{e}"
    );
    let out = bin("fofpidctl")
        .args(["simulate", "--controller", "fofpd-i", "--plant"])
        .arg(&p)
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && e.contains("sensor.delay_samples"),
        "{e}"
    );
}
