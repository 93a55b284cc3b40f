//! Background load during every phase (stress-ng), stopped when its guard drops.

use super::*;

/// The load's process, and its scratch directory (removed when the guard drops).
pub(super) struct LoadGuard(Option<Child>, #[allow(dead_code)] Option<tempfile::TempDir>);

impl Drop for LoadGuard {
    fn drop(&mut self) {
        if let Some(c) = &mut self.0 {
            // SIGTERM lets stress-ng stop its workers; then reap it.
            // SAFETY: kill(2) on our own child's pid.
            unsafe { libc::kill(c.id() as i32, libc::SIGTERM) };
            let until = Instant::now() + Duration::from_secs(3);
            while Instant::now() < until {
                if let Ok(Some(_)) = c.try_wait() {
                    return;
                }
                std::thread::sleep(Duration::from_millis(20));
            }
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

pub(super) fn start_load(load: Load, timeout_s: u64) -> (LoadGuard, String) {
    let cpus = std::thread::available_parallelism().map_or(2, |n| n.get());
    let (args, what): (Vec<String>, String) = match load {
        Load::None => return (LoadGuard(None, None), "none".into()),
        Load::Cpu => (
            vec!["--cpu".into(), cpus.to_string()],
            format!("stress-ng --cpu {cpus}"),
        ),
        Load::Io => (
            vec![
                "--io".into(),
                cpus.to_string(),
                "--hdd".into(),
                "1".into(),
                "--hdd-bytes".into(),
                "64M".into(),
            ],
            format!("stress-ng --io {cpus} --hdd 1 --hdd-bytes 64M"),
        ),
    };
    let dir = tempfile::Builder::new()
        .prefix("fofpid-load-")
        .tempdir()
        .ok();
    let mut cmd = crate::launch::command("stress-ng");
    cmd.args(&args)
        .args(["--timeout", &format!("{timeout_s}s"), "--quiet"])
        .stdout(Stdio::null())
        .stderr(Stdio::null());
    if let Some(d) = &dir {
        cmd.args(["--temp-path", &d.path().display().to_string()]);
    }
    match cmd.spawn() {
        Ok(c) => (LoadGuard(Some(c), dir), what),
        Err(e) => {
            let note = format!(
                "none: stress-ng could not be started ({e}); install it with `apt-get install stress-ng` for --load"
            );
            tracing::warn!("{note}");
            (LoadGuard(None, None), note)
        }
    }
}

// ---------------------------------------------------------------- machine
