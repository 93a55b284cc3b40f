//! The hardware stand-in over IPC: plant-sim with a plant file (encoders, noise, differencing,
//! delay, motor lag, friction all on) and fofpidd in lockstep give the same bits as
//! `fofpidctl simulate --plant` offline.

use e2e_tests::{bin, ctl, start_sharing, start_with, SystemOptions};
use serde_json::Value;

fn plant_file(name: &str) -> String {
    format!(
        "{}/../deploy/plants/{name}.toml",
        env!("CARGO_MANIFEST_DIR")
    )
}

/// Whether `named` (a run's `plant`, a status's `plant_file`) is the file `path`.
fn names_file(named: &Value, path: &str) -> bool {
    let canon = |p: &str| std::fs::canonicalize(p).ok();
    named
        .as_str()
        .and_then(canon)
        .is_some_and(|n| canon(path) == Some(n))
}

/// The plant file plant-sim's status names, as `status --json` gives it.
fn status_plant_file(sys: &e2e_tests::TestSystem) -> Value {
    json_of(&ctl(sys, &["status", "--json"]))["plant"]["plant_file"].clone()
}

/// `fofpidctl simulate ARGS` (offline), its JSON.
fn simulate(args: &[&str]) -> Value {
    json_of(
        &bin("fofpidctl")
            .arg("simulate")
            .args(args)
            .output()
            .unwrap(),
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
    // Its status names its plant file before any run.
    let named = status_plant_file(&sys);
    assert!(names_file(&named, &plant), "status: {named}");
    // A gain set with derivative filters (a different cut-off per joint): the daemon runs
    // them as the offline loop does ...
    let dir = tempfile::tempdir().unwrap();
    let filtered = dir.path().join("filtered.toml");
    let g = control::GainSet::resolve("tuned", control::ControllerId::FofpdFopid).unwrap();
    // ... and a friction compensation (not on every joint, not both terms everywhere).
    let t = |viscous, coulomb| control::gains::FrictionTerms { viscous, coulomb };
    let g = control::GainSet::new(
        g.gains
            .with_filters([Some(150.0), Some(300.0), Some(600.0)])
            .with_friction([t(Some(0.05), Some(0.1)), t(None, Some(0.1)), t(None, None)]),
        "test",
    )
    .unwrap();
    std::fs::write(&filtered, g.to_toml()).unwrap();
    let filtered = filtered.to_str().unwrap();
    for (c, s, gains) in [
        ("fofpd-fopid", "tracking", "tuned"),
        ("fofpd-i", "combined", "tuned"),
        ("tb-iofpid", "mass-variation", "tuned"),
        ("fofpd-fopid", "tracking", filtered),
        ("fofpd-fopid", "tracking", "hardware"),
        ("ob-fofpid", "tracking", "hardware"),
    ] {
        let ipc = json_of(&ctl(
            &sys,
            &[
                "run",
                "--controller",
                c,
                "--scenario",
                s,
                "--gains",
                gains,
                "--sync",
                "lockstep",
                "--pace",
                "asap",
                "--json",
            ],
        ));
        assert!(
            names_file(&ipc["plant"], &plant),
            "{c}/{s}: {}",
            ipc["plant"]
        );
        let off = simulate(&[
            "--controller",
            c,
            "--scenario",
            s,
            "--gains",
            gains,
            "--plant",
            &plant,
            "--json",
        ]);
        if gains == filtered {
            // The filter changed the run.
            let plain = simulate(&[
                "--controller",
                c,
                "--scenario",
                s,
                "--plant",
                &plant,
                "--json",
            ]);
            assert_ne!(
                plain["itse"], off["itse"],
                "{c}/{s}: the filter did nothing"
            );
        }
        // Both error figures and the floor beside them.
        let f = &off["plant_figures"];
        assert_eq!(f["measured_itse"], off["itse"], "{off}");
        assert!(f["true_itse"].as_f64().unwrap() > 0.0, "{off}");
        assert!(f["sensor_floor"].as_f64().unwrap() > 0.0, "{off}");
        assert_eq!(ipc["valid"], true, "{c}/{s}: {ipc}");
        assert!(
            off["plant"].as_str().unwrap().contains("encoder 4096"),
            "{off}"
        );
        let (a, b) = (ipc["itse"].as_f64(), off["itse"].as_f64());
        assert_eq!(
            a.map(f64::to_bits),
            b.map(f64::to_bits),
            "{c}/{s} ({gains}): IPC {a:?} vs offline {b:?}"
        );
        assert_eq!(ipc["joints"], off["joints"], "{c}/{s}");
        assert_eq!(ipc["stop_s"], off["stop_s"], "{c}/{s}");
        // And the models did something: the ideal plant scores differently.
        let ideal = simulate(&["--controller", c, "--scenario", s, "--json"]);
        assert_ne!(ideal["itse"], off["itse"], "{c}/{s}");
    }
}

/// Recordings of lockstep runs on a plant file replay bit for bit: one made by `run --plant
/// FILE --mcap` holds the file and needs nothing more; one of a plant-sim started with its own
/// `--plant` needs `replay --plant FILE`, and without it is refused with that said (it
/// compared the run with the ideal arm and differed at sample 0). Gains with derivative
/// filters and friction compensation keep them in the recording (they were dropped).
#[test]
fn recordings_of_runs_on_a_plant_file_replay_bit_for_bit() {
    let plant = plant_file("realistic");
    let sys = start_with(
        "hil-replay",
        SystemOptions {
            plant_args: vec!["--plant".into(), plant.clone()],
            ..SystemOptions::default()
        },
    );
    let dir = tempfile::tempdir().unwrap();
    let (own, held) = (dir.path().join("own.mcap"), dir.path().join("held.mcap"));
    for (file, more) in [(&own, &[][..]), (&held, &["--plant", &plant][..])] {
        let mut args = vec!["run", "--controller", "fofpd-fopid", "--gains", "hardware"];
        args.extend_from_slice(&["--duration", "2", "--pace", "asap", "--json", "--mcap"]);
        args.push(file.to_str().unwrap());
        args.extend_from_slice(more);
        assert_eq!(json_of(&ctl(&sys, &args))["valid"], true);
    }
    let replay = |file: &std::path::Path, more: &[&str]| {
        bin("fofpidctl")
            .args(["replay", "--json"])
            .arg(file)
            .args(more)
            .output()
            .unwrap()
    };
    let refused = replay(&own, &[]);
    let e = String::from_utf8_lossy(&refused.stderr);
    assert!(
        !refused.status.success() && e.contains("--plant FILE"),
        "{e}"
    );
    for (file, more) in [(&own, &["--plant", &plant][..]), (&held, &[][..])] {
        let r = json_of(&replay(file, more));
        assert_eq!(r["identical"], true, "{}: {r}", file.display());
        assert_eq!(r["compared_samples"], 2001, "{r}");
        assert!(
            r["plant"]
                .as_str()
                .unwrap_or_default()
                .contains("encoder 4096"),
            "{r}"
        );
    }
}

/// `plant-sim --check-config --plant PLANT`: whether it took the file, and what it said.
fn plant_sim_checks(plant: &std::path::Path) -> (bool, String) {
    let out = bin("plant-sim")
        .args(["--check-config", "--plant"])
        .arg(plant)
        .output()
        .unwrap();
    let said = String::from_utf8_lossy(&out.stderr).into_owned();
    (out.status.success(), said)
}

#[test]
fn a_bad_plant_file_stops_plant_sim_with_the_key_named() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("bad.toml");
    std::fs::write(&p, "[sensor]\ndelay_samples = 1000\n").unwrap();
    let (ok, e) = plant_sim_checks(&p);
    assert!(
        !ok && e.contains("sensor.delay_samples") && e.contains("0 to 100"),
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

/// A plant file whose absolute path does not fit plant-sim's replies (which name it) is
/// refused at start, not named cut short.
#[test]
fn a_plant_path_too_long_to_name_stops_plant_sim() {
    let dir = tempfile::tempdir().unwrap();
    let mut deep = dir.path().to_path_buf();
    while deep.as_os_str().len() <= shm_schema::PLANT_PATH_LEN {
        deep.push("d".repeat(40));
    }
    std::fs::create_dir_all(&deep).unwrap();
    let p = deep.join("realistic.toml");
    std::fs::copy(plant_file("realistic"), &p).unwrap();
    let (ok, e) = plant_sim_checks(&p);
    assert!(
        !ok && e.contains("longer than the 256") && e.contains("realistic.toml"),
        "{e}"
    );
    // The same file by a path that fits is taken.
    let short = dir.path().join("realistic.toml");
    std::fs::copy(&p, &short).unwrap();
    let (ok, e) = plant_sim_checks(&short);
    assert!(ok, "{e}");
}

/// Offline = lockstep also with a scheduled sensor freeze, torque loss and payload on top
/// of the realistic sensors and drives; fofpidd sees neither (states stay fresh and finite),
/// the run completes and its verdict is `under-fault` (exit 5): the plant shaped its states.
#[test]
fn scheduled_faults_are_deterministic_and_invisible_to_the_daemon() {
    let dir = tempfile::tempdir().unwrap();
    let plant = dir.path().join("faulty.toml");
    let mut text = std::fs::read_to_string(plant_file("realistic")).unwrap();
    text += "\n[[fault]]\nkind = \"sensor-freeze\"\njoint = 2\nat_s = 3.0\nfor_s = 0.2\n\n[[fault]]\nkind = \"torque-loss\"\njoint = 3\nat_s = 6.0\nfor_s = 0.05\n\n[[fault]]\nkind = \"payload\"\nat_s = 8.0\nvalue = 0.05\n";
    std::fs::write(&plant, text).unwrap();
    let plant = plant.to_str().unwrap().to_string();
    let sys = start_with(
        "hilfault",
        SystemOptions {
            plant_args: vec!["--plant".into(), plant.clone()],
            ..SystemOptions::default()
        },
    );
    let out = ctl(
        &sys,
        &[
            "run",
            "--controller",
            "fofpd-i",
            "--sync",
            "lockstep",
            "--pace",
            "asap",
            "--json",
        ],
    );
    assert_eq!(
        out.status.code(),
        Some(5),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let ipc: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(ipc["outcome"], "under-fault", "{ipc}");
    let off = simulate(&["--controller", "fofpd-i", "--plant", &plant, "--json"]);
    assert!(
        off["plant"]
            .as_str()
            .unwrap()
            .contains("fault sensor-freeze on joint 2 at 3 s"),
        "{off}"
    );
    assert_eq!(ipc["measurement_complete"], true, "{ipc}");
    assert_eq!(
        ipc["itse"].as_f64().map(f64::to_bits),
        off["itse"].as_f64().map(f64::to_bits),
        "{ipc} vs {off}"
    );
    assert_eq!(ipc["joints"], off["joints"]);
    let st = json_of(&ctl(&sys, &["status", "--json"]));
    assert_eq!(st["state"], "idle", "{st}");
}

fn run_in_background(sys: &e2e_tests::TestSystem, args: &[&str]) -> std::process::Child {
    bin("fofpidctl")
        .args(args)
        .args(["--namespace", &sys.namespace, "--json"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap()
}

/// Each injected fault gets its daemon reaction within its deadline, and the system serves a
/// VALID run after it: a NaN or a 20 rad spike is a bad state in the very cycle that sees it;
/// a dropout is a state timeout within the state deadline (100 periods for test systems).
#[test]
fn injected_faults_get_their_daemon_reaction_and_then_a_valid_run() {
    let sys = start_sharing("inject");
    // (inject flags, run flags, the daemon's reaction, first and last state it may react at)
    type Case<'a> = (&'a [&'a str], &'a [&'a str], &'a str, u64, u64);
    let cases: [Case; 3] = [
        (
            &["--fault", "nan", "--joint", "2", "--at", "1.5"],
            &["--sync", "lockstep", "--pace", "realtime"],
            "a joint state was not finite",
            1500,
            1500,
        ),
        (
            &[
                "--fault", "spike", "--joint", "1", "--at", "1.0", "--for", "0.001",
            ],
            &["--sync", "lockstep", "--pace", "realtime"],
            "beyond ±10 rad",
            1000,
            1000,
        ),
        (
            &["--fault", "dropout", "--at", "1.0", "--for", "1.0"],
            &["--sync", "free"],
            "no fresh joint state",
            999,
            1000 + 130,
        ),
    ];
    for (fault, sync, reaction, from, to) in cases {
        let mut args = vec!["run", "--controller", "fofpd-i"];
        args.extend_from_slice(sync);
        let mut run = run_in_background(&sys, &args);
        e2e_tests::wait_running(&sys, &mut run);
        let mut inject = vec!["inject"];
        inject.extend_from_slice(fault);
        let out = ctl(&sys, &inject);
        assert!(
            out.status.success(),
            "{fault:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let out = run.wait_with_output().unwrap();
        // The client's view: every one is a `fault` (exit 4); a NaN or a 20 rad state also
        // stops the metrics there (divergent, with its stop time), but the plant shaped those
        // states, so it is not the controller's divergence.
        let v: Value = serde_json::from_slice(&out.stdout).unwrap_or(Value::Null);
        assert_eq!(v["outcome"], "fault", "{fault:?}: {v}");
        assert_eq!(out.status.code(), Some(4), "{fault:?}: {v}");
        if fault[1] != "dropout" {
            assert_eq!(v["divergent"], true, "{fault:?}: {v}");
            assert_eq!(
                v["stop_s"].as_f64(),
                Some(from as f64 / 1000.0),
                "{fault:?}: {v}"
            );
        }
        // `status` exits 4 while fofpidd is in fault.
        let out = ctl(&sys, &["status", "--json"]);
        assert_eq!(out.status.code(), Some(4), "{fault:?}");
        let st: Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(st["state"], "fault", "{fault:?}: {st}");
        let msg = st["message"].as_str().unwrap();
        assert!(msg.contains(reaction), "{fault:?}: {msg}");
        let at: u64 = msg
            .split("ended at state ")
            .nth(1)
            .and_then(|r| r.split(':').next())
            .and_then(|n| n.trim().parse().ok())
            .unwrap_or_else(|| panic!("{msg}"));
        assert!(
            (from..=to).contains(&at),
            "{fault:?}: reacted at state {at}, expected {from}..={to}: {msg}"
        );
        // Cleared by the next run's load: a VALID run.
        let ok = json_of(&ctl(
            &sys,
            &[
                "run",
                "--controller",
                "fofpd-i",
                "--sync",
                "lockstep",
                "--pace",
                "asap",
                "--json",
            ],
        ));
        assert_eq!(ok["valid"], true, "{fault:?}: {ok}");
    }
    // Nothing set up: refused, saying why.
    let out = ctl(&sys, &["inject", "--fault", "nan"]);
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && e.contains("no run set up or in progress"),
        "{e}"
    );
}

/// `report --plant` with the paper's arm and every model off: every ratio is exactly 1
/// (the file's plant is the ideal one, to the bit); with the realistic file, the ratios move.
#[test]
fn report_puts_the_plant_beside_the_ideal() {
    // Two offline reports on both cores: a heavy load beside this binary's real-time runs.
    let _heavy = e2e_tests::exclusive();
    let dir = tempfile::tempdir().unwrap();
    for (name, ideal) in [("paper", true), ("realistic", false)] {
        let out_dir = dir.path().join(name);
        let out = bin("fofpidctl")
            .args(["report", "--quiet", "--plant", &plant_file(name), "--out"])
            .arg(&out_dir)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let v: Value =
            serde_json::from_slice(&std::fs::read(out_dir.join("plant.json")).unwrap()).unwrap();
        let rows = v["rows"].as_array().unwrap();
        assert_eq!(rows.len(), 40);
        let same = rows
            .iter()
            .filter(|r| {
                r["ideal_itse"].as_f64().map(f64::to_bits)
                    == r["plant_itse"].as_f64().map(f64::to_bits)
            })
            .count();
        if ideal {
            assert_eq!(same, 40, "{v}");
        } else {
            assert_eq!(same, 0, "{v}");
        }
        assert!(std::fs::read_to_string(out_dir.join("plant.md"))
            .unwrap()
            .contains("| survives |"));
    }
}

/// A controller model that deliberately differs from the plant (`fofpidd --nominal`), on the
/// realistic plant: lockstep over IPC = `simulate --plant --nominal`, to the bit.
#[test]
fn a_mismatched_nominal_model_is_the_same_offline_and_over_ipc() {
    let dir = tempfile::tempdir().unwrap();
    let nominal = dir.path().join("heavy.toml");
    std::fs::write(&nominal, "[arm]\nmasses = [0.12, 0.12, 0.12]\n").unwrap();
    let nominal = nominal.to_str().unwrap().to_string();
    let plant = plant_file("realistic");
    let sys = start_with(
        "nominal",
        SystemOptions {
            plant_args: vec!["--plant".into(), plant.clone()],
            daemon_args: vec!["--nominal".into(), nominal.clone()],
            ..SystemOptions::default()
        },
    );
    let ipc = json_of(&ctl(
        &sys,
        &[
            "run",
            "--controller",
            "ob-fofpid",
            "--scenario",
            "combined",
            "--sync",
            "lockstep",
            "--pace",
            "asap",
            "--json",
        ],
    ));
    let off = simulate(&[
        "--controller",
        "ob-fofpid",
        "--scenario",
        "combined",
        "--plant",
        &plant,
        "--nominal",
        &nominal,
        "--json",
    ]);
    assert_eq!(off["nominal"]["masses"][0], 0.12, "{off}");
    assert_eq!(
        ipc["itse"].as_f64().map(f64::to_bits),
        off["itse"].as_f64().map(f64::to_bits),
        "{ipc} vs {off}"
    );
    let matched = simulate(&[
        "--controller",
        "ob-fofpid",
        "--scenario",
        "combined",
        "--plant",
        &plant,
        "--json",
    ]);
    assert_ne!(matched["itse"], off["itse"]);
    // A nominal file with sensors in it is refused (the controller has none of its own), and
    // one without an arm says what it lacks.
    let bad = dir.path().join("bad.toml");
    std::fs::write(
        &bad,
        "[arm]\nmasses = [0.1, 0.1, 0.1]\n[sensor]\ndelay_samples = 1\n",
    )
    .unwrap();
    let out = bin("fofpidd")
        .arg("--check-config")
        .arg("--nominal")
        .arg(&bad)
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && e.contains("only [arm] in a nominal file"),
        "{e}"
    );
    let out = bin("fofpidd")
        .args(["--check-config", "--nominal", &plant])
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && e.contains("an [arm] section"),
        "{e}"
    );
}

/// `tune --plant`: the score it records for its gains is the ITSE `simulate --plant` gives
/// them, to the bit (the tuner ran the stand-in's loop).
#[test]
fn tuning_on_a_plant_file_scores_what_simulate_gives() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("g.toml");
    let plant = plant_file("realistic");
    let t = bin("fofpidctl")
        .args([
            "tune",
            "--controller",
            "fofpd-i",
            "--players",
            "10",
            "--fixtures",
            "3",
            "--plant",
            &plant,
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(t.status.success(), "{}", String::from_utf8_lossy(&t.stderr));
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(text.contains("plant = \"encoder 4096"), "{text}");
    let score: f64 = text
        .lines()
        .find_map(|l| l.strip_prefix("score = "))
        .and_then(|v| v.trim().parse().ok())
        .unwrap_or_else(|| panic!("{text}"));
    let sim = json_of(
        &bin("fofpidctl")
            .args([
                "simulate",
                "--controller",
                "fofpd-i",
                "--plant",
                &plant,
                "--json",
                "--gains",
            ])
            .arg(&out)
            .output()
            .unwrap(),
    );
    assert_eq!(
        sim["itse"].as_f64().map(f64::to_bits),
        Some(score.to_bits()),
        "{sim} vs {score:e}"
    );
}

/// `sweep --plant`: on the paper's arm with every model off it is the ideal sweep to the bit,
/// on the realistic file every point moves, and the plant is part of the sweep's definition.
#[test]
fn a_sweep_on_a_plant_file_runs_the_stand_ins_loop() {
    let dir = tempfile::tempdir().unwrap();
    let sweep = |name: &str, plant: Option<String>| -> Value {
        let prefix = dir.path().join(name);
        let mut cmd = bin("fofpidctl");
        cmd.args([
            "sweep",
            "--controllers",
            "fofpd-i,ob-fofpid",
            "--param",
            "payload",
            "--from",
            "-20",
            "--to",
            "40",
            "--points",
            "4",
            "--quiet",
            "--no-plot",
            "--out",
        ])
        .arg(&prefix);
        if let Some(p) = &plant {
            cmd.args(["--plant", p]);
        }
        let out = cmd.output().unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        serde_json::from_slice(&std::fs::read(dir.path().join(format!("{name}.json"))).unwrap())
            .unwrap()
    };
    let ideal = sweep("ideal", None);
    let paper = sweep("paper", Some(plant_file("paper")));
    let real = sweep("real", Some(plant_file("realistic")));
    assert!(
        real["spec"]["plant"]
            .as_str()
            .unwrap()
            .contains("encoder 4096"),
        "{real}"
    );
    assert!(ideal["spec"].get("plant").is_none());
    let itse = |v: &Value| -> Vec<Option<u64>> {
        v["rows"]
            .as_array()
            .unwrap()
            .iter()
            .map(|r| r["itse"].as_f64().map(f64::to_bits))
            .collect()
    };
    assert_eq!(itse(&ideal), itse(&paper));
    assert!(itse(&ideal).iter().zip(itse(&real)).all(|(a, b)| *a != b));
    // On a plant file each row has both error figures and its sensor floor, the CSV too
    // (the measured ITSE's ratio to the floor beside them); the ideal sweep's rows do not.
    for r in real["rows"].as_array().unwrap() {
        let floor = r["sensor_floor"].as_f64().expect("a floor on a plant file");
        assert!((5e-5..7e-5).contains(&floor), "{r}");
        assert!(r["true_itse"].as_f64().is_some_and(|t| t > 0.0), "{r}");
    }
    assert!(ideal["rows"][0].get("sensor_floor").is_none());
    let csv = std::fs::read_to_string(dir.path().join("real.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(
        header[header.len() - 3..],
        ["sensor_floor", "itse_over_floor", "true_itse"],
        "{csv}"
    );
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    for line in lines {
        let f: Vec<&str> = line.split(',').collect();
        if f[col("itse")].is_empty() {
            continue; // diverged: no ITSE, no ratio
        }
        let v = |name: &str| f[col(name)].parse::<f64>().unwrap();
        let ratio = v("itse") / v("sensor_floor");
        assert!((v("itse_over_floor") / ratio - 1.0).abs() < 1e-6, "{line}");
    }
    let ideal_csv = std::fs::read_to_string(dir.path().join("ideal.csv")).unwrap();
    assert!(!ideal_csv.lines().next().unwrap().contains("sensor_floor"));
}

/// `run --plant FILE`: plant-sim reads the file for that run only; the next run without it is
/// the plant's own (here the ideal one) again; a bad file refuses the setup, naming the key.
#[test]
fn run_with_a_plant_file_for_one_run() {
    let sys = start_with("runplant", SystemOptions::default());
    let plant = plant_file("realistic");
    let args = [
        "run",
        "--controller",
        "tb-fofpid",
        "--sync",
        "lockstep",
        "--pace",
        "asap",
        "--json",
    ];
    let mut with: Vec<&str> = args.to_vec();
    with.extend(["--plant", &plant]);
    let ipc = json_of(&ctl(&sys, &with));
    // The run and plant-sim's status after it name the file; the next plain run, the ideal arm.
    assert!(names_file(&ipc["plant"], &plant), "{}", ipc["plant"]);
    let named = status_plant_file(&sys);
    assert!(names_file(&named, &plant), "status: {named}");
    let off = simulate(&["--controller", "tb-fofpid", "--plant", &plant, "--json"]);
    assert_eq!(
        ipc["itse"].as_f64().map(f64::to_bits),
        off["itse"].as_f64().map(f64::to_bits),
        "{ipc} vs {off}"
    );
    let plain = json_of(&ctl(&sys, &args));
    assert_eq!(plain["plant"], Value::Null, "the ideal arm: {plain}");
    assert_eq!(status_plant_file(&sys), Value::Null);
    let ideal = simulate(&["--controller", "tb-fofpid", "--json"]);
    assert_eq!(
        plain["itse"].as_f64().map(f64::to_bits),
        ideal["itse"].as_f64().map(f64::to_bits)
    );
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "[actuator]\nlag_ms = 0\n").unwrap();
    let mut b: Vec<&str> = args.to_vec();
    let bad_s = bad.to_str().unwrap();
    b.extend(["--plant", bad_s]);
    let out = ctl(&sys, &b);
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && e.contains("actuator.lag_ms"),
        "{e}"
    );
}

/// The faults fofpidd cannot see, injected into one real-time run: the daemon never leaves
/// `running` for `fault`, the run completes with the verdict `under-fault` (exit 5) naming the
/// span the plant flagged, and the tracking is worse than without them. The first 5 s of the
/// scenario: the last fault begins at 4 s.
#[test]
fn injected_faults_the_daemon_cannot_see_give_an_under_fault_verdict() {
    let sys = start_sharing("inject2");
    let mut run = run_in_background(
        &sys,
        &[
            "run",
            "--controller",
            "fofpd-i",
            "--sync",
            "lockstep",
            "--pace",
            "realtime",
            "--duration",
            "5",
        ],
    );
    e2e_tests::wait_running(&sys, &mut run);
    for f in [
        &[
            "--fault",
            "sensor-freeze",
            "--joint",
            "1",
            "--at",
            "2.0",
            "--for",
            "0.2",
        ][..],
        &[
            "--fault",
            "torque-loss",
            "--joint",
            "3",
            "--at",
            "3.0",
            "--for",
            "0.05",
        ][..],
        &["--fault", "payload", "--at", "4.0", "--value", "0.05"][..],
    ] {
        let mut a = vec!["inject"];
        a.extend_from_slice(f);
        let out = ctl(&sys, &a);
        assert!(
            out.status.success(),
            "{f:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let out = run.wait_with_output().unwrap();
    assert_eq!(
        out.status.code(),
        Some(5),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["outcome"], "under-fault", "{v}");
    assert_eq!(v["valid"], false, "{v}");
    assert_eq!(v["measurement_complete"], true, "{v}");
    // The daemon saw nothing, but the result names the span the plant flagged.
    let from = v["plant_fault"]["from_s"].as_f64().unwrap_or(f64::NAN);
    assert!((from - 2.0).abs() < 0.002, "{}", v["plant_fault"]);
    assert!(
        v["plant_fault"]["states"].as_u64().unwrap_or(0) >= 200,
        "{}",
        v["plant_fault"]
    );
    assert_eq!(v["samples"], 5001, "{v}");
    // The same 5 s without the faults, on the same system (lockstep as fast as it goes).
    let clean = json_of(&ctl(
        &sys,
        &[
            "run",
            "--controller",
            "fofpd-i",
            "--pace",
            "asap",
            "--duration",
            "5",
            "--json",
        ],
    ));
    assert_eq!(clean["valid"], true, "{clean}");
    assert!(
        v["itse"].as_f64().unwrap() > clean["itse"].as_f64().unwrap(),
        "{v} vs {clean}"
    );
    let st = json_of(&ctl(&sys, &["status", "--json"]));
    assert_eq!(st["state"], "idle", "{st}");
}
