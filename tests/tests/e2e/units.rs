//! The systemd units in `deploy/systemd/` are accepted by `systemd-analyze verify`, without a
//! single warning, in a root that holds the installed binaries where `ExecStart` expects them,
//! and they ask for what a real-time service needs. The configuration files shipped beside
//! them pass `--check-config`.

use std::path::Path;
use std::process::Command;

use e2e_tests::{bin, bin_path};

fn repo() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
}

#[test]
fn units_pass_systemd_analyze_verify() {
    if Command::new("systemd-analyze")
        .arg("--version")
        .output()
        .is_err()
    {
        eprintln!("SKIPPED units_pass_systemd_analyze_verify: systemd-analyze is not installed (apt-get install systemd)");
        return;
    }
    let root = tempfile::tempdir().unwrap();
    let r = root.path();
    std::fs::create_dir_all(r.join("usr/local/bin")).unwrap();
    std::fs::create_dir_all(r.join("etc/systemd/system")).unwrap();
    std::fs::create_dir_all(r.join("usr/lib/systemd")).unwrap();
    for b in ["fofpidd", "plant-sim"] {
        std::fs::copy(bin_path(b), r.join("usr/local/bin").join(b)).unwrap();
    }
    // The host's own units (sysinit.target, …) that every service depends on.
    let host = Path::new("/usr/lib/systemd/system");
    assert!(host.is_dir(), "no /usr/lib/systemd/system");
    let status = Command::new("cp")
        .args(["-r"])
        .arg(host)
        .arg(r.join("usr/lib/systemd/"))
        .status()
        .unwrap();
    assert!(status.success());
    for unit in ["fofpidd.service", "plant-sim.service"] {
        let text = std::fs::read_to_string(repo().join("deploy/systemd").join(unit)).unwrap();
        for key in [
            "Type=notify",
            "WatchdogSec=",
            "Restart=on-failure",
            "CPUSchedulingPolicy=fifo",
            "LimitRTPRIO=",
            "LimitMEMLOCK=",
            "CPUAffinity=",
            "User=fofpid",
            "Group=fofpid",
        ] {
            assert!(text.contains(key), "{unit} lacks {key}");
        }
        assert!(
            !text.contains("PrivateTmp=yes"),
            "{unit}: iceoryx2 needs the shared /tmp"
        );
        std::fs::write(r.join("etc/systemd/system").join(unit), text).unwrap();
    }
    let out = Command::new("systemd-analyze")
        .arg("verify")
        .arg(format!("--root={}", r.display()))
        .args(["fofpidd.service", "plant-sim.service"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "systemd-analyze verify: {err}");
    assert!(
        !err.contains("fofpidd.service") && !err.contains("plant-sim.service"),
        "warnings about our units: {err}"
    );
}

#[test]
fn shipped_configs_check_and_bad_ones_name_file_and_key() {
    for (prog, file) in [("fofpidd", "fofpidd.toml"), ("plant-sim", "plant-sim.toml")] {
        let path = repo().join("deploy").join(file);
        let out = bin(prog)
            .args(["--check-config", "--config"])
            .arg(&path)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{file}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(text.contains("namespace = \"fofpid\""), "{text}");
    }
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "priority = 200\n").unwrap();
    let out = bin("fofpidd")
        .args(["--check-config", "--config"])
        .arg(&bad)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("bad.toml") && err.contains("`priority` = 200") && err.contains("0 to 99"),
        "{err}"
    );
    std::fs::write(&bad, "[deadlines]\ntorque_ms = 3\nstate_ms = 4\n").unwrap();
    let out = bin("plant-sim")
        .args(["--check-config", "--config"])
        .arg(&bad)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("bad.toml") && err.contains("state_ms"),
        "{err}"
    );
    // Flags override the file.
    std::fs::write(&bad, "priority = 10\n").unwrap();
    let out = bin("fofpidd")
        .args(["--check-config", "--priority", "20", "--config"])
        .arg(&bad)
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&out.stdout).contains("priority = 20"));
}

/// The shipped files are documentation of every setting: each key of the service's table
/// appears in its file (set, or commented out), in its section, and a range written in a
/// key's comment ("1-1000") is the table's range.
#[test]
fn shipped_configs_show_every_setting_with_the_tables_range() {
    use svc::params::{Kind, Param};
    let tables: [(&str, &[Param]); 2] = [
        ("fofpidd.toml", fofpidd::config::PARAMS),
        ("plant-sim.toml", plant_sim::config::PARAMS),
    ];
    for (file, params) in tables {
        let text = std::fs::read_to_string(repo().join("deploy").join(file)).unwrap();
        for p in params {
            let (section, name) = p.key.split_once('.').unwrap_or(("", p.key));
            // The key's line in its section (a `[section]` line may be commented out too).
            let mut current = "";
            let line = text.lines().find(|l| {
                let l = l.trim_start_matches(['#', ' ']);
                if let Some(s) = l.strip_prefix('[') {
                    current = s.split(']').next().unwrap_or("");
                    return false;
                }
                current == section
                    && l.split('=').next().map(str::trim) == Some(name)
                    && l.contains('=')
            });
            let line = line.unwrap_or_else(|| panic!("{file} does not show `{}`", p.key));
            if let (Kind::Int { min, max }, Some(comment)) = (p.kind, line.split_once(" # ")) {
                let range = comment.1.split_whitespace().find_map(|w| {
                    let (a, b) = w.trim_end_matches([',', ')', ';']).split_once('-')?;
                    Some((a.parse::<i64>().ok()?, b.parse::<i64>().ok()?))
                });
                if let Some(r) = range {
                    assert_eq!(r, (min, max), "{file}: `{}`: {line}", p.key);
                }
            }
        }
    }
}
