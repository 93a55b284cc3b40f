//! Helpers for the end-to-end tests in `tests/tests/`: they run the real binaries
//! (`fofpidd`, `plant-sim`, `fofpidctl`) as separate processes.

use std::path::PathBuf;
use std::process::Command;

/// Path of a workspace binary built in the same profile as the running test. Each binary's
/// own package has an integration test, which makes cargo build the binary first.
pub fn bin_path(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("current_exe");
    let dir = exe.parent().and_then(|d| d.parent()).expect("target/<profile>");
    let p = dir.join(name);
    assert!(p.exists(), "{} not built; run the tests with `cargo test --workspace` (or nextest)", p.display());
    p
}

pub fn bin(name: &str) -> Command {
    Command::new(bin_path(name))
}
