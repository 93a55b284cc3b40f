//! The offline commands, run as a user runs them: the real `fofpidctl` and `plant-sim` binaries.

use std::process::Command;

use e2e_tests::bin;
use serde_json::Value;

fn run_json(cmd: &mut Command) -> Value {
    let out = cmd.output().expect("spawn");
    assert!(
        out.status.success(),
        "{:?} failed: {}",
        cmd,
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("bad JSON ({e}): {}", String::from_utf8_lossy(&out.stdout)))
}

const CONTROLLERS: [&str; 8] = [
    "fofpd-i",
    "iofpd-i",
    "ob-fofpid",
    "ob-iofpid",
    "tb-fofpid",
    "tb-iofpid",
    "fofpd-fopid",
    "iofpd-iopid",
];
const SCENARIOS: [&str; 5] = [
    "tracking",
    "initial-condition",
    "disturbance",
    "mass-variation",
    "combined",
];

/// All 8 × 5 with the paper's gains: every run ends stable with a finite ITSE or is reported as
/// divergent with its stop time; SPEC §7 says which two sets diverge.
#[test]
fn simulate_all_forty_with_paper_gains() {
    for c in CONTROLLERS {
        for s in SCENARIOS {
            let v = run_json(bin("fofpidctl").args([
                "simulate",
                "--controller",
                c,
                "--scenario",
                s,
                "--gains",
                "paper",
                "--json",
            ]));
            let divergent = v["divergent"].as_bool().expect("divergent");
            let joints = v["joints"].as_array().expect("joints");
            assert_eq!(joints.len(), 3);
            for j in joints {
                for k in ["rise_s", "settling_s", "overshoot_rad", "overshoot_pct"] {
                    assert!(j.get(k).is_some(), "{c}/{s}: joint lacks {k}");
                }
            }
            if divergent {
                assert!(
                    v["itse"].is_null() && v["stop_s"].as_f64().is_some(),
                    "{c}/{s}: {v}"
                );
            } else {
                let itse = v["itse"].as_f64().expect("itse");
                assert!(itse.is_finite() && itse > 0.0, "{c}/{s}: {itse}");
                assert!(v["stop_s"].is_null());
            }
            let expect_divergent = c == "tb-fofpid" || c == "iofpd-iopid";
            assert_eq!(divergent, expect_divergent, "{c}/{s}: {v}");
        }
    }
}

/// Joints that start on the reference (|e0| < 0.01 rad) have null figures.
#[test]
fn null_metrics_where_spec_says_na() {
    let v = run_json(bin("fofpidctl").args([
        "simulate",
        "--controller",
        "fofpd-fopid",
        "--scenario",
        "disturbance",
        "--gains",
        "paper",
        "--json",
    ]));
    // disturbance starts at θr(0) = (0, −0.7071, −1) from q0 = (0, −0.7, −1): joints 1 and 3 are on it.
    assert!(
        v["joints"][0]["rise_s"].is_null() && v["joints"][2]["settling_s"].is_null(),
        "{v}"
    );
}

#[test]
fn csv_has_every_sample_and_column() {
    let dir_guard = tempfile::Builder::new()
        .prefix("fofpid-csv-")
        .tempdir()
        .unwrap();
    let dir = dir_guard.path().to_path_buf();
    let path = dir.join("run.csv");
    let v = run_json(
        bin("fofpidctl")
            .args(["simulate", "--controller", "ob-fofpid", "--json", "--csv"])
            .arg(&path),
    );
    assert!(!v["divergent"].as_bool().unwrap());
    let text = std::fs::read_to_string(&path).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header.len(), 15);
    assert_eq!(header[0], "t");
    assert_eq!(&header[13..], &["x", "y"]);
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), 10_001);
    let first: Vec<f64> = rows[0].split(',').map(|x| x.parse().unwrap()).collect();
    // q(0) of tracking and e = q − θr.
    assert_eq!(&first[4..7], &[0.1, -0.6, -0.9]);
    assert!((first[7] - (first[4] - first[1])).abs() < 1e-15);
    std::fs::remove_dir_all(&dir).ok();
}

/// `--duration` ends the scenario early: the CSV holds that many periods, the JSON says how
/// long, and a switch asked for at or after the end is refused by `simulate` and by `run` alike,
/// `run` before it looks for a system.
#[test]
fn duration_ends_the_run_and_a_switch_after_it_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.csv");
    let v = run_json(
        bin("fofpidctl")
            .args(["simulate", "--controller", "ob-fofpid", "--duration", "1.5"])
            .args(["--json", "--csv"])
            .arg(&path),
    );
    assert_eq!(v["duration_s"], 1.5, "{v}");
    let rows = std::fs::read_to_string(&path).unwrap().lines().count();
    assert_eq!(rows, 1 + 1501, "header + 1 501 samples");
    for cmd in ["simulate", "run"] {
        let out = bin("fofpidctl")
            .args([cmd, "--controller", "fofpd-i", "--duration", "1"])
            .args(["--switch-at", "1", "--switch-to", "ob-fofpid"])
            .args(if cmd == "run" {
                &["--namespace", "no-system-here"][..]
            } else {
                &[]
            })
            .output()
            .unwrap();
        let e = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{cmd}: {e}");
        assert!(
            e.contains("--switch-at 1 s: the run ends at 1 s") && !e.contains("not running"),
            "{cmd}: {e}"
        );
    }
}

#[test]
fn unknown_ids_list_the_valid_ones() {
    let out = bin("fofpidctl")
        .args(["simulate", "--controller", "pid"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("pid") && err.contains("fofpd-fopid") && err.contains("iofpd-iopid"),
        "{err}"
    );
    let out = bin("fofpidctl")
        .args(["simulate", "--controller", "fofpd-i", "--scenario", "walk"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("combined"), "{err}");
}

/// A file that cannot be read or written: the path and the OS's reason, said once (the binary
/// prints an error's whole chain, which once held the reason twice), and no temporary name.
#[test]
fn file_errors_name_the_path_and_the_reason_once() {
    let dir_guard = tempfile::Builder::new()
        .prefix("fofpid-files-")
        .tempdir()
        .unwrap();
    let missing = dir_guard.path().join("missing");
    let shard = missing.join("s.json");
    let cases: [(Vec<&std::ffi::OsStr>, &std::path::Path); 2] = [
        (
            vec!["sweep".as_ref(), "merge".as_ref(), shard.as_os_str()],
            &shard,
        ),
        (
            vec![
                "sweep".as_ref(),
                "--points".as_ref(),
                "2".as_ref(),
                "--out".as_ref(),
                shard.as_os_str(),
            ],
            &missing,
        ),
    ];
    for (args, named) in cases {
        let out = bin("fofpidctl").args(&args).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?}: {err}");
        assert!(
            err.contains(&named.display().to_string()),
            "{args:?}: {err}"
        );
        assert_eq!(err.matches("(os error 2)").count(), 1, "{args:?}: {err}");
        assert!(!err.contains(".fofpid-"), "{args:?}: {err}");
    }
}

#[test]
fn bad_gain_file_names_file_joint_and_field() {
    let dir_guard = tempfile::Builder::new()
        .prefix("fofpid-gains-")
        .tempdir()
        .unwrap();
    let dir = dir_guard.path().to_path_buf();
    let path = dir.join("bad.toml");
    std::fs::write(
        &path,
        "controller = \"fofpd-i\"\n[L1]\nKp=1\nKd=1\nKi=1\nKo=1\nmu=0.5\nlambda=1.5\n[L2]\n[L3]\n",
    )
    .unwrap();
    let out = bin("fofpidctl")
        .args(["simulate", "--controller", "fofpd-i", "--gains"])
        .arg(&path)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("bad.toml")
            && err.contains("[L1]")
            && err.contains("lambda")
            && err.contains("(0, 1)"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn inspection_commands() {
    let v = run_json(bin("fofpidctl").args(["fuzzy", "--a", "3", "--b", "-2", "--json"]));
    assert!((v["u"].as_f64().unwrap() - 0.935078267142907).abs() < 1e-12);

    let out = bin("fofpidctl")
        .args(["fuzzy-surface", "--grid", "5"])
        .output()
        .unwrap();
    let text = String::from_utf8(out.stdout).unwrap();
    assert_eq!(text.lines().next(), Some("a,b,u"));
    assert_eq!(text.lines().count(), 26);
    let last: Vec<f64> = text
        .lines()
        .last()
        .unwrap()
        .split(',')
        .map(|x| x.parse().unwrap())
        .collect();
    assert_eq!(&last[..2], &[10.0, 10.0]);
    assert!((last[2] - 8.932404907648596).abs() < 1e-12, "{last:?}");

    let v = run_json(bin("fofpidctl").args([
        "oustaloup",
        "--order",
        "0.5",
        "--freqs",
        "0.1,1,10",
        "--json",
    ]));
    assert_eq!(v["zeros"].as_array().unwrap().len(), 11);
    assert_eq!(v["poles"].as_array().unwrap().len(), 11);
    assert!((v["gain"].as_f64().unwrap() - 1000f64.sqrt()).abs() < 1e-9);
    let r = v["response"].as_array().unwrap();
    assert_eq!(r.len(), 3);
    assert!((r[1]["mag_db"].as_f64().unwrap()).abs() < 0.05);
    assert!((r[1]["phase_deg"].as_f64().unwrap() - 45.0).abs() < 6.0);
    assert!(r[2].get("phase_deg_discrete").is_some());

    let out = bin("fofpidctl")
        .args(["oustaloup", "--order", "1.2"])
        .output()
        .unwrap();
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("(0, 1)"));

    // At rest with zero torque, only gravity acts: the arm falls (ddq of joint 1 negative at θ = 0).
    let v = run_json(bin("plant-sim").args(["accel", "--theta", "0,0,0", "--json"]));
    let ddq: Vec<f64> = v["ddq"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert_eq!(ddq.len(), 3);
    assert!(ddq[0] < 0.0, "{ddq:?}");
    let out = bin("plant-sim")
        .args(["accel", "--theta", "0,0"])
        .output()
        .unwrap();
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("--theta"));
}

/// `--gains hardware` is the built-in set even where a directory of that name exists (the
/// repository's root has `hardware/`); `./hardware` would be the path.
#[test]
fn a_builtin_set_name_wins_over_a_directory_of_that_name() {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/..");
    assert!(std::path::Path::new(root).join("hardware").is_dir());
    let v = run_json(bin("fofpidctl").current_dir(root).args([
        "simulate",
        "--controller",
        "ob-fofpid",
        "--gains",
        "hardware",
        "--json",
    ]));
    assert_eq!(v["gains"], "builtin:hardware/ob-fofpid", "{v}");
    let out = bin("fofpidctl")
        .current_dir(root)
        .args([
            "simulate",
            "--controller",
            "ob-fofpid",
            "--gains",
            "./hardware",
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("./hardware"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// A set that compensates friction, simulated on a plant without friction, says what that
/// means on stderr (the JSON on stdout unchanged); on a plant with friction, or a set without
/// compensation, nothing is said.
#[test]
fn compensation_without_friction_is_pointed_out() {
    let plant = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../deploy/plants/realistic.toml"
    );
    for (gains, with_plant, said) in [
        ("hardware", false, true),
        ("hardware", true, false),
        ("tuned", false, false),
    ] {
        let mut cmd = bin("fofpidctl");
        cmd.args([
            "simulate",
            "--controller",
            "fofpd-i",
            "--gains",
            gains,
            "--json",
        ]);
        if with_plant {
            cmd.args(["--plant", plant]);
        }
        let out = cmd.output().unwrap();
        assert!(out.status.success());
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(
            err.contains("compensates joint friction"),
            said,
            "{gains} {with_plant}: {err}"
        );
        let v: Value = serde_json::from_slice(&out.stdout).unwrap();
        assert!(v["itse"].as_f64().is_some(), "{v}");
    }
}

/// `sim-to-real`: the table, its JSON and figure for a gain set on a plant file, each figure
/// beside the file's sensor floor; the shipped `hardware` fofpd-fopid within 3× of the floor on
/// seeds it was not tuned on; a bad seed range is refused naming the flag.
/// `sim-to-real` logs its progress where stderr is no terminal, and Ctrl-C stops it with an
/// error that says nothing was written, and nothing is.
#[test]
fn sim_to_real_reports_progress_and_stops_on_ctrl_c() {
    let _heavy = e2e_tests::exclusive();
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/..");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("s2r");
    let mut child = bin("fofpidctl")
        .current_dir(root)
        .args(["sim-to-real", "--plant", "deploy/plants/realistic.toml"])
        .args(["--seeds", "1-1000", "--out"])
        .arg(&out)
        .env_remove("RUST_LOG")
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let lines = e2e_tests::stderr_lines(&mut child);
    let limit = std::time::Duration::from_secs(60);
    // 16 controllers × (1 + 1000 seeds) runs; the first line comes after the first run.
    let first = lines.recv_timeout(limit).unwrap_or_else(|e| {
        let _ = child.kill();
        panic!("no progress line within {limit:?} ({e})")
    });
    assert!(first.contains("/16016 runs"), "{first}");
    e2e_tests::signal(&child, libc::SIGINT);
    // The rest, until the child closes its stderr (it has ended).
    let mut rest = Vec::new();
    loop {
        match lines.recv_timeout(limit) {
            Ok(l) => rest.push(l),
            Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => break,
            Err(e) => {
                let _ = child.kill();
                panic!("sim-to-real did not end within {limit:?} of Ctrl-C ({e})")
            }
        }
    }
    let status = child.wait().unwrap();
    assert!(!status.success());
    let err = rest.join("\n");
    assert!(
        err.contains("interrupted") && err.contains("nothing written"),
        "{err}"
    );
    assert_eq!(std::fs::read_dir(&out).map_or(0, |d| d.count()), 0, "{err}");
}

#[test]
fn sim_to_real_puts_each_set_beside_the_sensor_floor() {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/..");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("s2r");
    let o = bin("fofpidctl")
        .current_dir(root)
        .args([
            "sim-to-real",
            "--gains",
            "hardware",
            "--plant",
            "deploy/plants/realistic.toml",
            "--seeds",
            "101,102",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let md = std::fs::read_to_string(out.join("sim-to-real.md")).unwrap();
    assert!(md.contains("| sensor floor |") && md.contains("Does the fractional order help"));
    assert!(out.join("fig-sim-to-real.png").is_file());
    let v: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("sim-to-real.json")).unwrap())
            .unwrap();
    let rows = v["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 8, "{v}");
    for r in rows {
        let p = &r["plants"][0];
        assert_eq!(
            (p["seeds"].as_u64(), p["stable"].as_u64()),
            (Some(2), Some(2)),
            "{r}"
        );
        let floor = p["floor"].as_f64().unwrap();
        assert!(floor > 5e-5 && floor < 7e-5, "{r}");
        // Every shipped `hardware` set compensates the realistic file's friction, and says so.
        assert_eq!(r["compensates_friction"], Value::Bool(true), "{r}");
        let line = format!(
            "| {} | hardware, compensates friction |",
            r["controller"].as_str().unwrap()
        );
        assert!(md.contains(&line), "no `{line}` in:\n{md}");
        if r["controller"] == "fofpd-fopid" {
            let ratio = p["measured"].as_f64().unwrap() / floor;
            assert!(ratio < 3.0, "hardware fofpd-fopid at {ratio:.2}× the floor");
        }
    }
    let o = bin("fofpidctl")
        .current_dir(root)
        .args([
            "sim-to-real",
            "--plant",
            "deploy/plants/realistic.toml",
            "--seeds",
            "9-3",
        ])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("--seeds"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// `scripts/plant-mca.sh` on the built fofpidctl: it finds the AVX2 plant kernel's model
/// evaluation (the LDLᵀ solve's three reciprocals, and no other division) and llvm-mca's
/// figures for Zen 1 are consistent (the predicted cycles never below the resource bound).
/// Skips, saying so, without llvm-objdump and llvm-mca (Debian's `llvm`).
#[test]
fn plant_mca_finds_the_model_evaluation() {
    let has = |tool: &str| {
        Command::new(tool)
            .arg("--version")
            .output()
            .is_ok_and(|o| o.status.success())
    };
    if !has("llvm-mca") || !has("llvm-objdump") {
        eprintln!("skipped: llvm-mca or llvm-objdump not installed (Debian: apt-get install llvm)");
        return;
    }
    let repo = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let out = Command::new(repo.join("scripts/plant-mca.sh"))
        .arg("avx2_x4")
        .env("BIN", e2e_tests::bin_path("fofpidctl"))
        .env("CPUS", "znver1")
        .output()
        .expect("scripts/plant-mca.sh");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let counts = text
        .lines()
        .find(|l| l.contains("instructions:"))
        .unwrap_or_else(|| panic!("no counts: {text}"));
    let number_before = |line: &str, word: &str| -> f64 {
        let words: Vec<&str> = line.split_whitespace().collect();
        let i = words
            .iter()
            .position(|w| w.trim_end_matches(',') == word)
            .unwrap_or_else(|| panic!("no `{word}` in {line}"));
        words[i - 1].parse().unwrap_or_else(|_| panic!("{line}"))
    };
    assert!(number_before(counts, "instructions:") >= 100.0, "{counts}");
    assert_eq!(number_before(counts, "divisions"), 3.0, "{counts}");
    let zen1 = text
        .lines()
        .find(|l| l.trim_start().starts_with("znver1"))
        .unwrap_or_else(|| panic!("no znver1 line: {text}"));
    let cycles = number_before(zen1, "cycles");
    let bound: f64 = zen1
        .split_whitespace()
        .last()
        .and_then(|w| w.parse().ok())
        .unwrap_or_else(|| panic!("{zen1}"));
    assert!(bound > 0.0 && cycles >= bound, "{zen1}");
}

/// `scripts/speedup-since.sh` on two small sweeps: the built fofpidctl against itself passes,
/// with a round, the medians and their ratio; a base whose CSV differs in one ITSE (a wrapper
/// that changes the real binary's output) fails, saying so and showing the line.
#[test]
fn speedup_since_times_both_and_refuses_different_results() {
    let repo = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let ctl = e2e_tests::bin_path("fofpidctl");
    let script = |base: &std::path::Path| {
        Command::new(repo.join("scripts/speedup-since.sh"))
            .env("BASE_BIN", base)
            .env("NEW_BIN", &ctl)
            .env("ROUNDS", "1")
            .env("POINTS", "4")
            .output()
            .expect("scripts/speedup-since.sh")
    };
    let out = script(&ctl);
    let text = String::from_utf8_lossy(&out.stdout);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{text}{err}");
    assert!(text.contains("sweep round 1: base "), "{text}");
    assert!(text.contains("the 4-point sweep on "), "{text}");
    let summary = text
        .lines()
        .find(|l| l.starts_with("sweep: base "))
        .unwrap_or_else(|| panic!("no summary: {text}"));
    assert!(
        summary.contains("(medians of 1): ") && summary.ends_with("x; the results the same"),
        "{summary}"
    );

    // A base that is the same binary but for one ITSE in its CSV.
    let dir = tempfile::tempdir().unwrap();
    let fake = dir.path().join("fofpidctl");
    std::fs::write(
        &fake,
        format!(
            "#!/usr/bin/env bash\nset -e\n{} \"$@\"\nwhile [[ $# -gt 0 ]]; do [[ $1 == --out ]] && out=$2; shift; done\n\
             sed -i '2s/,[0-9.e+-]*,false,/,1.5,false,/' \"$out.csv\"\n",
            ctl.display()
        ),
    )
    .unwrap();
    let mut perms = std::fs::metadata(&fake).unwrap().permissions();
    std::os::unix::fs::PermissionsExt::set_mode(&mut perms, 0o755);
    std::fs::set_permissions(&fake, perms).unwrap();
    let out = script(&fake);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("sweep: the results differ") && err.contains("1.5,false"),
        "{err}"
    );
}

/// `scripts/targets.sh`: an unknown step and an idle wait out of range are refused, naming
/// what is allowed; `--help` prints its usage; `--dry-run` lists every step's command,
/// `tests` bringing in the build it is timed after; its `plant` step, on two small sweeps of
/// the built fofpidctl against itself (`speedup-since.sh`'s settings pass through), reads
/// the ratio into the table with its verdict (about 1×: not met), and says that the tune was
/// left out.
#[test]
fn targets_tables_each_step_against_its_target() {
    let repo = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let script = || Command::new(repo.join("scripts/targets.sh"));
    let text = |o: &std::process::Output| {
        format!(
            "{}{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        )
    };

    let o = script()
        .arg("benchmarks")
        .output()
        .expect("scripts/targets.sh");
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        text(&o)
            .contains("unknown step 'benchmarks': the steps are build tests ci compare tune plant"),
        "{}",
        text(&o)
    );

    let o = script()
        .arg("--dry-run")
        .env("SETTLE_S", "700")
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        text(&o).contains("SETTLE_S must be an integer from 0 to 600 (got '700')"),
        "{}",
        text(&o)
    );

    let o = script().arg("--help").output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        text(&o).starts_with("Issue 17's speed targets on this machine")
            && text(&o).contains("\nSteps:\n"),
        "{}",
        text(&o)
    );

    let o = script().args(["--dry-run", "tests"]).output().unwrap();
    let dry = text(&o);
    assert!(o.status.success(), "{dry}");
    let steps: Vec<&str> = dry.lines().filter_map(|l| l.split(':').next()).collect();
    assert_eq!(steps, ["build", "tests"], "{dry}");
    let o = script().arg("--dry-run").output().unwrap();
    let all = text(&o);
    for cmd in [
        "cargo build --release",
        "cargo test --workspace --release",
        "CI=true .ci/run",
        "scripts/compare-reference.sh 64",
        "fofpidctl tune --controller fofpd-fopid",
        "TUNE=1 scripts/speedup-since.sh",
    ] {
        assert!(all.contains(cmd), "no `{cmd}` in {all}");
    }

    let ctl = e2e_tests::bin_path("fofpidctl");
    let o = script()
        .arg("plant")
        .env("BASE_BIN", &ctl)
        .env("NEW_BIN", &ctl)
        .env("ROUNDS", "1")
        .env("POINTS", "4")
        .env("PLANT_TUNE", "0")
        .env("SETTLE_S", "0")
        .output()
        .unwrap();
    let out = text(&o);
    assert!(o.status.success(), "{out}");
    assert!(out.starts_with("CPU: "), "{out}");
    assert!(out.contains("\n| target | measured | verdict |\n"), "{out}");
    let sweep = out
        .lines()
        .find(|l| l.starts_with("| `--plant` 4-point sweep ≥ 4× against "))
        .unwrap_or_else(|| panic!("no sweep row: {out}"));
    let ratio: f64 = sweep
        .split("| ")
        .nth(2)
        .and_then(|m| m.split('×').next())
        .and_then(|x| x.parse().ok())
        .unwrap_or_else(|| panic!("no ratio in {sweep}"));
    assert!(ratio > 0.0 && ratio < 4.0, "{sweep}");
    assert!(
        sweep.contains("the results the same) | not met |"),
        "{sweep}"
    );
    assert!(
        out.contains("| `--plant` default tune ≥ 4× against ")
            && out.contains("| left out (PLANT_TUNE=0) | not measured |"),
        "{out}"
    );
}
