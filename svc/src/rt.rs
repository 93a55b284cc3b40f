//! Real-time set-up: `mlockall` for the process, SCHED_FIFO and CPU affinity for the calling
//! thread, and a read-back of what is in force afterwards. What the services report (banner,
//! `status`, systemd's STATUS line, the log) is the read-back, never the request: under a
//! unit with `CPUSchedulingPriority=50` whose `LimitRTPRIO=` systemd could not apply, a
//! refused `sched_setscheduler(FIFO, 80)` leaves the thread at FIFO 50, and that is what is
//! said, with the limit that refused 80.

use std::io;

/// What was asked for.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RtRequest {
    /// SCHED_FIFO priority 1..=99; 0 leaves the scheduler as it is.
    pub priority: i32,
    pub lock_memory: bool,
    pub cpu: Option<usize>,
}

/// What the calls returned (`None`: not asked).
#[derive(Debug, Default)]
pub struct Applied {
    pub lock: Option<Result<(), io::Error>>,
    pub fifo: Option<Result<(), io::Error>>,
    pub pin: Option<Result<(), io::Error>>,
    /// The thread the scheduling calls were made on.
    pub tid: i32,
}

/// The calling thread's kernel id.
pub fn gettid() -> i32 {
    // SAFETY: gettid has no preconditions.
    unsafe { libc::gettid() }
}

fn check(rc: libc::c_int) -> Result<(), io::Error> {
    if rc == 0 {
        Ok(())
    } else {
        Err(io::Error::last_os_error())
    }
}

/// Locks the process's memory, current and future (no page faults in the cycle).
pub fn lock_memory() -> Result<(), io::Error> {
    // SAFETY: plain syscall with constant flags.
    check(unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) })
}

/// Gives thread `tid` of this process (0: the calling thread) SCHED_FIFO `priority` (1-99).
pub fn set_fifo(tid: i32, priority: i32) -> Result<(), io::Error> {
    let param = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: valid sched_param; pid 0 is the calling thread on Linux.
    check(unsafe { libc::sched_setscheduler(tid, libc::SCHED_FIFO, &param) })
}

/// Pins the calling thread to `cpu` and gives it SCHED_FIFO `priority` (0: no priority
/// change).
pub fn apply_to_thread(priority: i32, cpu: Option<usize>) -> Applied {
    let pin = cpu.map(|cpu| {
        // SAFETY: `set` is a zeroed cpu_set_t, CPU_SET writes inside it; pid 0 is this thread.
        unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            libc::CPU_SET(cpu, &mut set);
            check(libc::sched_setaffinity(
                0,
                std::mem::size_of::<libc::cpu_set_t>(),
                &set,
            ))
        }
    });
    let fifo = (priority > 0).then(|| set_fifo(0, priority.clamp(1, 99)));
    Applied {
        lock: None,
        fifo,
        pin,
        tid: gettid(),
    }
}

/// [`apply_to_thread`], then what of it is not in force, read back, with the reasons (for
/// helper threads that only warn).
pub fn apply_to_thread_problems(priority: i32, cpu: Option<usize>) -> Vec<String> {
    let req = RtRequest {
        priority,
        lock_memory: false,
        cpu,
    };
    Readback::read(req, &apply_to_thread(priority, cpu), None, None).problems()
}

/// Applies `req` to the process (memory) and the calling thread (scheduling, affinity).
pub fn apply(req: RtRequest) -> Applied {
    let lock = req.lock_memory.then(lock_memory);
    Applied {
        lock,
        ..apply_to_thread(req.priority, req.cpu)
    }
}

/// A thread's scheduling as the kernel reports it.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct ThreadSched {
    pub tid: i32,
    pub name: String,
    /// `SCHED_*` (0 other, 1 fifo, 2 rr, 3 batch, 5 idle, 6 deadline); -1 if unreadable.
    pub policy: i32,
    pub priority: i32,
}

impl ThreadSched {
    /// Reads thread `tid` of this process.
    pub fn read(tid: i32) -> ThreadSched {
        // SAFETY: both calls only read the scheduling of `tid` into `param`.
        let policy = unsafe { libc::sched_getscheduler(tid) };
        let mut param = libc::sched_param { sched_priority: 0 };
        let priority = if unsafe { libc::sched_getparam(tid, &mut param) } == 0 {
            param.sched_priority
        } else {
            0
        };
        let name = std::fs::read_to_string(format!("/proc/self/task/{tid}/comm"))
            .map(|s| s.trim_end().to_string())
            .unwrap_or_default();
        ThreadSched {
            tid,
            name,
            policy,
            priority,
        }
    }

    pub fn is_realtime(&self) -> bool {
        matches!(self.policy, libc::SCHED_FIFO | libc::SCHED_RR)
    }

    /// `SCHED_FIFO 50`, `SCHED_OTHER`.
    pub fn describe(&self) -> String {
        let name = policy_name(self.policy);
        if self.is_realtime() {
            format!("{name} {}", self.priority)
        } else {
            name.to_string()
        }
    }
}

/// The kernel's name of a scheduling policy.
pub fn policy_name(policy: i32) -> &'static str {
    match policy {
        libc::SCHED_OTHER => "SCHED_OTHER",
        libc::SCHED_FIFO => "SCHED_FIFO",
        libc::SCHED_RR => "SCHED_RR",
        libc::SCHED_BATCH => "SCHED_BATCH",
        libc::SCHED_IDLE => "SCHED_IDLE",
        6 => "SCHED_DEADLINE",
        _ => "unknown policy",
    }
}

/// Every thread of this process, by `/proc/self/task`.
pub fn process_threads() -> Vec<ThreadSched> {
    let mut tids: Vec<i32> = std::fs::read_dir("/proc/self/task")
        .map(|d| {
            d.filter_map(|e| e.ok()?.file_name().to_str()?.parse().ok())
                .collect()
        })
        .unwrap_or_default();
    tids.sort_unstable();
    tids.into_iter().map(ThreadSched::read).collect()
}

/// The limits and capabilities that decide what real-time set-up an unprivileged process may
/// do (`sched(7)`, `mlock(2)`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Limits {
    /// `RLIMIT_RTPRIO` (soft); `u64::MAX` is unlimited.
    pub rtprio: u64,
    /// `RLIMIT_MEMLOCK` (soft), bytes; `u64::MAX` is unlimited.
    pub memlock: u64,
    pub cap_sys_nice: bool,
    pub cap_ipc_lock: bool,
}

impl Limits {
    pub fn read() -> Limits {
        let soft = |res| {
            let mut r = libc::rlimit {
                rlim_cur: 0,
                rlim_max: 0,
            };
            // SAFETY: getrlimit writes into `r`.
            if unsafe { libc::getrlimit(res, &mut r) } == 0 {
                if r.rlim_cur == libc::RLIM_INFINITY {
                    u64::MAX
                } else {
                    r.rlim_cur
                }
            } else {
                0
            }
        };
        let caps = proc_status_field("CapEff:")
            .and_then(|v| u64::from_str_radix(&v, 16).ok())
            .unwrap_or(0);
        Limits {
            rtprio: soft(libc::RLIMIT_RTPRIO),
            memlock: soft(libc::RLIMIT_MEMLOCK),
            // capability(7): CAP_IPC_LOCK 14, CAP_SYS_NICE 23.
            cap_sys_nice: caps & (1 << 23) != 0,
            cap_ipc_lock: caps & (1 << 14) != 0,
        }
    }

    fn rtprio_text(&self) -> String {
        limit_text(self.rtprio, |v| v.to_string())
    }

    fn memlock_text(&self) -> String {
        limit_text(self.memlock, |v| {
            if v >= 1 << 20 {
                format!("{} MiB", v >> 20)
            } else {
                format!("{} KiB", v >> 10)
            }
        })
    }
}

fn limit_text(v: u64, f: impl Fn(u64) -> String) -> String {
    if v == u64::MAX {
        "unlimited".into()
    } else {
        f(v)
    }
}

/// A `/proc/self/status` value (the text after the key, trimmed).
fn proc_status_field(key: &str) -> Option<String> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    s.lines()
        .find_map(|l| l.strip_prefix(key))
        .map(|v| v.trim().to_string())
}

/// Locked memory of this process (`VmLck`), KiB.
pub fn locked_kib() -> u64 {
    proc_status_field("VmLck:")
        .and_then(|v| v.split_whitespace().next()?.parse().ok())
        .unwrap_or(0)
}

/// The CPUs thread `tid` may run on (the first 1024).
pub fn affinity(tid: i32) -> Vec<usize> {
    // SAFETY: sched_getaffinity writes into the zeroed set; CPU_ISSET reads inside it.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        if libc::sched_getaffinity(tid, std::mem::size_of::<libc::cpu_set_t>(), &mut set) != 0 {
            return Vec::new();
        }
        (0..libc::CPU_SETSIZE as usize)
            .filter(|&c| libc::CPU_ISSET(c, &set))
            .collect()
    }
}

/// `0-3,6`.
pub fn cpu_list(cpus: &[usize]) -> String {
    let mut out = Vec::new();
    let mut i = 0;
    while i < cpus.len() {
        let start = cpus[i];
        while i + 1 < cpus.len() && cpus[i + 1] == cpus[i] + 1 {
            i += 1;
        }
        out.push(if cpus[i] == start {
            start.to_string()
        } else {
            format!("{start}-{}", cpus[i])
        });
        i += 1;
    }
    if out.is_empty() {
        "?".into()
    } else {
        out.join(",")
    }
}

/// What real-time set-up is in force, read back from the kernel after set-up.
#[derive(Clone, Debug, Default)]
pub struct Readback {
    pub requested: RtRequest,
    /// `/dev/cpu_dma_latency`: the µs asked for, if any.
    pub dma_requested: Option<u32>,
    /// The thread that runs the loop (the daemon's cycle thread, plant-sim's main thread).
    pub loop_thread: ThreadSched,
    /// Every thread of the process.
    pub threads: Vec<ThreadSched>,
    /// mlockall(MCL_CURRENT | MCL_FUTURE) succeeded.
    pub memory_locked: bool,
    pub locked_kib: u64,
    /// The CPUs the loop thread may run on.
    pub affinity: Vec<usize>,
    /// `/dev/cpu_dma_latency` held at this many µs.
    pub dma_held: Option<u32>,
    pub limits: Limits,
    /// What each refused call said (errno text), for the reasons.
    lock_error: Option<String>,
    fifo_error: Option<String>,
    pin_error: Option<String>,
    dma_error: Option<String>,
}

impl Readback {
    /// Reads back what is in force after `applied` (from `requested`); `dma` is the result of
    /// [`hold_cpu_dma_latency`] if it was asked for.
    pub fn read(
        requested: RtRequest,
        applied: &Applied,
        dma_requested: Option<u32>,
        dma: Option<&Result<CpuDmaLatency, String>>,
    ) -> Readback {
        let err = |r: &Option<Result<(), io::Error>>| match r {
            Some(Err(e)) => Some(e.to_string()),
            _ => None,
        };
        let locked_kib = locked_kib();
        Readback {
            requested,
            dma_requested,
            loop_thread: ThreadSched::read(applied.tid),
            threads: process_threads(),
            memory_locked: matches!(applied.lock, Some(Ok(()))) && locked_kib > 0,
            locked_kib,
            affinity: affinity(applied.tid),
            dma_held: dma.and_then(|d| d.as_ref().ok().map(|g| g.us)),
            limits: Limits::read(),
            lock_error: err(&applied.lock),
            fifo_error: err(&applied.fifo),
            pin_error: err(&applied.pin),
            dma_error: dma.and_then(|d| d.as_ref().err().cloned()),
        }
    }

    /// Whether the loop thread runs at the priority asked for (or none was asked).
    pub fn priority_ok(&self) -> bool {
        self.requested.priority == 0
            || (self.loop_thread.policy == libc::SCHED_FIFO
                && self.loop_thread.priority == self.requested.priority)
    }

    /// Whether everything asked for is in force.
    pub fn complete(&self) -> bool {
        self.priority_ok()
            && (!self.requested.lock_memory || self.memory_locked)
            && self.pin_error.is_none()
            && self.dma_requested.is_none() == self.dma_held.is_none()
    }

    /// One line: what is in force. `loop_name` names the loop thread (`cycle thread`).
    pub fn summary(&self, loop_name: &str) -> String {
        let mut s = format!("{loop_name} {}", self.loop_thread.describe());
        if self.requested.priority > 0 && !self.priority_ok() {
            s += &format!(" (asked SCHED_FIFO {})", self.requested.priority);
        }
        let others: Vec<String> = self
            .threads
            .iter()
            .filter(|t| t.tid != self.loop_thread.tid)
            .map(ThreadSched::describe)
            .collect();
        if !others.is_empty() {
            let mut kinds = others.clone();
            kinds.sort();
            kinds.dedup();
            s += &format!(", {} other thread(s) {}", others.len(), kinds.join("/"));
        }
        s += &if self.memory_locked {
            format!(", memory locked ({} KiB)", self.locked_kib)
        } else if self.requested.lock_memory {
            ", memory NOT locked".to_string()
        } else {
            ", memory not locked (not asked)".to_string()
        };
        s += &format!(", CPUs {}", cpu_list(&self.affinity));
        s += &match (self.dma_held, self.dma_requested) {
            (Some(us), _) => format!(", cpu_dma_latency {us} µs held"),
            (None, Some(_)) => ", cpu_dma_latency NOT held".to_string(),
            (None, None) => ", cpu_dma_latency off".to_string(),
        };
        s
    }

    /// Each part of the request that is not in force, with the limit or error that refused it.
    pub fn problems(&self) -> Vec<String> {
        let l = &self.limits;
        let mut out = Vec::new();
        if !self.priority_ok() {
            let asked = self.requested.priority;
            let now = &self.loop_thread;
            let got = if now.is_realtime() {
                format!(
                    "it runs at {} instead (inherited: the unit's CPUSchedulingPriority= or the parent's)",
                    now.describe()
                )
            } else {
                format!("it runs at {}: expect more jitter", now.describe())
            };
            let why = if !l.cap_sys_nice && l.rtprio < asked as u64 {
                format!(
                    "RLIMIT_RTPRIO is {} and the process lacks CAP_SYS_NICE (a unit's LimitRTPRIO={asked} or more lifts it; systemd cannot apply it where it lacks CAP_SYS_RESOURCE, as in many containers)",
                    l.rtprio_text()
                )
            } else {
                format!(
                    "refused ({}) although RLIMIT_RTPRIO is {}: the cgroup may grant no real-time runtime (cpu.rt_runtime_us)",
                    self.fifo_error.as_deref().unwrap_or("no error returned"),
                    l.rtprio_text()
                )
            };
            out.push(format!("SCHED_FIFO {asked} not in force: {why}; {got}"));
        }
        if self.requested.lock_memory && !self.memory_locked {
            let why = match &self.lock_error {
                Some(e) if !l.cap_ipc_lock && l.memlock != u64::MAX => format!(
                    "mlockall refused ({e}): RLIMIT_MEMLOCK is {} and the process lacks CAP_IPC_LOCK (a unit's LimitMEMLOCK=infinity lifts it, where systemd may raise limits)",
                    l.memlock_text()
                ),
                Some(e) => format!("mlockall refused ({e}), RLIMIT_MEMLOCK {}", l.memlock_text()),
                None => "mlockall returned but nothing is locked (VmLck 0)".to_string(),
            };
            out.push(format!(
                "memory not locked: {why}; page faults may add latency"
            ));
        }
        if let (Some(cpu), Some(e)) = (self.requested.cpu, &self.pin_error) {
            out.push(format!(
                "not pinned to CPU {cpu} ({e}); runs on CPUs {}",
                cpu_list(&self.affinity)
            ));
        }
        if let Some(e) = &self.dma_error {
            out.push(e.clone());
        }
        out
    }
}

impl Readback {
    /// The wire form, for `status` replies.
    pub fn to_wire(&self, loop_name: &str) -> shm_schema::RtState {
        let mut w = shm_schema::RtState {
            known: 1,
            policy: self.loop_thread.policy,
            priority: self.loop_thread.priority,
            requested_priority: self.requested.priority,
            lock_requested: self.requested.lock_memory as u32,
            memory_locked: self.memory_locked as u32,
            locked_kib: self.locked_kib,
            affinity: self
                .affinity
                .iter()
                .filter(|&&c| c < 64)
                .fold(0, |m, &c| m | 1 << c),
            dma_latency_us: self.dma_held.map_or(-1, |us| us as i32),
            complete: self.complete() as u32,
            rlimit_rtprio: self.limits.rtprio,
            rlimit_memlock: self.limits.memlock,
            caps: self.limits.cap_sys_nice as u32 | (self.limits.cap_ipc_lock as u32) << 1,
            threads: self.threads.len() as u32,
            ..Default::default()
        };
        shm_schema::set_message(&mut w.summary, &self.summary(loop_name));
        shm_schema::set_message(&mut w.problems, &self.problems().join("\n"));
        w
    }
}

/// Logs each part of the request that is not in force as a warning, once, at start (so that
/// `journalctl -p warning` shows a degraded set-up), and the threads one by one at debug.
pub fn log_readback(rb: &Readback, loop_name: &str) {
    for p in rb.problems() {
        tracing::warn!(rt_degraded = true, "real-time set-up: {p}");
    }
    for t in &rb.threads {
        let role = if t.tid == rb.loop_thread.tid {
            loop_name
        } else {
            "thread"
        };
        tracing::debug!("{role} {} `{}`: {}", t.tid, t.name, t.describe());
    }
}

/// A held PM QoS request on `/dev/cpu_dma_latency`: while it is open, the kernel keeps every
/// CPU out of idle states whose exit latency exceeds the requested value. cyclictest does the
/// same by default; without it a sleeping cycle thread on a VM wakes through the hypervisor
/// (haltpoll's halt state) and its wake-up median here was 46 µs instead of 20 µs (cyclictest
/// with and without `--laptop`, 5000 cycles each, the same run).
#[derive(Debug)]
pub struct CpuDmaLatency {
    _file: std::fs::File,
    pub us: u32,
}

/// Requests at most `us` µs of CPU wake-up latency for as long as the guard lives.
pub fn hold_cpu_dma_latency(us: u32) -> Result<CpuDmaLatency, String> {
    use std::io::Write;
    let path = "/dev/cpu_dma_latency";
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .open(path)
        .map_err(|e| {
            format!("cpu_dma_latency not held: cannot open {path} ({e}): CPU idle states may add wake-up latency")
        })?;
    // The kernel takes a binary s32 (or a hex string); the request lasts until close.
    f.write_all(&(us as i32).to_ne_bytes()).map_err(|e| {
        format!("cpu_dma_latency not held: cannot write {path} ({e}): CPU idle states may add wake-up latency")
    })?;
    Ok(CpuDmaLatency { _file: f, us })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cpu_lists_are_ranges() {
        assert_eq!(cpu_list(&[0, 1, 2, 3, 6, 8, 9]), "0-3,6,8-9");
        assert_eq!(cpu_list(&[1]), "1");
        assert_eq!(cpu_list(&[]), "?");
    }

    /// The read-back sees this thread as the kernel has it, and a priority that was not
    /// granted is a problem that names the limit.
    #[test]
    fn readback_matches_the_kernel() {
        let applied = apply_to_thread(0, None);
        let rb = Readback::read(RtRequest::default(), &applied, None, None);
        assert_eq!(rb.loop_thread.tid, gettid());
        assert!(rb.threads.iter().any(|t| t.tid == gettid()));
        assert!(rb.complete(), "{:?}", rb.problems());
        // Asked for a priority this thread does not have (none was set): a problem.
        let mut asked = rb.clone();
        asked.requested.priority = 99;
        if asked.loop_thread.priority != 99 {
            let p = asked.problems();
            assert_eq!(p.len(), 1, "{p:?}");
            assert!(p[0].contains("SCHED_FIFO 99 not in force"), "{p:?}");
            assert!(p[0].contains("RLIMIT_RTPRIO"), "{p:?}");
        }
    }
}
