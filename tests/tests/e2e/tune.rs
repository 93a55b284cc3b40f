//! A reduced tuning run end to end (the full runs are `scripts/tune-shipped.sh`, not CI).

use std::time::{Duration, Instant};

use e2e_tests::bin;
use serde_json::Value;

/// A fresh private directory, removed when the guard drops.
fn tmpdir(tag: &str) -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix(&format!("tune-{tag}-"))
        .tempdir()
        .unwrap()
}

fn tune(dir: &std::path::Path, name: &str, threads: &str) -> String {
    let out = dir.join(format!("{name}.toml"));
    let o = bin("fofpidctl")
        .args([
            "tune",
            "--controller",
            "ob-fofpid",
            "--players",
            "10",
            "--teams",
            "2",
            "--fixtures",
            "4",
            "--seed",
            "5",
        ])
        .args([
            "--bounds",
            "signs",
            "--threads",
            threads,
            "--quiet",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    std::fs::read_to_string(&out).unwrap()
}

#[test]
fn reduced_tuning_is_reproducible_and_usable() {
    let _one_at_a_time = e2e_tests::exclusive();
    let dir_guard = tmpdir("repro");
    let dir = dir_guard.path();
    let a = tune(dir, "a", "1");
    let b = tune(dir, "b", "2");
    // Identical but for the wall time.
    let strip = |s: &str| {
        s.lines()
            .filter(|l| !l.starts_with("wall_s"))
            .collect::<Vec<_>>()
            .join("\n")
    };
    assert_eq!(strip(&a), strip(&b));
    for key in [
        "seed = 5",
        "players = 10",
        "fixtures = 4",
        "bounds = \"signs\"",
        "objective = \"tracking\"",
        "stable_evaluations",
    ] {
        assert!(a.contains(key), "gain file lacks {key}:\n{a}");
    }
    let history = std::fs::read_to_string(dir.join("a.history.csv")).unwrap();
    assert_eq!(history.lines().count(), 5, "{history}");
    // simulate accepts the file unchanged and reproduces the recorded score.
    let o = bin("fofpidctl")
        .args(["simulate", "--controller", "ob-fofpid", "--json", "--gains"])
        .arg(dir.join("a.toml"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    let score: f64 = a
        .lines()
        .find_map(|l| l.strip_prefix("score = "))
        .unwrap()
        .parse()
        .unwrap();
    match v["itse"].as_f64() {
        Some(itse) => assert_eq!(itse.to_bits(), score.to_bits(), "{itse:e} vs {score:e}"),
        None => assert!(
            score >= 1e6,
            "a divergent best must carry the penalty score, got {score}"
        ),
    }
}

/// Ctrl-C (SIGINT) stops a tuning run and still writes the best gains found so far.
#[test]
fn interrupted_tuning_keeps_the_best_so_far() {
    let _one_at_a_time = e2e_tests::exclusive();
    let dir_guard = tmpdir("int");
    let dir = dir_guard.path();
    let out = dir.join("int.toml");
    // No --quiet: with stderr not a terminal, progress comes as log lines (here JSON, as
    // every line on stderr must then be), the first after the first fixture, so the interrupt
    // lands once there is a best to keep, however slow the machine.
    let mut child = bin("fofpidctl")
        .args([
            "--log-format",
            "json",
            "tune",
            "--controller",
            "fofpd-fopid",
        ])
        .args(["--fixtures", "1000", "--out"])
        .arg(&out)
        .env_remove("RUST_LOG")
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let rx = e2e_tests::stderr_lines(&mut child);
    let deadline = Instant::now() + Duration::from_secs(60);
    let seen: u64 = loop {
        let left = deadline.saturating_duration_since(Instant::now());
        let line = match rx.recv_timeout(left) {
            Ok(l) => l,
            Err(e) => {
                let _ = child.kill();
                panic!("no progress line within 60 s ({e})");
            }
        };
        let v: Value = serde_json::from_str(&line).unwrap_or_else(|e| panic!("{e}: {line}"));
        // `fixture 1/1000  best 5.6653e2 (119 evaluations)  [00:00:00, ETA 89s]`
        let message = v["fields"]["message"].as_str().unwrap_or_default();
        let Some(rest) = message.strip_prefix("fixture ") else {
            continue;
        };
        let (n, len) = rest.split_once('/').expect("fixture N/LEN");
        assert!(len.starts_with("1000 "), "{line}");
        assert!(rest.contains(" best "), "{line}");
        break n.parse().expect("a fixture count");
    };
    assert!(seen >= 1, "the first progress line comes after a fixture");
    e2e_tests::signal(&child, 2);
    let deadline = Instant::now() + Duration::from_secs(60);
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        assert!(Instant::now() < deadline, "tune ignored SIGINT");
        std::thread::sleep(Duration::from_millis(50));
    };
    assert!(status.success(), "{status}");
    let text = std::fs::read_to_string(&out).expect("gain file written");
    let done: u64 = text
        .lines()
        .find_map(|l| l.strip_prefix("fixtures_completed = "))
        .unwrap()
        .parse()
        .unwrap();
    assert!(
        (seen..1000).contains(&done),
        "{done} fixtures kept, {seen} reported"
    );
    assert!(text.contains("interrupted early"));
}

/// `--margin-tolerance` is refused, naming the flag and what is allowed, outside its range
/// and without the delay margin and floor-ratio combination it weighs; nothing is written.
#[test]
fn margin_tolerance_is_refused_where_it_means_nothing() {
    let dir_guard = tmpdir("tol");
    let dir = dir_guard.path();
    let out = dir.join("g.toml");
    let plant = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../deploy/plants/realistic.toml"
    );
    let cases: [&[&str]; 3] = [
        &["--margin-tolerance", "0.5"],
        &["--margin-tolerance", "101"],
        &["--margin-tolerance", "3", "--plant", plant, "--seeds", "2"],
    ];
    for extra in cases {
        let o = bin("fofpidctl")
            .args([
                "tune",
                "--controller",
                "ob-fofpid",
                "--fixtures",
                "1",
                "--quiet",
            ])
            .args(extra)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{extra:?} accepted");
        assert!(
            err.contains("--margin-tolerance")
                && (err.contains("1-100") || err.contains("1 to 100")),
            "{extra:?}: {err}"
        );
        assert!(!out.exists(), "{extra:?} wrote a gain file");
    }
}

/// `--compensate-friction` writes the plant file's friction as every joint's compensation,
/// records itself, and is refused (naming the flag, writing nothing) on a file with no
/// friction.
#[test]
fn compensating_friction_writes_the_plant_files_coefficients() {
    let dir_guard = tmpdir("friction");
    let dir = dir_guard.path();
    let out = dir.join("g.toml");
    let plants = concat!(env!("CARGO_MANIFEST_DIR"), "/../deploy/plants/");
    let run = |plant: &str| {
        bin("fofpidctl")
            .args([
                "tune",
                "--controller",
                "fofpd-i",
                "--players",
                "10",
                "--teams",
                "2",
            ])
            .args([
                "--fixtures",
                "1",
                "--quiet",
                "--compensate-friction",
                "--plant",
            ])
            .arg(format!("{plants}{plant}"))
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap()
    };
    let o = run("realistic.toml");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let g = control::GainSet::load(&out, None).unwrap();
    let desc =
        hardware::PlantDesc::read_offline(std::path::Path::new(&format!("{plants}realistic.toml")))
            .unwrap();
    for (j, t) in g.gains.friction().iter().enumerate() {
        assert_eq!(t.viscous, Some(desc.friction.viscous[j]), "L{}", j + 1);
        assert_eq!(t.coulomb, Some(desc.friction.coulomb[j]), "L{}", j + 1);
    }
    let tuning = g.tuning.unwrap();
    assert_eq!(tuning["compensate_friction"].as_bool(), Some(true));
    assert!(tuning["command"]
        .as_str()
        .unwrap()
        .contains("--compensate-friction"));
    std::fs::remove_file(&out).unwrap();
    let o = run("paper.toml");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(
        err.contains("--compensate-friction") && err.contains("[friction]"),
        "{err}"
    );
    assert!(!out.exists(), "a refused run wrote a gain file");
}
