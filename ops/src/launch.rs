//! Starting `plant-sim` and `fofpidd` as child processes in a namespace of their own, the one
//! launcher behind `demo`, the benchmark, `report --via ipc` and the end-to-end tests. The
//! children's logs go to a private directory (mode 0700, random name) that is removed when
//! all went well and kept, with its path printed, when something did not.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use crate::connection::Connection;
use crate::{OpsError, Result};

/// A command running `program` that passes on none of this process's descriptors but the
/// standard streams: every descriptor above 2 is marked close-on-exec in the child. iceoryx2
/// opens its node and service files without `O_CLOEXEC`, so a service restarted by a client
/// (the chaos soak, the fault tests) otherwise held the client's node files open for its whole
/// life (seen: a restarted fofpidd with 9 descriptors more than the first, all the client's).
/// Every program the operations start is made here.
pub fn command(program: impl AsRef<std::ffi::OsStr>) -> Command {
    use std::os::unix::process::CommandExt;
    let mut cmd = Command::new(program);
    // SAFETY: the closure runs in the child between fork and exec; it allocates nothing and
    // makes only async-signal-safe system calls (close_range, getrlimit, fcntl).
    unsafe {
        cmd.pre_exec(|| {
            let (first, last) = (3 as libc::c_uint, libc::c_uint::MAX);
            if libc::syscall(
                libc::SYS_close_range,
                first,
                last,
                libc::CLOSE_RANGE_CLOEXEC,
            ) == 0
            {
                return Ok(());
            }
            // A kernel before 5.11: each descriptor in turn, up to the open-file limit.
            let mut lim = libc::rlimit {
                rlim_cur: 0,
                rlim_max: 0,
            };
            let top = if libc::getrlimit(libc::RLIMIT_NOFILE, &mut lim) == 0 {
                lim.rlim_cur.min(1 << 20) as libc::c_int
            } else {
                1024
            };
            for fd in 3..top {
                let flags = libc::fcntl(fd, libc::F_GETFD);
                if flags >= 0 && flags & libc::FD_CLOEXEC == 0 {
                    libc::fcntl(fd, libc::F_SETFD, flags | libc::FD_CLOEXEC);
                }
            }
            Ok(())
        });
    }
    cmd
}

/// Where the children's output goes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Logs {
    /// Files in a private temporary directory.
    Private,
    /// This process's stderr (tests).
    Inherit,
}

/// What to start.
#[derive(Clone, Debug)]
pub struct SystemOptions {
    /// Namespace of the services; default `demo-PID`.
    pub namespace: Option<String>,
    /// Where the binaries are; default the directory of the running executable.
    pub bin_dir: Option<PathBuf>,
    pub daemon_args: Vec<String>,
    pub plant_args: Vec<String>,
    pub logs: Logs,
    /// How long both have to come up.
    pub ready_timeout: Duration,
    /// Deadlines of both, ms (the daemon's fresh-state deadline in periods, the plant's torque
    /// deadline); `None` keeps the services' defaults (3 periods, 3 ms).
    pub deadline_ms: Option<u64>,
    /// SCHED_FIFO priority (1-99) of both services' real-time threads (fofpidd's cycle,
    /// plant-sim's loop); `None` keeps theirs (80 for the cycle, the default scheduler for the
    /// plant).
    pub priority: Option<u8>,
}

/// How a report states [`SystemOptions::priority`].
pub fn priority_text(p: Option<u8>) -> String {
    p.map_or("the services' own priorities".to_string(), |p| {
        format!("both services at SCHED_FIFO {p}")
    })
}

/// The deadline of the systems `fofpidctl` starts for itself (`demo`, `report --via ipc`,
/// the benchmark): they show or measure the system on whatever machine they run, and a shared
/// machine's scheduling stalls (several ms, for cyclictest too) would end their runs at the
/// services' 3 ms default.
pub const PRIVATE_DEADLINE_MS: u64 = 100;

impl Default for SystemOptions {
    fn default() -> Self {
        SystemOptions {
            namespace: None,
            bin_dir: None,
            daemon_args: Vec::new(),
            plant_args: Vec::new(),
            logs: Logs::Private,
            ready_timeout: Duration::from_secs(10),
            deadline_ms: Some(PRIVATE_DEADLINE_MS),
            priority: None,
        }
    }
}

/// The two programs' names, as the launcher knows them.
pub const PLANT: &str = "plant-sim";
pub const DAEMON: &str = "fofpidd";

struct Kid {
    name: &'static str,
    child: Child,
    args: Vec<String>,
}

/// A running `plant-sim` and `fofpidd`; dropping it shuts both down (then kills them if they
/// do not stop within 3 s).
pub struct System {
    pub namespace: String,
    bin_dir: PathBuf,
    logs: Option<tempfile::TempDir>,
    kids: Vec<Kid>,
    conn: Option<Connection>,
    failed: bool,
}

/// The directory of the running executable, where `cargo build` puts the workspace binaries.
pub fn exe_dir() -> Result<PathBuf> {
    let exe = std::env::current_exe()
        .map_err(|e| OpsError::io("cannot locate", "the running executable", e))?;
    Ok(exe.parent().map(Path::to_path_buf).unwrap_or_default())
}

impl System {
    /// Starts both and waits until each answers a status command.
    pub fn start(opts: SystemOptions) -> Result<System> {
        let namespace = opts
            .namespace
            .clone()
            .unwrap_or_else(|| format!("demo-{}", std::process::id()));
        let bin_dir = match &opts.bin_dir {
            Some(d) => d.clone(),
            None => exe_dir()?,
        };
        let logs = match opts.logs {
            Logs::Private => Some(
                tempfile::Builder::new()
                    .prefix("fofpid-logs-")
                    .tempdir()
                    .map_err(|e| OpsError::io("cannot create", std::env::temp_dir(), e))?,
            ),
            Logs::Inherit => None,
        };
        let mut sys = System {
            namespace,
            bin_dir,
            logs,
            kids: Vec::new(),
            conn: None,
            failed: false,
        };
        let (mut plant_args, mut daemon_args) = (opts.plant_args.clone(), opts.daemon_args.clone());
        if let Some(ms) = opts.deadline_ms {
            let flag = |p: svc::params::Param| p.flag_name().unwrap_or_default();
            plant_args.extend([flag(svc::params::TORQUE_MS), ms.to_string()]);
            daemon_args.extend([flag(svc::params::STATE_PERIODS), ms.to_string()]);
        }
        if let Some(p) = opts.priority {
            for args in [&mut plant_args, &mut daemon_args] {
                args.extend(["--priority".to_string(), p.to_string()]);
            }
        }
        sys.spawn(PLANT, plant_args)?;
        sys.spawn(DAEMON, daemon_args)?;
        let conn = Connection::open(&sys.namespace)?;
        sys.wait_ready(&conn, opts.ready_timeout)?;
        sys.conn = Some(conn);
        Ok(sys)
    }

    /// Where a program's log is (with private logs).
    pub fn log_path(&self, name: &str) -> Option<PathBuf> {
        self.logs
            .as_ref()
            .map(|d| d.path().join(format!("{name}.log")))
    }

    fn spawn(&mut self, name: &'static str, args: Vec<String>) -> Result<()> {
        let exe = self.bin_dir.join(name);
        if !exe.exists() {
            return Err(OpsError::Launch {
                what: name.into(),
                message: format!(
                    "{} not found; build the whole workspace first: `cargo build --release`",
                    exe.display()
                ),
            });
        }
        let mut cmd = command(&exe);
        cmd.args(["--namespace", &self.namespace])
            .args(&args)
            .stdin(Stdio::null());
        match self.log_path(name) {
            Some(log) => {
                // A fresh file in our private directory: O_EXCL, nothing to follow.
                let file = std::fs::OpenOptions::new()
                    .write(true)
                    .create_new(true)
                    .open(&log)
                    .map_err(|e| OpsError::io("cannot create", &log, e))?;
                let err = file
                    .try_clone()
                    .map_err(|e| OpsError::io("cannot open", &log, e))?;
                cmd.stdout(file).stderr(err);
            }
            None => {
                cmd.stdout(Stdio::null()).stderr(Stdio::inherit());
            }
        }
        let child = cmd.spawn().map_err(|e| OpsError::Launch {
            what: name.into(),
            message: e.to_string(),
        })?;
        self.kids.push(Kid { name, child, args });
        Ok(())
    }

    fn wait_ready(&mut self, conn: &Connection, timeout: Duration) -> Result<()> {
        let deadline = Instant::now() + timeout;
        loop {
            match (conn.daemon_status(), conn.plant_status()) {
                (Ok(_), Ok(_)) => return Ok(()),
                (d, p) if Instant::now() > deadline => {
                    self.failed = true;
                    let why = d
                        .err()
                        .or(p.err())
                        .map(|e| e.to_string())
                        .unwrap_or_default();
                    return Err(OpsError::Launch {
                        what: "plant-sim and fofpidd".into(),
                        message: format!(
                            "not answering within {} s: {why}{}",
                            timeout.as_secs(),
                            self.log_hint()
                        ),
                    });
                }
                _ => std::thread::sleep(Duration::from_millis(50)),
            }
            for i in 0..self.kids.len() {
                if let Ok(Some(status)) = self.kids[i].child.try_wait() {
                    self.failed = true;
                    return Err(OpsError::Launch {
                        what: self.kids[i].name.into(),
                        message: format!("exited during start-up ({status}){}", self.log_hint()),
                    });
                }
            }
        }
    }

    fn log_hint(&self) -> String {
        match &self.logs {
            Some(d) => format!("; logs in {}", d.path().display()),
            None => String::new(),
        }
    }

    /// A connection to both.
    pub fn connection(&self) -> &Connection {
        self.conn
            .as_ref()
            .expect("a started system always has its connection")
    }

    /// The process id of `name` (`plant-sim` or `fofpidd`).
    pub fn pid(&self, name: &str) -> Option<u32> {
        self.kids
            .iter()
            .find(|k| k.name == name)
            .map(|k| k.child.id())
    }

    /// Sends `signal` (e.g. `libc::SIGKILL`) to `name`.
    pub fn signal(&self, name: &str, signal: i32) -> bool {
        match self.pid(name) {
            // SAFETY: kill(2) on the pid of our own child.
            Some(pid) => unsafe { libc::kill(pid as i32, signal) == 0 },
            None => false,
        }
    }

    /// Waits up to `timeout` for `name` to exit; its exit status if it did.
    pub fn wait_exit(&mut self, name: &str, timeout: Duration) -> Option<std::process::ExitStatus> {
        let deadline = Instant::now() + timeout;
        let kid = self.kids.iter_mut().find(|k| k.name == name)?;
        loop {
            if let Ok(Some(s)) = kid.child.try_wait() {
                return Some(s);
            }
            if Instant::now() > deadline {
                return None;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    /// Starts `name` again with its arguments, after it exited (or was killed).
    pub fn restart(&mut self, name: &str) -> Result<()> {
        let i = self
            .kids
            .iter()
            .position(|k| k.name == name)
            .ok_or_else(|| OpsError::invalid(name, "not a child of this system"))?;
        let mut kid = self.kids.remove(i);
        let _ = kid.child.kill();
        let _ = kid.child.wait();
        if let Some(log) = self.log_path(kid.name) {
            let _ = std::fs::remove_file(log);
        }
        self.spawn(kid.name, kid.args)
    }

    /// Marks the run as failed, so the logs are kept.
    pub fn keep_logs(&mut self) {
        self.failed = true;
    }
}

impl Drop for System {
    fn drop(&mut self) {
        if let Some(conn) = &self.conn {
            let _ = conn.shutdown_both();
        }
        let deadline = Instant::now() + Duration::from_secs(3);
        let mut bad = self.failed;
        for kid in &mut self.kids {
            loop {
                match kid.child.try_wait() {
                    Ok(Some(status)) => {
                        if !status.success() {
                            bad = true;
                            tracing::warn!("{} exited with {status}", kid.name);
                        }
                        break;
                    }
                    Ok(None) if Instant::now() < deadline => {
                        std::thread::sleep(Duration::from_millis(20))
                    }
                    _ => {
                        bad = true;
                        tracing::warn!("{} did not stop in time; killing it", kid.name);
                        let _ = kid.child.kill();
                        let _ = kid.child.wait();
                        break;
                    }
                }
            }
        }
        if bad {
            if let Some(dir) = self.logs.take() {
                tracing::warn!(
                    "logs of plant-sim and fofpidd kept in {}",
                    dir.keep().display()
                );
            }
        }
    }
}
