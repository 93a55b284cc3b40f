//! `fofpidctl soak --chaos`, short: sixteen runs with a fixed seed whose first sixteen faults
//! hold every kind of the schedule, against a system of its own. Every run's verdict must name
//! the fault that was done, no step may hang, and the services may not collect file
//! descriptors, iceoryx2 nodes or shared-memory segments.
//!
//! Not under the test lock: its deadlines are 200 ms, twice the 100 ms a plant-sim was once
//! seen late by while another test's offline runs filled both cores (README, Builds), so the
//! other tests' systems and loads leave them room; its services run at SCHED_FIFO 85, above
//! the other tests' systems (fofpidd's cycle at 80, plant-sim at the default scheduler), whose
//! lockstep runs as fast as they go keep both cores busy at 80 for seconds (`report --via
//! ipc`'s forty: a free chaos run beside them once lost its torques long enough to diverge);
//! and it counts only its own system's nodes and segments (`ops::chaos`). So it runs beside
//! the other end-to-end tests instead of after them; a verdict it gets wrong because of them
//! is still a failure.

use std::collections::BTreeSet;

use e2e_tests::bin;
use serde_json::Value;

/// A seed whose first `RUNS` runs do every kind of fault the schedule has (found by search; a
/// count, not minutes, so that a slower machine does them all too).
const SEED: u64 = 71011;
const RUNS: u64 = 16;
const DEADLINE_MS: u64 = 200;

#[test]
fn every_kind_of_chaos_every_verdict_right_no_hang_no_leak() {
    // Every kind the schedule can draw (a long stretch of any seed's), and those of this
    // seed's first runs: the same, or a new kind needs another seed here.
    let kind = |seed, i| {
        ops::chaos::schedule(seed, i, DEADLINE_MS, 3.0)
            .0
            .kind(DEADLINE_MS)
    };
    let all: BTreeSet<String> = (0..5000).map(|i| kind(1, i)).collect();
    let ours: BTreeSet<String> = (0..RUNS).map(|i| kind(SEED, i)).collect();
    assert_eq!(
        ours, all,
        "seed {SEED}'s first {RUNS} runs no longer hold every kind"
    );

    let dir = tempfile::tempdir().unwrap();
    let out_path = dir.path().join("chaos.json");
    let out = bin("fofpidctl")
        .args([
            "soak",
            "--chaos",
            "--runs",
            &RUNS.to_string(),
            "--seed",
            &SEED.to_string(),
            "--deadline-ms",
            &DEADLINE_MS.to_string(),
            "--priority",
            "85",
        ])
        .arg("--out")
        .arg(&out_path)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    eprintln!("{text}{}", String::from_utf8_lossy(&out.stderr));
    let r: Value = serde_json::from_slice(&std::fs::read(&out_path).unwrap()).unwrap();
    let episodes = r["episodes"].as_array().unwrap();
    assert_eq!(episodes.len() as u64, RUNS, "{text}");
    let wrong: Vec<_> = episodes.iter().filter(|e| e["right"] != true).collect();
    assert!(wrong.is_empty(), "wrong verdicts: {wrong:#?}");
    assert!(out.status.success(), "{text}");
    // Every kind of fault, each named in the summary.
    let summary: BTreeSet<String> = r["summary"]
        .as_array()
        .unwrap()
        .iter()
        .map(|row| row[0].as_str().unwrap().to_string())
        .collect();
    assert_eq!(summary, all, "{}", r["summary"]);
    // No leak: over each process's life its descriptors stay where they were after its first
    // run, and the system's iceoryx2 nodes and the segments its services map where they were
    // after the first run.
    for l in r["lives"].as_array().unwrap() {
        let (a, b) = (
            l["fds_first"].as_u64().unwrap(),
            l["fds_last"].as_u64().unwrap(),
        );
        assert!(b <= a + 2, "{l}: file descriptors grew");
    }
    let (s, e) = (&r["start"], &r["end"]);
    for key in ["nodes", "shm_segments"] {
        let (a, b) = (s[key].as_u64().unwrap(), e[key].as_u64().unwrap());
        assert!(b <= a + 2, "{key}: {a} after the first run, {b} at the end");
    }
    assert!(
        text.contains("| fault | runs | verdicts right | hangs |"),
        "{text}"
    );
}
