//! Who may use the services, and what the programs write.
//!
//! - Another, unprivileged user can neither run a client against the services nor publish a
//!   torque, and is told why (iceoryx2 0.10 keeps its files 0600/0750 for their owner and has
//!   no group setting; see the README's "Run it as a service").
//! - A symlink planted at any path the programs write is replaced, never followed.

use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::process::Command;

use e2e_tests::{bin, bin_path, start};

/// A system user made for this test and removed after it.
struct TempUser(String);

impl TempUser {
    fn create() -> Result<Self, String> {
        // SAFETY: geteuid has no preconditions.
        if unsafe { libc::geteuid() } != 0 {
            return Err("not root: cannot create a second user".into());
        }
        let name = format!("fofpidt{}", std::process::id() % 100_000);
        let out = Command::new("useradd")
            .args([
                "--system",
                "--no-create-home",
                "--shell",
                "/usr/sbin/nologin",
                &name,
            ])
            .output()
            .map_err(|e| format!("useradd: {e}"))?;
        if !out.status.success() {
            return Err(format!("useradd: {}", String::from_utf8_lossy(&out.stderr)));
        }
        Ok(TempUser(name))
    }

    /// `program args` as this user, with no supplementary groups.
    fn run(&self, program: &Path, args: &[&str]) -> std::process::Output {
        Command::new("setpriv")
            .args([
                &format!("--reuid={}", self.0),
                &format!("--regid={}", self.0),
                "--clear-groups",
            ])
            .arg(program)
            .args(args)
            .env("HOME", "/tmp")
            .output()
            .expect("setpriv")
    }
}

impl Drop for TempUser {
    fn drop(&mut self) {
        let _ = Command::new("userdel").arg(&self.0).output();
    }
}

/// Copies of the binaries the other user may execute (the build tree need not be open to it).
fn copies(names: &[&str]) -> (tempfile::TempDir, Vec<PathBuf>) {
    let dir = tempfile::tempdir().unwrap();
    std::fs::set_permissions(dir.path(), std::fs::Permissions::from_mode(0o755)).unwrap();
    let paths = names
        .iter()
        .map(|n| {
            let p = dir.path().join(n);
            std::fs::copy(bin_path(n), &p).unwrap();
            std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755)).unwrap();
            p
        })
        .collect();
    (dir, paths)
}

#[test]
fn another_user_can_neither_use_the_services_nor_publish_a_torque() {
    let user = match TempUser::create() {
        Ok(u) => u,
        Err(why) => {
            eprintln!(
                "SKIPPED another_user_can_neither_use_the_services_nor_publish_a_torque: {why}"
            );
            return;
        }
    };
    let sys = start("access");
    let (_dir, exe) = copies(&["fofpidctl", "publish_torque"]);
    let out = user.run(&exe[0], &["status", "--namespace", &sys.namespace]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "another user ran status: {err}");
    assert!(
        err.contains("permission denied") && err.contains("belong to user `root`"),
        "{err}"
    );
    let out = user.run(&exe[1], &[&sys.namespace]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success(),
        "another user published a torque: {}",
        String::from_utf8_lossy(&out.stdout)
    );
    assert!(err.contains("permission denied"), "{err}");
    // The services' own user is served.
    let out = e2e_tests::ctl(&sys, &["status"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Plants `path` as a symlink to a file that must stay untouched.
fn plant_symlink(dir: &Path, path: &Path) -> PathBuf {
    let victim = dir.join(format!(
        "victim-{}",
        path.file_name().unwrap().to_string_lossy()
    ));
    std::fs::write(&victim, "precious").unwrap();
    std::os::unix::fs::symlink(&victim, path).unwrap();
    victim
}

fn assert_replaced(path: &Path, victim: &Path) {
    assert_eq!(
        std::fs::read_to_string(victim).unwrap(),
        "precious",
        "{} was followed",
        path.display()
    );
    let meta = path.symlink_metadata().unwrap();
    assert!(
        meta.file_type().is_file(),
        "{} is not a regular file",
        path.display()
    );
}

#[test]
fn planted_symlinks_at_output_paths_are_not_followed() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();

    let csv = d.join("run.csv");
    let v1 = plant_symlink(d, &csv);
    let out = bin("fofpidctl")
        .args(["simulate", "--controller", "fofpd-i", "--csv"])
        .arg(&csv)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_replaced(&csv, &v1);

    let gains = d.join("tuned.toml");
    let history = d.join("tuned.history.csv");
    let (v2, v3) = (plant_symlink(d, &gains), plant_symlink(d, &history));
    let out = bin("fofpidctl")
        .args([
            "tune",
            "--controller",
            "fofpd-i",
            "--players",
            "4",
            "--teams",
            "2",
        ])
        .args(["--fixtures", "1", "--quiet", "--out"])
        .arg(&gains)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_replaced(&gains, &v2);
    assert_replaced(&history, &v3);

    let report = d.join("report");
    std::fs::create_dir_all(report.join("runs")).unwrap();
    let md = report.join("report.md");
    let v4 = plant_symlink(d, &md);
    let one_csv = report.join("runs/fofpd-i-tracking.csv");
    let v5 = plant_symlink(d, &one_csv);
    let out = bin("fofpidctl")
        .args(["report", "--gains", "paper", "--quiet", "--out"])
        .arg(&report)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_replaced(&md, &v4);
    assert_replaced(&one_csv, &v5);

    // A destination that cannot be written is refused before the work starts.
    let out = bin("fofpidctl")
        .args([
            "run",
            "--controller",
            "fofpd-i",
            "--csv",
            "/nonexistent/dir/x.csv",
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("/nonexistent/dir"),
        "{err}"
    );
    let out = bin("fofpidctl")
        .args([
            "tune",
            "--controller",
            "fofpd-i",
            "--out",
            "/nonexistent/dir/g.toml",
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("/nonexistent/dir"),
        "{err}"
    );
}
