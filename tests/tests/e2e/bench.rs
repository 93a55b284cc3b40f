//! `fofpidctl bench`, short: every output is produced and reads back — the `.hgrm` files
//! row by row, the V2 histograms with the hdrhistogram crate — and agrees with bench.json.

use std::path::Path;

use e2e_tests::{bin, exclusive};
use serde_json::Value;

const KEYS: [&str; 7] = [
    "os_wakeup_floor",
    "free_wake_latency",
    "free_compute",
    "free_state_age",
    "iceoryx2_round_trip_floor",
    "lockstep_round_trip",
    "lockstep_compute",
];

fn check_outputs(dir: &Path, duration_s: u64) -> Value {
    let json: Value =
        serde_json::from_slice(&std::fs::read(dir.join("bench.json")).expect("bench.json"))
            .expect("bench.json parses");
    let md = std::fs::read_to_string(dir.join("bench.md")).expect("bench.md");
    let png = std::fs::read(dir.join("bench.png")).expect("bench.png");
    assert_eq!(&png[1..4], b"PNG");
    for key in KEYS {
        let fig = &json["figures"][key];
        let count = fig["count"]
            .as_u64()
            .unwrap_or_else(|| panic!("{key}: {json}"));
        // At 1 kHz for the phase, less the ticks an overrun skipped.
        assert!(
            count >= duration_s * 1000 * 9 / 10 && count <= duration_s * 1000 + 2,
            "{key}: {count} samples"
        );
        let bytes = std::fs::read(dir.join(format!("{key}.hdr"))).unwrap();
        let h = timing::export::from_v2(&bytes).unwrap_or_else(|e| panic!("{key}: {e}"));
        assert_eq!(h.len(), count, "{key}");
        let p99 = h.value_at_quantile(0.99) as f64 / 1000.0;
        assert_eq!(fig["p99"].as_f64(), Some(p99), "{key}");
        let rows = timing::export::parse_hgrm(
            &std::fs::read_to_string(dir.join(format!("{key}.hgrm"))).unwrap(),
        )
        .unwrap_or_else(|e| panic!("{key}.hgrm: {e}"));
        let last = rows.last().unwrap();
        assert_eq!((last.1, last.2), (1.0, count), "{key}.hgrm ends at 100 %");
        assert!(
            (last.0 - h.max() as f64 / 1000.0).abs() <= 0.01 * last.0.max(1.0),
            "{key}: max {last:?} vs {}",
            h.max()
        );
        // Runs can be merged: two copies make twice the count, the same median.
        let mut merged = h.clone();
        merged.add(&h).unwrap();
        assert_eq!(merged.len(), 2 * count);
        assert_eq!(merged.value_at_quantile(0.5), h.value_at_quantile(0.5));
        assert!(
            md.contains(fig["title"].as_str().unwrap()),
            "{key} not in bench.md"
        );
    }
    for (fig, floor) in [
        ("free_wake_latency", "os_wakeup_floor"),
        ("lockstep_round_trip", "iceoryx2_round_trip_floor"),
    ] {
        assert_eq!(json["figures"][fig]["floor"], floor);
        let r = json["figures"][fig]["p99_over_floor"].as_f64().unwrap();
        let want = json["figures"][fig]["p99"].as_f64().unwrap()
            / json["figures"][floor]["p99"].as_f64().unwrap();
        assert!((r - want).abs() < 1e-9 * want, "{fig}: {r} vs {want}");
    }
    let m = &json["machine"];
    for k in [
        "kernel",
        "cpu_model",
        "governor",
        "isolated_cpus",
        "kernel_command_line",
    ] {
        assert!(m[k].is_string(), "machine.{k}: {m}");
    }
    assert!(m["preempt_rt"].is_boolean());
    assert_eq!(json["targets"].as_array().map(Vec::len), Some(4), "{json}");
    json
}

#[test]
fn bench_writes_every_output_and_they_read_back() {
    let _lock = exclusive();
    let dir = tempfile::tempdir().unwrap();
    let out = bin("fofpidctl")
        .args(["bench", "--duration", "1", "--out"])
        .arg(dir.path())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let json = check_outputs(dir.path(), 1);
    let source = json["settings"]["os_floor"].as_str().unwrap();
    if source.starts_with("built-in") {
        // Visible in the test output: this machine has no cyclictest.
        eprintln!(
            "note: cyclictest missing, the OS floor came from the built-in sleeper: {source}"
        );
        assert!(stderr.contains("built-in sleeper"), "{stderr}");
    } else {
        assert!(source.starts_with("cyclictest"), "{source}");
    }
}

/// The built-in sleeper (what runs when cyclictest is missing) gives a full floor too, and
/// a background load that cannot start is stated, never fatal.
#[test]
fn builtin_floor_and_missing_load_tool_still_measure() {
    let _lock = exclusive();
    let dir = tempfile::tempdir().unwrap();
    let out = bin("fofpidctl")
        .args([
            "bench",
            "--duration",
            "1",
            "--sync",
            "free",
            "--os-floor",
            "builtin",
            "--load",
            "cpu",
            "--attach",
            &format!(
                "echo {{ns}} > {}/attached; exec /bin/sleep 6061",
                dir.path().display()
            ),
            // The command's start-up is not measured here; no wait for it.
            "--attach-settle",
            "0",
            "--out",
        ])
        .arg(dir.path())
        .env("PATH", "/nonexistent")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let json: Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("bench.json")).unwrap()).unwrap();
    assert!(json["settings"]["os_floor"]
        .as_str()
        .unwrap()
        .starts_with("built-in"));
    assert!(json["settings"]["load"]
        .as_str()
        .unwrap()
        .contains("stress-ng could not be started"));
    assert!(
        json["figures"]["os_wakeup_floor"]["count"]
            .as_u64()
            .unwrap()
            >= 900
    );
    assert!(
        json["figures"]["free_wake_latency"]["count"]
            .as_u64()
            .unwrap()
            >= 900
    );
    assert!(json["figures"].get("lockstep_round_trip").is_none());
    // --attach ran beside the benchmark's own system, with its namespace, and was ended.
    let ns = std::fs::read_to_string(dir.path().join("attached")).unwrap();
    assert!(!ns.trim().is_empty() && !ns.contains("{ns}"), "{ns}");
    let left = std::fs::read_dir("/proc").unwrap().flatten().any(|e| {
        std::fs::read(e.path().join("cmdline")).is_ok_and(|c| c == b"/bin/sleep\x006061\x00")
    });
    assert!(!left, "the attached command outlived the benchmark");
}

/// `fofpidctl ARGS`, expected to be refused: what it said on stderr.
fn refused(args: &[&str]) -> String {
    let out = bin("fofpidctl").args(args).output().unwrap();
    let e = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(!out.status.success(), "{args:?} was taken: {e}");
    e
}

#[test]
fn bad_flags_are_refused_with_their_range() {
    let e = refused(&["bench", "--duration", "0"]);
    assert!(e.contains("--duration") && e.contains("1..=3600"), "{e}");
    let e = refused(&["bench", "--cpu", "999", "--duration", "1"]);
    assert!(e.contains("--cpu 999: this machine has CPUs"), "{e}");
    let e = refused(&["bench", "--attach", "true", "--attach-settle", "61"]);
    assert!(e.contains("--attach-settle") && e.contains("0..=60"), "{e}");
}
