//! The services under a real systemd: `scripts/systemd-e2e.sh` boots a minimal Debian root
//! with systemd-nspawn, installs the binaries with the README's own "Run it as a service"
//! steps and checks, inside: READY, `status` against `ps -L`, a VALID run as the service user,
//! restart after `kill -9`, the watchdog's restart after SIGSTOP, warnings at journald's
//! warning priority with the run's fields, root's permission message, and stop. Skips,
//! saying why, where it cannot boot a root (not root, neither mmdebstrap nor debootstrap, no
//! nspawn, no mirror).

use std::path::PathBuf;
use std::process::Command;

/// Every check the script makes; each must be reported, and pass.
const CHECKS: [&str; 17] = [
    "README install steps",
    "start plant-sim (READY)",
    "start fofpidd (READY)",
    "STATUS line names the real-time set-up",
    "status = ps -L (cycle thread)",
    "status = ps -L (plant)",
    "VALID run as user fofpid",
    "journalctl -u fofpidd -p warning lists the daemon's warnings",
    "journal fields RUN_ID, CAUSE, CONTROLLER",
    "no second timestamp in the journal",
    "restart after kill -9",
    "watchdog restart after SIGSTOP",
    "root's status: permission message",
    "VALID run after the restarts",
    "systemctl stop fofpidd",
    "systemctl stop plant-sim",
    "finished",
];

#[test]
fn the_units_under_a_real_systemd() {
    let repo = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    // The Debian root first (once per build directory, about 20 s of dpkg where it is not
    // cached), without the test lock: the script builds it at idle priority, so it takes
    // only what the real-time tests running meanwhile leave.
    let root = Command::new(repo.join("scripts/systemd-e2e.sh"))
        .arg("--root-only")
        .output()
        .expect("scripts/systemd-e2e.sh --root-only");
    println!("{}", String::from_utf8_lossy(&root.stdout));
    assert!(
        root.status.success(),
        "{}",
        String::from_utf8_lossy(&root.stderr)
    );
    // The boot is heavy (a container with both services at real-time priority): alone.
    let _alone = e2e_tests::exclusive();
    let out_dir = tempfile::tempdir().unwrap();
    let out = Command::new(repo.join("scripts/systemd-e2e.sh"))
        .arg(e2e_tests::bin_dir())
        .arg(out_dir.path())
        .output()
        .expect("scripts/systemd-e2e.sh");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    println!("{stdout}");
    if let Some(why) = stdout.lines().find(|l| l.starts_with("SKIP")) {
        eprintln!("SKIPPED the_units_under_a_real_systemd: {why}");
        return;
    }
    let results = std::fs::read_to_string(out_dir.path().join("results.jsonl")).unwrap_or_default();
    let rows: Vec<serde_json::Value> = results
        .lines()
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect();
    for check in CHECKS {
        let row = rows
            .iter()
            .find(|r| r["check"] == check)
            .unwrap_or_else(|| panic!("check `{check}` not reported\n{stdout}\n{stderr}"));
        assert_eq!(
            row["ok"], true,
            "check `{check}` failed: {}\n{stdout}",
            row["detail"]
        );
    }
    // What a refused set-up must say, where it was refused (an nspawn container cannot apply
    // LimitRTPRIO=, so the cycle thread keeps the unit's FIFO 50).
    if let Some(r) = rows
        .iter()
        .find(|r| r["check"] == "status names the limits that refused")
    {
        assert_eq!(r["ok"], true, "{}", r["detail"]);
    }
    assert!(out.status.success(), "{stdout}\n{stderr}");
}
