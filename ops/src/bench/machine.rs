//! What the machine is, as far as latency goes: kernel, preemption, CPU, governor, idle states,
//! isolation, the real-time budget.

/// What the machine is, as far as latency goes.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Machine {
    pub kernel: String,
    pub kernel_version: String,
    pub preempt_rt: bool,
    /// The preemption model named in the kernel's version string.
    pub preemption: String,
    pub cpu_model: String,
    pub cpus: usize,
    pub governor: String,
    pub cpuidle: String,
    pub isolated_cpus: String,
    pub nohz_full: String,
    pub rt_runtime_us: String,
    pub kernel_command_line: String,
}

pub(super) fn read(path: &str) -> Option<String> {
    std::fs::read_to_string(path)
        .ok()
        .map(|s| s.trim().to_string())
}

pub fn machine() -> Machine {
    let version = read("/proc/sys/kernel/version").unwrap_or_default();
    let preemption = ["PREEMPT_RT", "PREEMPT_DYNAMIC", "PREEMPT_LAZY", "PREEMPT"]
        .iter()
        .find(|p| version.contains(*p))
        .map_or("none (voluntary or server)".to_string(), |p| p.to_string());
    let cpu_model = read("/proc/cpuinfo")
        .and_then(|c| {
            c.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|s| s.trim().to_string())
        })
        .unwrap_or_else(|| "?".into());
    let cpus = std::thread::available_parallelism().map_or(0, |n| n.get());
    let mut governors: Vec<String> = (0..cpus)
        .filter_map(|c| {
            read(&format!(
                "/sys/devices/system/cpu/cpu{c}/cpufreq/scaling_governor"
            ))
        })
        .collect();
    governors.dedup();
    let cpuidle = match (
        read("/sys/devices/system/cpu/cpuidle/current_driver"),
        read("/sys/devices/system/cpu/cpuidle/current_governor"),
    ) {
        (Some(d), Some(g)) => format!("{d} (governor {g})"),
        (Some(d), None) => d,
        _ => "none".into(),
    };
    let nonempty = |s: Option<String>| s.filter(|s| !s.is_empty()).unwrap_or_else(|| "none".into());
    Machine {
        kernel: read("/proc/sys/kernel/osrelease").unwrap_or_else(|| "?".into()),
        preempt_rt: read("/sys/kernel/realtime").as_deref() == Some("1")
            || version.contains("PREEMPT_RT"),
        kernel_version: version,
        preemption,
        cpu_model,
        cpus,
        governor: if governors.is_empty() {
            "n/a (no cpufreq)".into()
        } else {
            governors.join(",")
        },
        cpuidle,
        isolated_cpus: nonempty(read("/sys/devices/system/cpu/isolated")),
        nohz_full: nonempty(read("/sys/devices/system/cpu/nohz_full")),
        rt_runtime_us: read("/proc/sys/kernel/sched_rt_runtime_us").unwrap_or_else(|| "?".into()),
        kernel_command_line: read("/proc/cmdline").unwrap_or_default(),
    }
}

pub fn now_utc() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let (days, rem) = (secs / 86_400, secs % 86_400);
    // Civil date from days since 1970-01-01 (Howard Hinnant's algorithm).
    let z = days as i64 + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        rem / 60 % 60,
        rem % 60
    )
}

// ---------------------------------------------------------------- outputs
