//! Switching controllers and gains during a run, over iceoryx2 with the three processes:
//! bumpless at the switch, the same run offline to the bit, gain changes applied within two
//! periods, bad values refused with the run untouched.

use std::path::Path;
use std::process::Stdio;
use std::time::{Duration, Instant};

use e2e_tests::{bin, ctl, start, start_sharing};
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

fn tmp(name: &str) -> e2e_tests::ScratchFile {
    e2e_tests::scratch_file("switch-", &format!("{name}.csv"))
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
    let run = |extra: &[&str], csv: &Path| {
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
    let sys = start_sharing("set");
    let runner = background_run(&sys, "3", &[]);
    wait_running(&sys);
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
    // The friction compensation: a negative coefficient refused by name, a good one applied.
    let bad = ctl(&sys, &["set", "--joint", "3", "friction_coulomb_nm=-0.1"]);
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(!bad.status.success());
    assert!(
        err.contains("[L3]") && err.contains("friction_coulomb_nm") && err.contains("omit"),
        "{err}"
    );
    let comp = ctl(
        &sys,
        &["set", "--joint", "all", "friction_coulomb_nm=0.1", "--json"],
    );
    assert!(
        comp.status.success(),
        "{}",
        String::from_utf8_lossy(&comp.stderr)
    );
    assert_eq!(json_of(&comp)["gains_only"], Value::Bool(true));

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
    assert_eq!(marks.len(), 2, "{run}");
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

/// A system whose fofpidd accepts `inject` and, with `fallback`, has `ob-iofpid` (tuned) as
/// its `[fallback]`, holding the arm; beside one other test (free real-time runs whose verdicts
/// are checked, not their timing).
fn system_with(
    tag: &str,
    fallback: bool,
) -> (e2e_tests::TestSystem, Option<e2e_tests::ScratchFile>) {
    let mut daemon_args = vec!["--allow-inject".to_string()];
    let config = fallback.then(|| {
        let p = e2e_tests::scratch_file("fallback-", &format!("{tag}.toml"));
        std::fs::write(
            &p,
            "[fallback]\ncontroller = \"ob-iofpid\"\ngains = \"tuned\"\nreference = \"hold\"\n",
        )
        .unwrap();
        daemon_args.extend(["--config".to_string(), p.display().to_string()]);
        p
    });
    let sys = e2e_tests::start_sharing_with(
        tag,
        e2e_tests::SystemOptions {
            daemon_args,
            ..Default::default()
        },
    );
    (sys, config)
}

/// `fofpidctl run` of fofpd-i on tracking in the background, free real time.
fn background_run(
    sys: &e2e_tests::TestSystem,
    seconds: &str,
    extra: &[&str],
) -> std::process::Child {
    bin("fofpidctl")
        .args([
            "run",
            "--controller",
            "fofpd-i",
            "--scenario",
            "tracking",
            "--sync",
            "free",
            "--duration",
            seconds,
            "--json",
            "--namespace",
            &sys.namespace,
        ])
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

fn wait_running(sys: &e2e_tests::TestSystem) {
    let until = Instant::now() + Duration::from_secs(10);
    loop {
        let st = json_of(&ctl(sys, &["status", "--json"]));
        if st["state"] == "running" && st["plant"]["state"] == "running" {
            return;
        }
        assert!(Instant::now() < until, "the run did not start: {st}");
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// A controller made to output NaN hands over to the fallback in that same period: no safe
/// torque, no gap, the joints held where they were; status says why; the verdict is
/// `fallback` (exit 6).
#[test]
fn fallback_takes_over_in_the_same_period_and_holds_the_arm() {
    let (sys, config) = system_with("fallback", true);
    let csv = tmp("fallback");
    let runner = background_run(&sys, "2", &["--csv", csv.to_str().unwrap()]);
    wait_running(&sys);
    std::thread::sleep(Duration::from_millis(500));
    let out = ctl(&sys, &["inject", "--fault", "controller-nan"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out = runner.wait_with_output().unwrap();
    assert_eq!(
        out.status.code(),
        Some(6),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let run = json_of(&out);
    assert_eq!(run["outcome"], "fallback", "{run}");
    assert_eq!(run["valid"], Value::Bool(false), "{run}");
    assert_eq!(run["timing"]["missing_samples"], 0, "{run}");
    assert!(
        run["daemon_fault"].is_null(),
        "no fault, the run went on: {run}"
    );
    let st = json_of(&ctl(&sys, &["status", "--json"]));
    let msg = st["message"].as_str().unwrap();
    assert!(
        msg.contains("fallback ob-iofpid took over at state")
            && msg.contains("the controller's output was not finite (joint 1: NaN)")
            && msg.contains("holding the arm"),
        "{msg}"
    );
    assert_eq!(st["fallback_active"], Value::Bool(true), "{st}");
    // The state it took over at, from the message; in free coupling the CSV has a row per
    // plant state, with the torque the daemon answered it with.
    let at: usize = msg
        .split("took over at state ")
        .nth(1)
        .and_then(|r| r.split(':').next())
        .and_then(|n| n.trim().parse().ok())
        .unwrap_or_else(|| panic!("{msg}"));
    let text = std::fs::read_to_string(&csv).unwrap();
    let rows: Vec<Vec<f64>> = text
        .lines()
        .skip(1)
        .map(|l| {
            l.split(',')
                .map(|x| x.parse().unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    // Columns: t, θr1..3 (1-3), θ1..3 (4-6), e1..3, τ1..3 (10-12).
    let tau = &rows[at][10..13];
    assert!(
        tau.iter().all(|x| x.is_finite()) && tau.iter().any(|x| *x != 0.0),
        "the take-over period's torque is the fallback's, not the safe zero: {tau:?}"
    );
    let held = &rows[at][4..7];
    let last = rows.len() - 2;
    let drift = (at..=last)
        .flat_map(|k| (0..3).map(move |j| (k, j)))
        .map(|(k, j)| (rows[k][4 + j] - held[j]).abs())
        .fold(0.0, f64::max);
    let settled = (0..3)
        .map(|j| (rows[last][4 + j] - rows[last - 200][4 + j]).abs())
        .fold(0.0, f64::max);
    eprintln!("held from state {at}: largest move {drift:.2e} rad; last 0.2 s {settled:.2e} rad");
    assert!(
        drift < 0.05,
        "the arm moved {drift} rad after the take-over"
    );
    assert!(
        settled < 1e-3,
        "the arm is not at rest: {settled} rad in the last 0.2 s"
    );
    std::fs::remove_file(csv).ok();
    if let Some(c) = config {
        std::fs::remove_file(c).ok();
    }
}

/// The README's table of verdicts under faults, row by row: each `inject` during a free
/// real-time run gets the verdict and exit code it lists, and fofpidd's status says what it
/// lists.
#[test]
fn every_inject_kind_gets_the_verdict_the_readme_lists() {
    let readme =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../README.md"))
            .unwrap();
    let table = readme
        .split("<!-- verdicts:begin -->")
        .nth(1)
        .and_then(|r| r.split("<!-- verdicts:end -->").next())
        .expect("the README's verdicts table");
    let rows: Vec<Vec<String>> = table
        .lines()
        .filter(|l| l.starts_with("| `--"))
        .map(|l| {
            l.trim_matches('|')
                .split(" | ")
                .map(|c| c.trim().to_string())
                .collect()
        })
        .collect();
    assert_eq!(rows.len(), 9, "{table}");
    let mut seen = Vec::new();
    // One system at a time: the rows without a fallback, then those with.
    for fallback in [false, true] {
        let (sys, config) =
            system_with(if fallback { "verdicts-fb" } else { "verdicts" }, fallback);
        for row in rows
            .iter()
            .filter(|r| r[0].contains("[fallback]") == fallback)
        {
            check_row(&sys, row, &mut seen);
        }
        drop(sys);
        if let Some(c) = config {
            std::fs::remove_file(c).ok();
        }
    }
    eprintln!("{}", seen.join("\n"));
}

fn check_row(sys: &e2e_tests::TestSystem, row: &[String], seen: &mut Vec<String>) {
    {
        let inject = &row[0];
        let args: Vec<&str> = inject
            .split('`')
            .nth(1)
            .unwrap()
            .split_whitespace()
            .collect();
        let says = row[1].trim_matches('`');
        let (verdict, exit): (&str, i32) = (&row[3], row[4].parse().unwrap());
        // The table's scheduled faults begin at 0.5 s: a second of run covers them. The
        // controller's NaN is injected by hand after half a second of running: its runs keep
        // 1.5 s after that for the command to arrive.
        let by_hand = args.contains(&"controller-nan");
        let runner = background_run(sys, if by_hand { "2" } else { "1" }, &[]);
        wait_running(sys);
        if by_hand {
            std::thread::sleep(Duration::from_millis(500));
        }
        let mut a = vec!["inject"];
        a.extend_from_slice(&args);
        let out = ctl(sys, &a);
        assert!(
            out.status.success(),
            "{inject}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let out = runner.wait_with_output().unwrap();
        let run: Value = serde_json::from_slice(&out.stdout).unwrap_or(Value::Null);
        let st = json_of(&ctl(sys, &["status", "--json"]));
        let msg = st["message"].as_str().unwrap_or("").to_string();
        seen.push(format!(
            "{inject}: {} exit {:?}; fofpidd: {msg}",
            run["outcome"],
            out.status.code()
        ));
        assert_eq!(
            run["outcome"],
            verdict,
            "{inject}: {run} {}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert_eq!(out.status.code(), Some(exit), "{inject}: {run}");
        assert!(
            msg.contains(says),
            "{inject}: fofpidd says {msg:?}, the README {says:?}"
        );
        // A fault the daemon did not see is still named in the result.
        if verdict == "under-fault" {
            assert!(!run["plant_fault"].is_null(), "{inject}: {run}");
        }
        // Cleared for the next row (a daemon in fault stays so until a stop or load).
        let _ = ctl(sys, &["stop"]);
    }
}

/// `run --mcap` of a run with a switch (a ramp) keeps the switch with the run; `replay`
/// re-runs it offline and every recorded sample matches, bit for bit.
#[test]
fn a_recorded_run_with_a_switch_replays_bit_for_bit() {
    let sys = start("switch-mcap");
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("switch.mcap");
    let out = ctl(
        &sys,
        &[
            "run",
            "--controller",
            "fofpd-fopid",
            "--sync",
            "lockstep",
            "--pace",
            "asap",
            "--duration",
            "3",
            "--switch-at",
            "1.5",
            "--switch-to",
            "tb-fofpid",
            "--transfer",
            "ramp",
            "--ramp-periods",
            "50",
            "--json",
            "--mcap",
            file.to_str().unwrap(),
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let run = json_of(&out);
    assert_eq!(run["switch"]["transfer"], "ramp", "{run}");
    let rep = bin("fofpidctl")
        .args(["replay", "--json"])
        .arg(&file)
        .output()
        .unwrap();
    assert!(
        rep.status.success(),
        "{}",
        String::from_utf8_lossy(&rep.stdout)
    );
    let r: Value = serde_json::from_slice(&rep.stdout).unwrap();
    assert_eq!(r["identical"], true, "{r}");
    assert_eq!(r["samples"], 3_001, "{r}");
}

/// `fofpidctl record` alone, started before a lockstep run that switches fofpd-fopid →
/// ob-fofpid at 1 s and whose gains another client changes at 2 s: fofpidd's run events (the
/// start, the switch, the gain change, each with its exact gains and tick) are in the file,
/// and `replay` re-runs the run with both, every sample bit for bit.
#[test]
fn record_alone_replays_a_run_with_a_switch_and_a_gain_change() {
    let sys = start_sharing("switch-record");
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("live.mcap");
    let mut rec = bin("fofpidctl")
        .args([
            "record",
            "--duration",
            "60",
            "--namespace",
            &sys.namespace,
            "--out",
        ])
        .arg(&file)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Then a run by another client: the recorder says when it is subscribed.
    e2e_tests::wait_for_stderr_line(&mut rec, "subscribed", std::time::Duration::from_secs(20));
    let runner = bin("fofpidctl")
        .args([
            "run",
            "--controller",
            "fofpd-fopid",
            "--sync",
            "lockstep",
            "--pace",
            "realtime",
            "--duration",
            "3",
            "--switch-at",
            "1",
            "--switch-to",
            "ob-fofpid",
            "--json",
            "--namespace",
            &sys.namespace,
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // After the switch (a staged change replaces a staged switch), the gain change at 2 s.
    let until = Instant::now() + Duration::from_secs(10);
    loop {
        let st = json_of(&ctl(&sys, &["status", "--json"]));
        if st["switch"]["count"].as_u64() == Some(1) {
            break;
        }
        assert!(Instant::now() < until, "no switch: {st}");
        std::thread::sleep(Duration::from_millis(10));
    }
    let set = ctl(
        &sys,
        &["set", "--joint", "2", "Kp=4.5", "--at", "2", "--json"],
    );
    assert!(
        set.status.success(),
        "{}",
        String::from_utf8_lossy(&set.stderr)
    );
    assert_eq!(json_of(&set)["seq"], 2000);
    let out = runner.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        json_of(&out)["switched_at"],
        serde_json::json!([{"seq": 1000, "t": 1.0}, {"seq": 2000, "t": 2.0}])
    );
    std::thread::sleep(Duration::from_millis(300));
    e2e_tests::signal(&rec, libc::SIGINT);
    assert!(rec.wait().unwrap().success());
    let rep = bin("fofpidctl")
        .args(["replay", "--json"])
        .arg(&file)
        .output()
        .unwrap();
    assert!(
        rep.status.success(),
        "{}{}",
        String::from_utf8_lossy(&rep.stdout),
        String::from_utf8_lossy(&rep.stderr)
    );
    let r: Value = serde_json::from_slice(&rep.stdout).unwrap();
    assert_eq!(r["identical"], true, "{r}");
    assert_eq!(r["samples"], 3_001, "{r}");
}
