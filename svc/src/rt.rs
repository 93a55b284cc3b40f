//! Real-time set-up: `mlockall` for the process, SCHED_FIFO and CPU affinity for the calling
//! thread. Each step the system refuses is reported (once, by the caller), and the process
//! runs on without it.

/// What was asked for.
#[derive(Clone, Copy, Debug, Default)]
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

/// Locks the process's memory, current and future (no page faults in the cycle).
pub fn lock_memory() -> Result<(), String> {
    // SAFETY: plain syscall with constant flags.
    if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } == 0 {
        Ok(())
    } else {
        Err(format!(
            "mlockall refused ({}): page faults may add latency",
            std::io::Error::last_os_error()
        ))
    }
}

/// Pins the calling thread to `cpu` and gives it SCHED_FIFO `priority` (0: neither
/// priority). Returns what worked and the warnings for what did not.
pub fn apply_to_thread(priority: i32, cpu: Option<usize>) -> (RtStatus, Vec<String>) {
    let mut st = RtStatus::default();
    let mut warnings = Vec::new();
    if let Some(cpu) = cpu {
        // SAFETY: `set` is a zeroed cpu_set_t, CPU_SET writes inside it; pid 0 is this thread.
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
    if priority > 0 {
        let param = libc::sched_param {
            sched_priority: priority.clamp(1, 99),
        };
        // SAFETY: valid sched_param; pid 0 is the calling thread on Linux.
        if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } == 0 {
            st.fifo = true;
        } else {
            warnings.push(format!(
                "SCHED_FIFO priority {priority} refused ({}): running with the default scheduler; expect more jitter",
                std::io::Error::last_os_error()
            ));
        }
    }
    (st, warnings)
}

/// Applies `req` to the process (memory) and the calling thread (scheduling, affinity).
pub fn apply(req: RtRequest) -> (RtStatus, Vec<String>) {
    let mut warnings = Vec::new();
    let memory_locked = if req.lock_memory {
        match lock_memory() {
            Ok(()) => true,
            Err(w) => {
                warnings.push(w);
                false
            }
        }
    } else {
        false
    };
    let (mut st, more) = apply_to_thread(req.priority, req.cpu);
    st.memory_locked = memory_locked;
    warnings.extend(more);
    (st, warnings)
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
            format!("cannot open {path} ({e}): CPU idle states may add wake-up latency")
        })?;
    // The kernel takes a binary s32 (or a hex string); the request lasts until close.
    f.write_all(&(us as i32).to_ne_bytes()).map_err(|e| {
        format!("cannot write {path} ({e}): CPU idle states may add wake-up latency")
    })?;
    Ok(CpuDmaLatency { _file: f, us })
}
