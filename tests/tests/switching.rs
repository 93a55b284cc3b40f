//! Switching controllers and gains during a run, over iceoryx2 with the three processes:
//! bumpless at the switch, the same run offline to the bit, gain changes applied within two
//! periods, bad values refused with the run untouched.

use std::path::PathBuf;
use std::process::Stdio;
use std::time::{Duration, Instant};

use e2e_tests::{bin, ctl, start};
use serde_json::Value;

fn json_of(out: &std::process::Output) -> Value {
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "bad JSON ({e}): {}\nstderr: {}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        )
    })
}

fn tmp(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("switch-{}-{name}.csv", std::process::id()))
}

/// Per period, the torques of a trajectory CSV (the final row, measured only, left out).
fn torques(csv: &std::path::Path) -> Vec<[f64; 3]> {
    let text = std::fs::read_to_string(csv).unwrap();
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| head.iter().position(|h| *h == n).unwrap();
    let cols = [col("tau1"), col("tau2"), col("tau3")];
    let mut rows: Vec<[f64; 3]> = lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            cols.map(|c| f[c].parse().unwrap())
        })
        .collect();
    rows.pop();
    rows
}

/// The largest per-period torque change over periods `from..to`, any joint.
fn largest_step(tau: &[[f64; 3]], from: usize, to: usize) -> f64 {
    (from.max(1)..to.min(tau.len()))
        .flat_map(|k| (0..3).map(move |j| (tau[k][j] - tau[k - 1][j]).abs()))
        .fold(0.0, f64::max)
}

const SWITCH: [&str; 4] = ["--switch-at", "5", "--switch-to", "ob-fofpid"];

/// Lockstep `tracking`, fofpd-fopid → ob-fofpid at t = 5 s: bumpless (the largest torque step
/// at the switch no larger than 2× the largest step of the same run without a switch after
/// its start-up), no telemetry gap, the switch period flagged, and the run equal to the same
/// switch offline to the bit; a plain switch's step is reported, and far larger.
#[test]
fn bumpless_switch_during_a_lockstep_run_equals_offline() {
    let sys = start("switch");
    let run = |extra: &[&str], csv: &PathBuf| {
        let mut args = vec![
            "run",
            "--controller",
            "fofpd-fopid",
            "--scenario",
            "tracking",
            "--sync",
            "lockstep",
            "--pace",
            "asap",
            "--json",
            "--csv",
            csv.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        let out = ctl(&sys, &args);
        assert!(
            out.status.success(),
            "{extra:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        json_of(&out)
    };
    let (none_csv, bumpless_csv, plain_csv, offline_csv) =
        (tmp("none"), tmp("bumpless"), tmp("plain"), tmp("offline"));
    let none = run(&[], &none_csv);
    let bumpless = run(&SWITCH, &bumpless_csv);
    let mut plain_args = SWITCH.to_vec();
    plain_args.extend(["--transfer", "plain"]);
    let plain = run(&plain_args, &plain_csv);

    for (name, r) in [("none", &none), ("bumpless", &bumpless), ("plain", &plain)] {
        assert_eq!(r["valid"], Value::Bool(true), "{name}: {r}");
        assert_eq!(r["timing"]["missing_samples"], 0, "{name}: {r}");
        assert_eq!(r["timing"]["overruns"], 0, "{name}: {r}");
    }
    // The switch took place at the state of t = 5 s, and the telemetry marks that sample.
    let sw = &bumpless["switch"];
    assert_eq!(sw["count"], 1, "{sw}");
    assert_eq!(
        (
            sw["from"].as_str(),
            sw["to"].as_str(),
            sw["transfer"].as_str()
        ),
        (Some("fofpd-fopid"), Some("ob-fofpid"), Some("bumpless"))
    );
    assert_eq!(sw["seq"], 5000, "{sw}");
    assert_eq!(sw["unmatched_joints"], serde_json::json!([]), "{sw}");
    assert_eq!(
        bumpless["switched_at"],
        serde_json::json!([{"seq": 5000, "t": 5.0}])
    );
    assert_eq!(none["switched_at"], serde_json::json!([]));

    // Bumpless: the switch's step against the run's own largest after start-up.
    let (t_none, t_bump, t_plain) = (
        torques(&none_csv),
        torques(&bumpless_csv),
        torques(&plain_csv),
    );
    let reference = largest_step(&t_none, 1000, t_none.len());
    let at_switch = largest_step(&t_bump, 5000, 5011);
    let plain_step = largest_step(&t_plain, 5000, 5011);
    eprintln!(
        "largest torque step: no switch (t ≥ 1 s) {reference:.3e} N·m; at the switch: bumpless {at_switch:.3e} ({:.2}×), plain {plain_step:.3e} ({:.0}×)",
        at_switch / reference,
        plain_step / reference
    );
    assert!(at_switch <= 2.0 * reference, "{at_switch} vs {reference}");
    assert!(plain_step > 10.0 * reference, "{plain_step} vs {reference}");
    // Before the switch the runs are one run.
    assert_eq!(t_none[..5000], t_bump[..5000]);

    // The same switch offline: the same run, to the bit.
    let mut args = vec![
        "simulate",
        "--controller",
        "fofpd-fopid",
        "--scenario",
        "tracking",
        "--json",
        "--csv",
        offline_csv.to_str().unwrap(),
    ];
    args.extend_from_slice(&SWITCH);
    let out = bin("fofpidctl").args(&args).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let off = json_of(&out);
    assert_eq!(
        off["itse"].as_f64().unwrap().to_bits(),
        bumpless["itse"].as_f64().unwrap().to_bits(),
        "offline {} vs IPC {}",
        off["itse"],
        bumpless["itse"]
    );
    assert_eq!(
        std::fs::read(&offline_csv).unwrap(),
        std::fs::read(&bumpless_csv).unwrap(),
        "the trajectories differ"
    );
    for p in [none_csv, bumpless_csv, plain_csv, offline_csv] {
        std::fs::remove_file(p).ok();
    }
}

/// During a free real-time run: a gain change is applied within two periods of the command
/// (the reply says how many, the run's telemetry marks the sample); a value out of range is
/// refused with the field and the range, and the run goes on untouched to a VALID end.
#[test]
fn gain_change_during_a_free_run_and_a_refused_one() {
    let sys = start("set");
    let runner = bin("fofpidctl")
        .args([
            "run",
            "--controller",
            "fofpd-i",
            "--scenario",
            "tracking",
            "--sync",
            "free",
            "--duration",
            "3",
            "--json",
            "--namespace",
            &sys.namespace,
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Wait for the run to be in progress.
    let until = Instant::now() + Duration::from_secs(10);
    loop {
        let st = json_of(&ctl(&sys, &["status", "--json"]));
        if st["state"] == "running" {
            break;
        }
        assert!(Instant::now() < until, "the run did not start: {st}");
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(500));
    // Out of range: refused by name and range, nothing staged.
    let bad = ctl(&sys, &["set", "--joint", "2", "mu=1.5"]);
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(!bad.status.success());
    assert!(
        err.contains("[L2]") && err.contains("`mu`") && err.contains("allowed"),
        "{err}"
    );
    let unknown = ctl(&sys, &["set", "--joint", "1", "Kp9=1"]);
    let err = String::from_utf8_lossy(&unknown.stderr);
    assert!(err.contains("Kp9") && err.contains("Kp, Kd"), "{err}");
    // A good one, applied at the next state.
    let good = ctl(&sys, &["set", "--joint", "all", "Kp=5", "--json"]);
    assert!(
        good.status.success(),
        "{}",
        String::from_utf8_lossy(&good.stderr)
    );
    let rec = json_of(&good);
    assert_eq!(rec["gains_only"], Value::Bool(true), "{rec}");
    assert_eq!(rec["to"], "fofpd-i");
    let latency = rec["latency_periods"].as_f64().unwrap();
    eprintln!("gain change applied {latency:.2} periods after the command: {rec}");
    assert!(latency <= 2.0, "{rec}");

    let out = runner.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let run = json_of(&out);
    assert_eq!(run["valid"], Value::Bool(true), "{run}");
    assert_eq!(run["timing"]["missing_samples"], 0, "{run}");
    let marks = run["switched_at"].as_array().unwrap();
    assert_eq!(marks.len(), 1, "{run}");
    assert_eq!(marks[0]["seq"], rec["seq"], "{run}");
}

/// Without a run in progress a switch is refused, saying what to do instead.
#[test]
fn switch_without_a_run_is_refused() {
    let sys = start("switch-idle");
    let out = ctl(&sys, &["switch", "--controller", "ob-fofpid"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no run in progress"), "{err}");
}
