//! Helpers for the end-to-end tests in `tests/tests/`: they run the real binaries
//! (`fofpidd`, `plant-sim`, `fofpidctl`) as separate processes.

use std::path::PathBuf;
use std::process::Command;

/// Path of a workspace binary built in the same profile as the running test. Each binary's
/// own package has an integration test, which makes cargo build the binary first.
pub fn bin_path(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("current_exe");
    let dir = exe
        .parent()
        .and_then(|d| d.parent())
        .expect("target/<profile>");
    let p = dir.join(name);
    assert!(
        p.exists(),
        "{} not built; run the tests with `cargo test --workspace` (or nextest)",
        p.display()
    );
    p
}

pub fn bin(name: &str) -> Command {
    Command::new(bin_path(name))
}

use std::process::{Child, Stdio};
use std::time::{Duration, Instant};

/// A `plant-sim` and an `fofpidd` started as separate processes in a private namespace, with
/// their default settings; both are stopped (SIGTERM, then SIGKILL) when dropped.
pub struct System {
    pub namespace: String,
    children: Vec<(&'static str, Child)>,
}

impl System {
    /// Starts both and waits until `fofpidctl status` sees them.
    pub fn start(tag: &str) -> System {
        let namespace = format!("t-{tag}-{}", std::process::id());
        let mut sys = System {
            namespace: namespace.clone(),
            children: Vec::new(),
        };
        for name in ["plant-sim", "fofpidd"] {
            let child = bin(name)
                .args(["--namespace", &namespace])
                .stdin(Stdio::null())
                .stdout(Stdio::null())
                .stderr(Stdio::inherit())
                .spawn()
                .unwrap_or_else(|e| panic!("cannot start {name}: {e}"));
            sys.children.push((name, child));
        }
        let deadline = Instant::now() + Duration::from_secs(20);
        loop {
            let out = bin("fofpidctl")
                .args(["status", "--json", "--namespace", &namespace])
                .output()
                .expect("fofpidctl");
            let text = String::from_utf8_lossy(&out.stdout);
            if out.status.success() && text.contains("\"plant\":{") {
                break;
            }
            assert!(
                Instant::now() < deadline,
                "services did not come up: {}",
                String::from_utf8_lossy(&out.stderr)
            );
            std::thread::sleep(Duration::from_millis(100));
        }
        sys
    }

    /// `fofpidctl ARGS --namespace NS`.
    pub fn ctl(&self, args: &[&str]) -> std::process::Output {
        bin("fofpidctl")
            .args(args)
            .args(["--namespace", &self.namespace])
            .output()
            .expect("fofpidctl")
    }
}

impl Drop for System {
    fn drop(&mut self) {
        for (_, child) in &mut self.children {
            signal(child, 15);
        }
        let deadline = Instant::now() + Duration::from_secs(5);
        for (name, child) in &mut self.children {
            loop {
                match child.try_wait() {
                    Ok(Some(_)) => break,
                    Ok(None) if Instant::now() < deadline => {
                        std::thread::sleep(Duration::from_millis(20))
                    }
                    _ => {
                        eprintln!("{name} ignored SIGTERM; killing it");
                        let _ = child.kill();
                        let _ = child.wait();
                        break;
                    }
                }
            }
        }
    }
}

/// Sends signal `sig` (15 = SIGTERM, 2 = SIGINT) to a child process.
pub fn signal(child: &Child, sig: i32) {
    extern "C" {
        fn kill(pid: i32, sig: i32) -> i32;
    }
    // SAFETY: plain kill(2) on our own child's pid.
    unsafe { kill(child.id() as i32, sig) };
}
