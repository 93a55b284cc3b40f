//! Real-time set-up: SCHED_FIFO, `mlockall`, CPU affinity. Each step that the system refuses
//! is reported once, loudly, and the daemon runs on without it.

/// What was asked for.
#[derive(Clone, Copy, Debug)]
pub struct RtRequest {
    /// SCHED_FIFO priority 1..=99; 0 leaves the default scheduler.
    pub priority: i32,
    pub lock_memory: bool,
    pub cpu: Option<usize>,
}

/// What is in force.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RtStatus {
    pub fifo: bool,
    pub memory_locked: bool,
    pub pinned: bool,
}

/// Applies `req` to the calling thread and process. Returns what worked and the warnings for
/// what did not.
pub fn apply(req: RtRequest) -> (RtStatus, Vec<String>) {
    let mut st = RtStatus::default();
    let mut warnings = Vec::new();
    if req.lock_memory {
        // SAFETY: plain syscall with constant flags.
        if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } == 0 {
            st.memory_locked = true;
        } else {
            warnings.push(format!(
                "mlockall refused ({}): page faults may add latency",
                std::io::Error::last_os_error()
            ));
        }
    }
    if let Some(cpu) = req.cpu {
        // SAFETY: `set` is a zeroed cpu_set_t, CPU_SET writes inside it.
        unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            libc::CPU_SET(cpu, &mut set);
            if libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) == 0 {
                st.pinned = true;
            } else {
                warnings.push(format!(
                    "cannot pin to CPU {cpu} ({})",
                    std::io::Error::last_os_error()
                ));
            }
        }
    }
    if req.priority > 0 {
        let param = libc::sched_param {
            sched_priority: req.priority.clamp(1, 99),
        };
        // SAFETY: valid sched_param for the calling thread.
        if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } == 0 {
            st.fifo = true;
        } else {
            warnings.push(format!(
                "SCHED_FIFO priority {} refused ({}): running with the default scheduler; expect more jitter",
                req.priority,
                std::io::Error::last_os_error()
            ));
        }
    }
    (st, warnings)
}
