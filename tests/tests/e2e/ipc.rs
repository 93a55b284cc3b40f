//! End-to-end over iceoryx2: `plant-sim`, `fofpidd` and `fofpidctl` as three separate processes.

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

fn simulate_for(controller: &str, scenario: &str, more: &[&str]) -> Value {
    let out = bin("fofpidctl")
        .args([
            "simulate",
            "--controller",
            controller,
            "--scenario",
            scenario,
            "--gains",
            "paper",
            "--json",
        ])
        .args(more)
        .output()
        .unwrap();
    assert!(out.status.success());
    json_of(&out)
}

/// A lockstep run over IPC gives exactly the same ITSE, to the last bit, as `simulate`, and
/// the same per-joint figures; one daemon and one plant serve run after run, a run ended early
/// (`--duration`) ends at the same sample offline, and a divergent set stops at the same
/// sample.
#[test]
fn lockstep_equals_offline_bit_for_bit() {
    let sys = start("lockstep");
    let cases: [(&str, &str, &[&str]); 7] = [
        ("fofpd-fopid", "tracking", &[]),
        ("ob-fofpid", "combined", &[]),
        ("iofpd-i", "disturbance", &[]),
        ("fofpd-i", "mass-variation", &[]),
        ("tb-iofpid", "initial-condition", &[]),
        ("ob-iofpid", "combined", &["--duration", "2.345"]),
        ("tb-fofpid", "tracking", &[]),
    ];
    for (c, s, more) in cases {
        let mut args = vec![
            "run",
            "--controller",
            c,
            "--scenario",
            s,
            "--gains",
            "paper",
            "--sync",
            "lockstep",
            "--pace",
            "asap",
            "--json",
        ];
        args.extend_from_slice(more);
        let out = ctl(&sys, &args);
        assert!(
            out.status.success(),
            "{c}/{s}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let ipc = json_of(&out);
        let off = simulate_for(c, s, more);
        assert_eq!(ipc["duration_s"], off["duration_s"], "{c}/{s}");
        assert_eq!(ipc["valid"], Value::Bool(true), "{c}/{s}: {ipc}");
        assert_eq!(ipc["timing"]["missing_samples"], 0);
        assert_eq!(ipc["divergent"], off["divergent"], "{c}/{s}");
        assert_eq!(ipc["stop_s"], off["stop_s"], "{c}/{s}");
        match (ipc["itse"].as_f64(), off["itse"].as_f64()) {
            (Some(a), Some(b)) => assert_eq!(
                a.to_bits(),
                b.to_bits(),
                "{c}/{s}: IPC {a:e} vs offline {b:e}"
            ),
            (None, None) => {}
            other => panic!("{c}/{s}: {other:?}"),
        }
        assert_eq!(ipc["joints"], off["joints"], "{c}/{s}");
        if !more.is_empty() {
            assert_eq!(ipc["samples"], 2346, "{c}/{s} {more:?}: {ipc}");
        }
    }
    // The daemon took every cycle of every run. The last run diverged: the state beyond
    // ±10 rad faulted the daemon (safe torque), and it stays in fault for the operator to see
    // until the next load (as each run's load above cleared the one before) or a stop.
    let st = json_of(&ctl(&sys, &["status", "--json"]));
    assert_eq!(st["state"], "fault", "{st}");
    assert!(
        st["message"].as_str().unwrap().contains("beyond ±10 rad"),
        "{st}"
    );
    assert!(st["cycles"].as_u64().unwrap() > 40_000, "{st}");
}

/// A free-coupled real-time run: the plant on its own 1 kHz clock, the daemon on its timer.
/// `fofpd-i` is used because it tolerates late commands; the paper's high-gain `fofpd-fopid`
/// set saturates the torque and diverges after a few held periods when this VM stalls.
/// The first 4 s of `tracking` (its 4 000 periods tell the timing; the whole 10 s, run under
/// the test lock, only made the other tests wait).
#[test]
fn free_realtime_run_is_valid_with_plausible_timing() {
    const SECONDS: u64 = 4;
    let sys = start("free");
    let csv = e2e_tests::scratch_file("free-", "free.csv");
    let started = Instant::now();
    let out = ctl(
        &sys,
        &[
            "run",
            "--controller",
            "fofpd-i",
            "--gains",
            "paper",
            "--sync",
            "free",
            "--duration",
            &SECONDS.to_string(),
            "--json",
            "--csv",
            csv.to_str().unwrap(),
        ],
    );
    let wall = started.elapsed();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v = json_of(&out);
    assert_eq!(v["valid"], Value::Bool(true), "{v}");
    assert_eq!(v["timing"]["missing_samples"], 0);
    assert!(
        wall >= Duration::from_millis(900 * SECONDS),
        "a real-time {SECONDS} s run took {wall:?}"
    );
    let itse = v["itse"].as_f64().expect("stable run has an ITSE");
    let offline = simulate_for("fofpd-i", "tracking", &["--duration", &SECONDS.to_string()])
        ["itse"]
        .as_f64()
        .unwrap();
    // Late commands cost something but the same controller still tracks (on this VM, stalls
    // of 100 ms have been seen, hence the loose bound).
    assert!(
        itse.is_finite() && itse > 0.0 && itse < 20.0 * offline,
        "free {itse:e} vs offline {offline:e}"
    );
    let t = &v["timing"];
    assert_eq!(t["sync"], "free");
    // Every 1 ms tick of the timer loop either ran a cycle or was skipped and counted as an
    // overrun (a late cycle skips the missed ticks instead of bursting).
    let cycles = t["wake_latency"]["count"].as_u64().unwrap();
    let overruns = t["overruns"].as_u64().unwrap();
    let ticks = 1000 * SECONDS;
    assert!(
        (ticks - 100..=ticks + 100).contains(&(cycles + overruns)),
        "{cycles} cycles + {overruns} overruns in {ticks} ticks"
    );
    for fig in ["wake_latency", "compute", "state_age"] {
        let p = &t[fig];
        let (p50, p99, max) = (
            p["p50_us"].as_f64().unwrap(),
            p["p99_us"].as_f64().unwrap(),
            p["max_us"].as_f64().unwrap(),
        );
        assert_eq!(p["count"].as_u64().unwrap(), cycles, "{fig}: {p}");
        assert!(p50 > 0.0 && p50 <= p99 && p99 <= max, "{fig}: {p}");
    }
    // Computing one step takes far less than the period.
    assert!(t["compute"]["p50_us"].as_f64().unwrap() < 500.0, "{t}");
    assert!(t["round_trip"].is_null());
    // Every plant tick is in the trajectory.
    let rows = std::fs::read_to_string(&csv).unwrap().lines().count();
    assert_eq!(rows as u64, ticks + 2, "header + {} samples", ticks + 1);
    std::fs::remove_file(&csv).ok();
}

/// With no daemon or plant in the namespace, commands fail fast with a clear message.
#[test]
fn missing_peer_is_reported_within_a_second() {
    let _one_at_a_time = e2e_tests::exclusive();
    let ns = format!("nobody-{}", std::process::id());
    for args in [
        vec!["status"],
        vec!["run", "--controller", "fofpd-i", "--pace", "asap"],
    ] {
        let started = Instant::now();
        let out = bin("fofpidctl")
            .args(&args)
            .args(["--namespace", &ns])
            .output()
            .unwrap();
        let took = started.elapsed();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?} succeeded without peers");
        assert!(
            err.contains("not running") && err.contains(&ns),
            "{args:?}: {err}"
        );
        assert!(took < Duration::from_secs(3), "{args:?} took {took:?}");
    }
    // A plant without a daemon: the daemon is named as the missing one.
    let sys_plant = bin("plant-sim").args(["--namespace", &ns]).spawn().unwrap();
    let mut guard = KillOnDrop(sys_plant);
    std::thread::sleep(Duration::from_millis(300));
    let out = bin("fofpidctl")
        .args(["run", "--controller", "fofpd-i", "--namespace", &ns])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("fofpidd is not running"),
        "{err}"
    );
    guard.0.kill().ok();
}

struct KillOnDrop(std::process::Child);
impl Drop for KillOnDrop {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Bad input to the daemon is refused with the field named, and the daemon keeps serving.
#[test]
fn daemon_rejects_bad_gains_and_keeps_serving() {
    let sys = start("badgains");
    let dir_guard = tempfile::Builder::new()
        .prefix("badgains-")
        .tempdir()
        .unwrap();
    let dir = dir_guard.path().to_path_buf();
    let path = dir.join("g.toml");
    std::fs::write(
        &path,
        "controller = \"fofpd-i\"\n[L1]\nKp=1\nKd=1\nKi=1\nKo=1\nmu=0.5\n[L2]\n[L3]\n",
    )
    .unwrap();
    let out = ctl(
        &sys,
        &[
            "run",
            "--controller",
            "fofpd-i",
            "--gains",
            path.to_str().unwrap(),
        ],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("[L1]") && err.contains("lambda"),
        "{err}"
    );
    let out = ctl(
        &sys,
        &["run", "--controller", "fofpd-i", "--pace", "asap", "--json"],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// `fofpidctl demo` starts both children, runs, prints, and leaves nothing behind.
#[test]
fn demo_runs_and_stops_its_children() {
    let _one_at_a_time = e2e_tests::exclusive();
    let out = bin("fofpidctl")
        .args(["demo", "--pace", "asap"])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        text.contains("ITSE = ") && text.contains("round trip") && text.contains("verdict: VALID"),
        "{text}"
    );
    // Its children are gone from the process table.
    let ps = std::process::Command::new("ps")
        .args(["-eo", "args"])
        .output()
        .unwrap();
    let table = String::from_utf8_lossy(&ps.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    let ns_line = stderr
        .lines()
        .find(|l| l.contains("namespace `"))
        .unwrap_or("");
    let ns = ns_line.split('`').nth(1).unwrap_or("demo-");
    assert!(
        !table
            .lines()
            .any(|l| l.contains(ns) && (l.contains("fofpidd") || l.contains("plant-sim"))),
        "children left: {table}"
    );
}
