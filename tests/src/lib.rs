//! Helpers for the end-to-end tests in `tests/tests/` (one binary, `e2e/`): they run the real binaries
//! (`fofpidd`, `plant-sim`, `fofpidctl`) as separate processes, started by the same launcher
//! `fofpidctl demo` uses.

use std::fs::File;
use std::os::fd::AsRawFd;
use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use std::time::Duration;

pub mod fuzzing;

pub use ops::launch::{Logs, System, SystemOptions, DAEMON, PLANT};

/// The programs the end-to-end tests run (the launcher's names for the two services).
const PROGRAMS: [&str; 3] = ["fofpidctl", DAEMON, PLANT];

/// The directory of the workspace binaries built in the same profile as the running test.
/// Each binary's own package has an integration test, which makes cargo build it first; a
/// command that selects only this package (`cargo test --release --test e2e`) does not, so
/// the first call checks each program against its sources and fails, naming the file, if
/// one is newer than the program (the test would run the program as it was before).
pub fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("current_exe");
    let dir = exe
        .parent()
        .and_then(|d| d.parent())
        .expect("target/<profile>")
        .to_path_buf();
    static CHECKED: std::sync::OnceLock<()> = std::sync::OnceLock::new();
    CHECKED.get_or_init(|| {
        for name in PROGRAMS {
            if let Some(src) = newer_source(&dir, name) {
                panic!(
                    "{} is older than {}, one of its sources: build it first \
                     (`cargo build --release`, or run `cargo test --workspace --release`)",
                    dir.join(name).display(),
                    src.display()
                );
            }
        }
    });
    dir
}

/// A source of program `name` in `dir` modified after the program was, from the list cargo
/// writes beside it (`name.d`: the target, a colon, its sources separated by spaces, a space
/// in a path written `\ `); `None` if there is none or no such list.
fn newer_source(dir: &Path, name: &str) -> Option<PathBuf> {
    let modified = |p: &Path| std::fs::metadata(p).and_then(|m| m.modified()).ok();
    let built = modified(&dir.join(name))?;
    let list = std::fs::read_to_string(dir.join(format!("{name}.d"))).ok()?;
    let (_, sources) = list.lines().next()?.split_once(": ")?;
    let mut paths = Vec::new();
    let mut path = String::new();
    let mut chars = sources.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '\\' if chars.peek() == Some(&' ') => {
                path.push(' ');
                chars.next();
            }
            ' ' => paths.extend((!path.is_empty()).then(|| std::mem::take(&mut path))),
            c => path.push(c),
        }
    }
    paths.extend((!path.is_empty()).then_some(path));
    paths
        .into_iter()
        .map(PathBuf::from)
        .find(|p| modified(p).is_some_and(|t| t > built))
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

/// A file path `name` in a fresh private directory (not a predictable shared path), the
/// directory removed with whatever is in it when this drops, even if the test fails.
pub struct ScratchFile {
    _dir: tempfile::TempDir,
    path: PathBuf,
}

impl std::ops::Deref for ScratchFile {
    type Target = std::path::Path;
    fn deref(&self) -> &std::path::Path {
        &self.path
    }
}

impl AsRef<std::path::Path> for ScratchFile {
    fn as_ref(&self) -> &std::path::Path {
        &self.path
    }
}

/// [`ScratchFile`] `name` in a new directory whose name starts with `prefix`.
pub fn scratch_file(prefix: &str, name: &str) -> ScratchFile {
    let dir = tempfile::Builder::new()
        .prefix(prefix)
        .tempdir()
        .expect("a scratch directory");
    let path = dir.path().join(name);
    ScratchFile { _dir: dir, path }
}

/// A command running `name`, with none of the test's descriptors (its iceoryx2 nodes').
pub fn bin(name: &str) -> Command {
    ops::launch::command(bin_path(name))
}

/// The machine-wide test lock (a file in the build directory, across test processes: cargo
/// and nextest alike), held until dropped. Most tests that run a system, load the machine or
/// time something take it exclusive and run alone: on a 2-core machine, parallel systems
/// starve each other and their deadlines fire (with three harness threads and most systems
/// shared, six tests' plants were late past 100 ms in one run). A test whose system runs at
/// real-time pace on little CPU and whose assertions are about what it says and records, not
/// when ([`start_sharing`]: the verdicts under injected faults, what a watcher or a recording
/// sees), takes it shared: one such test per harness thread at once (two on a 2-core
/// machine), where the end-to-end binary spent its time waiting on real time. (The chaos
/// soak, with 200 ms deadlines, runs without it: `e2e/chaos.rs`.)
pub struct TestLock(File);

impl Drop for TestLock {
    fn drop(&mut self) {
        // SAFETY: unlocking our own open file descriptor.
        unsafe { libc::flock(self.0.as_raw_fd(), libc::LOCK_UN) };
    }
}

/// Waits for the test lock alone: no other test holds it, shared or not.
pub fn exclusive() -> TestLock {
    test_lock(libc::LOCK_EX)
}

/// Waits for the test lock beside other tests that share it (none holds it alone).
pub fn shared() -> TestLock {
    test_lock(libc::LOCK_SH)
}

fn test_lock(how: libc::c_int) -> TestLock {
    let path = bin_dir().join("e2e-systems.lock");
    let f = File::options()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    // SAFETY: flock on a descriptor we own; blocks until the lock can be had that way.
    let rc = unsafe { libc::flock(f.as_raw_fd(), how) };
    assert_eq!(rc, 0, "flock {}", path.display());
    TestLock(f)
}

/// A started system that holds the test lock while it runs.
pub struct TestSystem {
    pub sys: System,
    _lock: TestLock,
}

impl std::ops::Deref for TestSystem {
    type Target = System;
    fn deref(&self) -> &System {
        &self.sys
    }
}

impl std::ops::DerefMut for TestSystem {
    fn deref_mut(&mut self) -> &mut System {
        &mut self.sys
    }
}

/// Starts `plant-sim` and `fofpidd` in the namespace `t-TAG-PID`, logging to this stderr, with
/// the deadlines of the systems fofpidctl starts for itself (runs that must be VALID on a
/// shared machine), holding the test lock alone ([`TestLock`]).
pub fn start(tag: &str) -> TestSystem {
    start_with(tag, SystemOptions::default())
}

/// As [`start`], with more options (daemon or plant arguments, deadlines).
pub fn start_with(tag: &str, opts: SystemOptions) -> TestSystem {
    start_holding(exclusive(), tag, opts)
}

/// As [`start`], holding the test lock shared: for a test whose runs are at real-time pace
/// (free, or lockstep `--pace realtime`) and whose assertions are not about time.
pub fn start_sharing(tag: &str) -> TestSystem {
    start_sharing_with(tag, SystemOptions::default())
}

/// As [`start_sharing`], with more options.
pub fn start_sharing_with(tag: &str, opts: SystemOptions) -> TestSystem {
    start_holding(shared(), tag, opts)
}

fn start_holding(lock: TestLock, tag: &str, opts: SystemOptions) -> TestSystem {
    let sys = System::start(SystemOptions {
        namespace: Some(format!("t-{tag}-{}", std::process::id())),
        bin_dir: Some(bin_dir()),
        logs: Logs::Inherit,
        ready_timeout: Duration::from_secs(20),
        ..opts
    })
    .unwrap_or_else(|e| panic!("cannot start the system: {e}"));
    TestSystem { sys, _lock: lock }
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

/// Waits until a line of `child`'s stderr (piped) contains `text`, at most `timeout`, and
/// passes every line on to this process's stderr, in the background until the child ends (so
/// that it never blocks on a full pipe). Panics, naming `text`, if no such line comes.
pub fn wait_for_stderr_line(child: &mut Child, text: &str, timeout: Duration) {
    use std::io::BufRead;
    let stderr = child.stderr.take().expect("the child's stderr piped");
    let (tx, rx) = std::sync::mpsc::channel();
    let wanted = text.to_string();
    std::thread::spawn(move || {
        let mut told = false;
        for line in std::io::BufReader::new(stderr)
            .lines()
            .map_while(Result::ok)
        {
            eprintln!("{line}");
            if !told && line.contains(&wanted) {
                told = tx.send(()).is_ok();
            }
        }
    });
    rx.recv_timeout(timeout).unwrap_or_else(|e| {
        panic!("no line with `{text}` on the child's stderr ({e:?} after at most {timeout:?})")
    });
}

/// Every line of `child`'s stderr (piped), in order, read by a background thread until the
/// child ends (so that it never blocks on a full pipe, whether or not the lines are taken):
/// take them with `recv_timeout`, which gives each wait its deadline.
pub fn stderr_lines(child: &mut Child) -> std::sync::mpsc::Receiver<String> {
    use std::io::BufRead;
    let stderr = child.stderr.take().expect("the child's stderr piped");
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in std::io::BufReader::new(stderr)
            .lines()
            .map_while(Result::ok)
        {
            let _ = tx.send(line);
        }
    });
    rx
}

/// Waits until `f` holds, polling every 5 ms, for at most `limit`.
pub fn wait_for(limit: Duration, mut f: impl FnMut() -> bool) -> bool {
    let deadline = std::time::Instant::now() + limit;
    while std::time::Instant::now() < deadline {
        if f() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    false
}

/// Waits for the run that `client` started to be under way: the daemon running and 200
/// cycles done, within 10 s. If it never is, says why: the client's exit and stderr if it
/// ended, else the daemon's last status.
pub fn wait_running(sys: &System, client: &mut Child) {
    use shm_schema::DaemonState;
    let start = sys.connection().daemon_status().map_or(0, |r| r.cycles);
    let started = wait_for(Duration::from_secs(10), || {
        sys.connection()
            .daemon_status()
            .is_ok_and(|r| r.state() == Ok(DaemonState::Running) && r.cycles > start + 200)
    });
    if started {
        return;
    }
    let why = match client.try_wait() {
        Ok(Some(status)) => {
            let mut err = String::new();
            if let Some(mut e) = client.stderr.take() {
                let _ = std::io::Read::read_to_string(&mut e, &mut err);
            }
            format!("the client ended ({status}): {err}")
        }
        _ => match sys.connection().daemon_status() {
            Ok(r) => format!(
                "the client is still running; the daemon is {:?} after {} cycles (from {start}): {}",
                r.state(),
                r.cycles,
                r.message()
            ),
            Err(e) => format!("the client is still running; no daemon status: {e}"),
        },
    };
    panic!("the run did not start within 10 s: {why}");
}

#[cfg(test)]
mod tests {
    use super::newer_source;
    use std::fs::File;
    use std::time::{Duration, SystemTime};

    /// A program is stale once one of the sources its `.d` list names (a space in a path
    /// escaped) is newer than it, and fresh while none is.
    #[test]
    fn a_source_newer_than_its_program_is_found() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let at = |name: &str, secs: u64| {
            let f = File::create(d.join(name)).unwrap();
            f.set_modified(SystemTime::UNIX_EPOCH + Duration::from_secs(secs))
                .unwrap();
        };
        at("a.rs", 1_000);
        at("b c.rs", 1_000);
        at("prog", 2_000);
        let list = format!(
            "{}: {} {}\n",
            d.join("prog").display(),
            d.join("a.rs").display(),
            d.join("b c.rs").display().to_string().replace(' ', "\\ ")
        );
        std::fs::write(d.join("prog.d"), list).unwrap();
        assert_eq!(newer_source(d, "prog"), None);
        at("b c.rs", 3_000);
        assert_eq!(newer_source(d, "prog"), Some(d.join("b c.rs")));
        assert_eq!(newer_source(d, "missing"), None);
    }
}
