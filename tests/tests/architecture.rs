//! The layout's promises, checked: the control core, the arm model and the hardware models stay pure (no IPC, no
//! clock, no logging in their dependency graph or their code), and the client links no
//! process crate.

use std::path::Path;
use std::process::Command;

/// The crates `package` links in normal builds (`cargo tree -e normal`), one per line.
fn dependencies(package: &str) -> Vec<String> {
    let out = Command::new(env!("CARGO"))
        .args([
            "tree",
            "-p",
            package,
            "-e",
            "normal",
            "--prefix",
            "none",
            "--offline",
        ])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("cargo tree");
    assert!(
        out.status.success(),
        "cargo tree -p {package}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut crates: Vec<String> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter_map(|l| l.split_whitespace().next().map(str::to_string))
        .collect();
    crates.sort();
    crates.dedup();
    crates
}

const IMPURE: [&str; 7] = [
    "iceoryx2",
    "libc",
    "tracing",
    "hdrhistogram",
    "fofpid-timing",
    "shm-schema",
    "ctrlc",
];

#[test]
fn control_core_and_arm_link_nothing_impure() {
    for package in [
        "fofpid-control",
        "fofpid-arm",
        "fofpid-hardware",
        "fofpid-engine",
    ] {
        let deps = dependencies(package);
        assert!(deps.iter().any(|d| d == "nalgebra"), "{package}: {deps:?}");
        for d in &deps {
            assert!(
                !IMPURE.iter().any(|bad| d.starts_with(bad)),
                "{package} links `{d}`; the control core must stay free of IPC, clocks and logging"
            );
        }
    }
}

#[test]
fn plant_sim_links_no_controller_code() {
    let deps = dependencies("plant-sim");
    for never in ["fofpid-control", "fofpid-engine"] {
        assert!(
            !deps.iter().any(|d| d == never),
            "plant-sim links `{never}`; the hardware stand-in must not link controller code"
        );
    }
    assert!(deps.iter().any(|d| d == "fofpid-hardware"));
}

#[test]
fn client_links_no_process_crate() {
    let deps = dependencies("fofpidctl");
    for process in ["fofpidd", "plant-sim"] {
        assert!(
            !deps.iter().any(|d| d == process),
            "fofpidctl links the process crate `{process}`"
        );
    }
    assert!(deps.iter().any(|d| d == "fofpid-control"));
}

#[test]
fn control_core_and_arm_code_read_no_clock_and_log_nothing() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let forbidden = [
        "Instant",
        "SystemTime",
        "clock_gettime",
        "monotonic_ns",
        "println!",
        "eprintln!",
        "tracing::",
        "log::",
        "iceoryx2",
    ];
    let mut checked = 0;
    for dir in ["control/src", "arm/src", "hardware/src", "engine/src"] {
        for path in rust_files(&root.join(dir)) {
            let text = std::fs::read_to_string(&path).expect("source");
            // Tests may print; the code above them may not.
            let code = text.split("#[cfg(test)]").next().unwrap_or("");
            for word in forbidden {
                assert!(
                    !code.contains(word),
                    "{} uses `{word}`: the control core and the arm model stay pure",
                    path.display()
                );
            }
            checked += 1;
        }
    }
    assert!(checked >= 16, "only {checked} files found");
}

/// The `.rs` files under `dir`, recursively.
fn rust_files(dir: &Path) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir(dir).expect("source dir") {
        let path = entry.expect("entry").path();
        if path.is_dir() {
            out.extend(rust_files(&path));
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
    out
}
