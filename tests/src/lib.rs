//! Helpers for the end-to-end tests in `tests/tests/`: they run the real binaries
//! (`fofpidd`, `plant-sim`, `fofpidctl`) as separate processes, started by the same launcher
//! `fofpidctl demo` uses.

use std::path::PathBuf;
use std::process::{Child, Command};
use std::time::Duration;

pub use fofpidctl::launch::{Logs, System, SystemOptions, DAEMON, PLANT};

/// The directory of the workspace binaries built in the same profile as the running test.
/// Each binary's own package has an integration test, which makes cargo build it first.
pub fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("current_exe");
    exe.parent()
        .and_then(|d| d.parent())
        .expect("target/<profile>")
        .to_path_buf()
}

/// Path of a workspace binary.
pub fn bin_path(name: &str) -> PathBuf {
    let p = bin_dir().join(name);
    assert!(
        p.exists(),
        "{} not built; run the tests with `cargo test --workspace --release`",
        p.display()
    );
    p
}

pub fn bin(name: &str) -> Command {
    Command::new(bin_path(name))
}

/// Starts `plant-sim` and `fofpidd` in the namespace `t-TAG-PID`, logging to this stderr.
pub fn start(tag: &str) -> System {
    start_with(tag, SystemOptions::default())
}

/// As [`start`], with more options (daemon or plant arguments).
pub fn start_with(tag: &str, opts: SystemOptions) -> System {
    System::start(SystemOptions {
        namespace: Some(format!("t-{tag}-{}", std::process::id())),
        bin_dir: Some(bin_dir()),
        logs: Logs::Inherit,
        ready_timeout: Duration::from_secs(20),
        ..opts
    })
    .unwrap_or_else(|e| panic!("cannot start the system: {e}"))
}

/// `fofpidctl ARGS --namespace NS` against a started system.
pub fn ctl(sys: &System, args: &[&str]) -> std::process::Output {
    bin("fofpidctl")
        .args(args)
        .args(["--namespace", &sys.namespace])
        .output()
        .expect("fofpidctl")
}

/// Sends signal `sig` (e.g. `libc::SIGINT`) to a child process.
pub fn signal(child: &Child, sig: i32) {
    // SAFETY: plain kill(2) on our own child's pid.
    unsafe { libc::kill(child.id() as i32, sig) };
}
