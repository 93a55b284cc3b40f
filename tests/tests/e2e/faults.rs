//! Fault injection with the real processes: SIGKILL, SIGSTOP and SIGTERM of each program in
//! the middle of runs, in both couplings. Each test asserts the safe state the others reach,
//! how long it took by the noticing side's own account (the fault record in its status), that
//! the client reports the run aborted with its cause and keeps its samples, and that the
//! system serves the next run VALID without restarting anything else.
//!
//! Deadlines here are 10 periods / 10 ms rather than the services' 3: on this shared 2-core
//! VM, scheduling stalls of several ms (cyclictest sees them too) would otherwise fault the
//! runs that must stay VALID. The unit tests of `daemon/src/trigger.rs` check the 3-period
//! default exactly; the mechanism is the same.

use std::process::{Child, Stdio};
use std::time::{Duration, Instant};

use e2e_tests::{
    bin, start_with, wait_for, wait_running, SystemOptions, TestSystem, DAEMON, PLANT,
};
use serde_json::Value;
use shm_schema::{Cause, DaemonState, PlantState, SafeAction, WireEnum};

const DEADLINE: u64 = 10;
const PERIOD_NS: u64 = 1_000_000;
/// Both services' loops at SCHED_FIFO (plant-sim's too; its default is the normal scheduler):
/// 10 ms deadlines are what these tests time, and the normal scheduler let CPU-bound
/// neighbours (the offline tests beside them, outside the test lock) keep a plant that long
/// from running: 2-3 of these 7 tests failed in each of three runs beside three busy loops.
const PRIORITY: u8 = 80;

/// The descriptors of this process's iceoryx2 node files that `pid` holds at the same
/// numbers (what it inherited; it opens nothing of ours at our numbers itself), in two looks
/// 50 ms apart, so that a node listing of its own at that instant cannot count: a restarted
/// service must start with none (`ops::launch::command`).
fn our_node_files_held_by(pid: u32) -> Vec<(String, String)> {
    let fds = |p: &str| -> Vec<(String, String)> {
        std::fs::read_dir(format!("/proc/{p}/fd"))
            .map(|d| {
                d.flatten()
                    .filter_map(|e| {
                        let to = std::fs::read_link(e.path()).ok()?;
                        Some((
                            e.file_name().to_string_lossy().into_owned(),
                            to.display().to_string(),
                        ))
                    })
                    .collect()
            })
            .unwrap_or_default()
    };
    let ours: Vec<_> = fds("self")
        .into_iter()
        .filter(|(_, to)| to.contains("/nodes/"))
        .collect();
    assert!(
        !ours.is_empty(),
        "this test holds no iceoryx2 node: nothing to check"
    );
    let held = || -> Vec<_> {
        let theirs = fds(&pid.to_string());
        ours.iter()
            .filter(|o| theirs.contains(o))
            .cloned()
            .collect()
    };
    let first = held();
    std::thread::sleep(Duration::from_millis(50));
    let second = held();
    first.into_iter().filter(|f| second.contains(f)).collect()
}

fn system(tag: &str) -> TestSystem {
    start_with(
        tag,
        SystemOptions {
            deadline_ms: Some(DEADLINE),
            priority: Some(PRIORITY),
            ..Default::default()
        },
    )
}

/// `fofpidctl run` in the background, JSON on stdout, every sample into `csv`.
fn run_in_background(sys: &TestSystem, sync: &str, csv: &std::path::Path) -> Child {
    bin("fofpidctl")
        .args([
            "run",
            "--controller",
            "fofpd-i",
            "--sync",
            sync,
            "--json",
            "--csv",
        ])
        .arg(csv)
        .args(["--namespace", &sys.namespace])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("fofpidctl run")
}

fn daemon_state(sys: &TestSystem) -> Option<DaemonState> {
    sys.connection().daemon_status().ok()?.state().ok()
}

/// The client's result: exit status, its JSON, its stderr.
fn client_result(mut child: Child) -> (std::process::ExitStatus, Value, String) {
    let deadline = Instant::now() + Duration::from_secs(15);
    loop {
        if let Some(_status) = child.try_wait().expect("wait") {
            break;
        }
        assert!(Instant::now() < deadline, "the client hung");
        std::thread::sleep(Duration::from_millis(10));
    }
    let out = child.wait_with_output().expect("output");
    let v = serde_json::from_slice(&out.stdout).unwrap_or(Value::Null);
    (
        out.status,
        v,
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn csv_rows(path: &std::path::Path) -> usize {
    std::fs::read_to_string(path).map_or(0, |t| t.lines().count().saturating_sub(1))
}

/// A short lockstep run that must be VALID: the system serves again.
fn assert_next_run_valid(sys: &TestSystem) {
    let mut last = String::new();
    // A stall of the machine beyond the deadline is a real fault, and does happen on a shared
    // VM; it is reported, and the run is made again.
    for attempt in 1..=3 {
        let out = e2e_tests::ctl(
            sys,
            &[
                "run",
                "--controller",
                "fofpd-fopid",
                "--pace",
                "asap",
                "--json",
            ],
        );
        let v: Value = serde_json::from_slice(&out.stdout).unwrap_or(Value::Null);
        if out.status.success() && v["valid"] == Value::Bool(true) {
            return;
        }
        last = format!("{v} {}", String::from_utf8_lossy(&out.stderr));
        eprintln!("next run, attempt {attempt}, not VALID: {last}");
    }
    panic!("the system does not serve a VALID run again: {last}");
}

fn tmp(name: &str) -> e2e_tests::ScratchFile {
    e2e_tests::scratch_file("faults-", name)
}

#[test]
fn sigkill_of_the_plant_faults_the_daemon_within_its_deadline() {
    for sync in ["lockstep", "free"] {
        let mut sys = system(&format!("kplant-{sync}"));
        let csv = tmp(&format!("kplant-{sync}.csv"));
        let mut client = run_in_background(&sys, sync, &csv);
        wait_running(&sys, &mut client);
        let killed_ns = timing::monotonic_ns();
        assert!(sys.signal(PLANT, libc::SIGKILL));
        assert!(
            wait_for(Duration::from_secs(2), || {
                sys.connection()
                    .daemon_status()
                    .is_ok_and(|r| r.fault.at_ns > killed_ns)
            }),
            "{sync}: the daemon did not fault"
        );
        let r = sys.connection().daemon_status().unwrap();
        assert_eq!(r.state(), Ok(DaemonState::Fault), "{sync}: {}", r.message());
        let f = r.fault;
        assert_eq!(f.cause(), Cause::StateTimeout, "{sync}: {}", r.message());
        // The daemon looked: the plant is not late, it is gone.
        assert!(
            r.message().contains("plant-sim is gone"),
            "{sync}: {}",
            r.message()
        );
        assert!(f.at_ns > killed_ns, "{sync}: faulted before the kill");
        // Within 3 periods of the deadline, by the daemon's own count of waiting.
        assert!(
            (DEADLINE * PERIOD_NS..=(DEADLINE + 3) * PERIOD_NS).contains(&f.waited_ns),
            "{sync}: waited {} ns",
            f.waited_ns
        );
        eprintln!(
            "{sync}: plant killed → daemon fault after {:.1} ms wall, {:.1} ms of its waiting",
            (f.at_ns - killed_ns) as f64 / 1e6,
            f.waited_ns as f64 / 1e6
        );
        let (status, v, err) = client_result(client);
        assert!(!status.success(), "{sync}: the client exited 0: {v}");
        assert_eq!(v["valid"], Value::Bool(false), "{sync}: {v} {err}");
        // A peer's fault: the verdict `fault`, exit 4 (README's table).
        assert_eq!(v["outcome"], "fault", "{sync}: {v} {err}");
        assert_eq!(status.code(), Some(4), "{sync}: {v}");
        let problems = v["problems"].to_string();
        assert!(problems.contains("fofpidd faulted"), "{sync}: {problems}");
        assert!(csv_rows(&csv) > 100, "{sync}: samples not kept");
        sys.restart(PLANT).unwrap();
        assert!(wait_for(Duration::from_secs(10), || sys
            .connection()
            .plant_status()
            .is_ok()));
        let inherited = our_node_files_held_by(sys.pid(PLANT).unwrap());
        assert!(
            inherited.is_empty(),
            "{sync}: the restarted plant-sim holds {inherited:?}"
        );
        assert_next_run_valid(&sys);
    }
}

#[test]
fn sigkill_of_the_daemon_engages_the_plants_safe_action_within_its_deadline() {
    for sync in ["lockstep", "free"] {
        let mut sys = system(&format!("kdaemon-{sync}"));
        let csv = tmp(&format!("kdaemon-{sync}.csv"));
        let mut client = run_in_background(&sys, sync, &csv);
        wait_running(&sys, &mut client);
        let killed_ns = timing::monotonic_ns();
        assert!(sys.signal(DAEMON, libc::SIGKILL));
        assert!(
            wait_for(Duration::from_secs(2), || {
                sys.connection()
                    .plant_status()
                    .is_ok_and(|p| p.fault.at_ns > killed_ns)
            }),
            "{sync}: the plant took no safe action"
        );
        let p = sys.connection().plant_status().unwrap();
        assert_eq!(
            p.fault.cause(),
            Cause::TorqueTimeout,
            "{sync}: {}",
            p.message()
        );
        if sync == "lockstep" {
            // The plant looked: the daemon is not late, it is gone.
            assert!(p.message().contains("fofpidd is gone"), "{}", p.message());
        }
        // Within its deadline (plus one look) by its own count of waiting.
        let w = p.fault.waited_ns;
        assert!(
            (DEADLINE * PERIOD_NS..=(DEADLINE + 1) * PERIOD_NS).contains(&w),
            "{sync}: waited {w} ns"
        );
        eprintln!(
            "{sync}: daemon killed → plant safe action after {:.1} ms wall",
            (p.fault.at_ns - killed_ns) as f64 / 1e6
        );
        if sync == "free" {
            // The run goes on braked until commands return (or the client stops it).
            let safe = p.safe;
            let state = p.state();
            assert!(
                safe == SafeAction::Brake.to_wire() || state == Ok(PlantState::Done),
                "{sync}: safe {safe}, {state:?}"
            );
        }
        let (status, v, err) = client_result(client);
        assert!(!status.success(), "{sync}: the client exited 0: {v}");
        assert_eq!(v["valid"], Value::Bool(false), "{sync}: {v} {err}");
        assert_eq!(v["outcome"], "fault", "{sync}: {v} {err}");
        assert_eq!(status.code(), Some(4), "{sync}: {v}");
        let problems = v["problems"].to_string();
        assert!(
            problems.contains("plant-sim") || problems.contains("fofpidd"),
            "{sync}: {problems}"
        );
        assert!(csv_rows(&csv) > 100, "{sync}: samples not kept");
        sys.restart(DAEMON).unwrap();
        assert!(wait_for(Duration::from_secs(10), || sys
            .connection()
            .daemon_status()
            .is_ok()));
        let inherited = our_node_files_held_by(sys.pid(DAEMON).unwrap());
        assert!(
            inherited.is_empty(),
            "{sync}: the restarted fofpidd holds {inherited:?}"
        );
        assert_next_run_valid(&sys);
    }
}

#[test]
fn sigkill_of_the_client_returns_the_daemon_to_idle_by_itself() {
    // The client's lease (1 s) is what this is about: the services' state and torque
    // deadlines at 100 ms, so that a scheduling stall of this VM (10 ms deadlines are below
    // what it was calibrated to need) cannot fault the run first (seen once in CI).
    let sys = start_with(
        "kclient",
        SystemOptions {
            deadline_ms: Some(100),
            ..Default::default()
        },
    );
    let csv = tmp("kclient.csv");
    let mut client = run_in_background(&sys, "lockstep", &csv);
    wait_running(&sys, &mut client);
    let killed = Instant::now();
    e2e_tests::signal(&client, libc::SIGKILL);
    let _ = client.wait();
    assert!(
        wait_for(Duration::from_secs(5), || daemon_state(&sys)
            == Some(DaemonState::Idle)),
        "the daemon did not return to idle"
    );
    // Whichever lease expires first ends the run: the daemon's own, or the plant's (which
    // then aborts, and the daemon ends the run on the plant's word).
    let r = sys.connection().daemon_status().unwrap();
    let p = sys.connection().plant_status().unwrap();
    assert!(
        r.fault.cause() == Cause::ClientGone
            || (r.fault.cause() == Cause::PlantAborted && p.fault.cause() == Cause::ClientGone),
        "daemon: {}; plant: {}",
        r.message(),
        p.message()
    );
    eprintln!(
        "client killed → daemon idle after {:.0} ms (lease 1000 ms)",
        killed.elapsed().as_secs_f64() * 1e3
    );
    assert!(
        wait_for(Duration::from_secs(3), || sys
            .connection()
            .plant_status()
            .is_ok_and(|p| p.state() != Ok(PlantState::Running))),
        "the plant kept running an abandoned run"
    );
    assert_next_run_valid(&sys);
}

/// The number after "at state " in `msg`.
fn state_in(msg: &str, after: &str) -> u64 {
    msg.split(after)
        .nth(1)
        .and_then(|r| r.split(|c: char| !c.is_ascii_digit()).next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no `{after}N` in: {msg}"))
}

/// One numbering: when the plant gives up on a stopped daemon in lockstep, plant-sim, fofpidd
/// (once resumed) and the client name the same state for the same event.
#[test]
fn both_services_and_the_client_number_the_same_event_alike() {
    let sys = system("numbering");
    let csv = tmp("numbering.csv");
    let mut client = run_in_background(&sys, "lockstep", &csv);
    wait_running(&sys, &mut client);
    assert!(sys.signal(DAEMON, libc::SIGSTOP));
    std::thread::sleep(Duration::from_millis(200));
    assert!(sys.signal(DAEMON, libc::SIGCONT));
    let (status, v, err) = client_result(client);
    assert_eq!(status.code(), Some(4), "{v} {err}");
    let p = sys.connection().plant_status().unwrap();
    assert_eq!(p.fault.cause(), Cause::TorqueTimeout, "{}", p.message());
    let plant_at = state_in(&p.message(), "aborted at state ");
    assert_eq!(p.fault.seq, plant_at, "{}", p.message());
    assert!(wait_for(Duration::from_secs(5), || daemon_state(&sys)
        != Some(DaemonState::Running)));
    // A stop after the end (as a client cleaning up sends) keeps the account of the end.
    let _ = sys.connection().stop_both();
    let d = sys.connection().daemon_status().unwrap();
    assert_eq!(d.fault.cause(), Cause::PlantAborted, "{}", d.message());
    assert_eq!(
        state_in(&d.message(), "ended at state "),
        plant_at,
        "fofpidd: {} / plant-sim: {}",
        d.message(),
        p.message()
    );
    assert_eq!(d.fault.seq, plant_at);
    let problems = v["problems"].to_string();
    assert!(
        problems.contains(&format!("at state {plant_at}:")),
        "plant-sim at state {plant_at}; the client: {problems}"
    );
    eprintln!("plant-sim: {}\nfofpidd: {}", p.message(), d.message());
    assert_next_run_valid(&sys);
}

#[test]
fn sigstop_of_the_plant_in_a_free_run_faults_and_is_never_valid() {
    let sys = system("stop-plant");
    let csv = tmp("stop-plant.csv");
    let mut client = run_in_background(&sys, "free", &csv);
    wait_running(&sys, &mut client);
    assert!(sys.signal(PLANT, libc::SIGSTOP));
    // Faulted within 2 s (its deadline is 100 ms), however soon: then it stays so.
    wait_for(Duration::from_secs(2), || {
        sys.connection()
            .daemon_status()
            .is_ok_and(|r| r.state() == Ok(DaemonState::Fault))
    });
    let r = sys.connection().daemon_status().unwrap();
    assert!(sys.signal(PLANT, libc::SIGCONT));
    assert_eq!(r.state(), Ok(DaemonState::Fault), "{}", r.message());
    assert_eq!(r.fault.cause(), Cause::StateTimeout);
    assert!(
        r.message().contains("is stopped (SIGSTOP"),
        "{}",
        r.message()
    );
    let (status, v, _) = client_result(client);
    assert!(!status.success());
    assert_eq!(v["valid"], Value::Bool(false), "{v}");
    assert_next_run_valid(&sys);
}

#[test]
fn sigterm_stops_each_service_safely_within_100_ms_and_the_run_says_so() {
    for (who, other) in [(DAEMON, PLANT), (PLANT, DAEMON)] {
        let mut sys = system(&format!("term-{who}"));
        let csv = tmp(&format!("term-{who}.csv"));
        let mut client = run_in_background(&sys, "free", &csv);
        wait_running(&sys, &mut client);
        let sent = Instant::now();
        assert!(sys.signal(who, libc::SIGTERM));
        let status = sys
            .wait_exit(who, Duration::from_secs(2))
            .unwrap_or_else(|| panic!("{who} did not exit after SIGTERM"));
        let took = sent.elapsed();
        assert!(status.success(), "{who}: {status}");
        assert!(took < Duration::from_millis(100), "{who} took {took:?}");
        eprintln!(
            "SIGTERM → {who} exited 0 after {:.1} ms",
            took.as_secs_f64() * 1e3
        );
        let (cstatus, v, err) = client_result(client);
        assert!(!cstatus.success(), "{who}: the client exited 0");
        assert_eq!(v["valid"], Value::Bool(false), "{v} {err}");
        let problems = v["problems"].to_string();
        assert!(
            problems.contains("signal") || problems.contains(other),
            "{who}: {problems}"
        );
        sys.restart(who).unwrap();
        assert!(wait_for(Duration::from_secs(10), || {
            let c = sys.connection();
            c.daemon_status().is_ok() && c.plant_status().is_ok()
        }));
        assert_next_run_valid(&sys);
    }
}

/// A second instance in the same namespace is refused with a plain message naming the
/// running one; the first keeps serving.
#[test]
fn a_second_instance_is_refused_by_name() {
    let sys = system("second");
    for (name, prog) in [(DAEMON, "fofpidd"), (PLANT, "plant-sim")] {
        let out = bin(prog)
            .args(["--namespace", &sys.namespace])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{prog} started twice");
        let pid = sys.pid(name).unwrap();
        assert!(
            err.contains("already running") && err.contains(&format!("pid {pid}")),
            "{prog}: {err}"
        );
    }
    assert_next_run_valid(&sys);
}
