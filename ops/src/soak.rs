//! `fofpidctl soak`: N minutes at 1 kHz in free coupling against a system of its own (the
//! daemon pinned to CPU 1), optionally with `stress-ng` loading the other core, run after run
//! until the time is up. It reports what a long-running service must not accumulate:
//! overruns, faults (a fault ends a run; the next starts at once), telemetry gaps, the timing
//! percentiles over all runs, and the memory (RSS) of both processes at start and end.

use std::process::{Child, Stdio};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use arm::ScenarioId;
use control::{ControlOptions, GainSet};
use shm_schema::{Pace, SyncMode};
use timing::TimingHistogram;

use crate::collect::Percentiles;
use crate::ipc::{self, RunSettings};
use crate::launch::{System, SystemOptions, DAEMON, PLANT};
use crate::Result;

/// What to soak.
#[derive(Clone, Debug)]
pub struct SoakRequest {
    pub minutes: u64,
    pub gains: GainSet,
    /// Load the other core with `stress-ng --cpu 1`.
    pub stress: bool,
    /// Deadlines of the services, ms; `None` keeps their defaults (3).
    pub deadline_ms: Option<u64>,
    /// SCHED_FIFO priority of both services; `None` keeps theirs.
    pub priority: Option<u8>,
}

/// One fault or early end, as the run reported it.
#[derive(Clone, Debug, serde::Serialize)]
pub struct SoakFault {
    pub after_s: f64,
    pub problem: String,
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct SoakReport {
    pub minutes: u64,
    pub controller: String,
    pub gains: String,
    pub deadline_ms: Option<u64>,
    /// Both services' SCHED_FIFO priority, if the soak set it.
    pub priority: Option<u8>,
    /// `stress-ng` on the other core: "on", "off", or why it could not run.
    pub stress: String,
    pub runs: u64,
    pub ticks: u64,
    pub overruns: u64,
    pub missing_samples: u64,
    pub late_commands: u64,
    pub faults: Vec<SoakFault>,
    pub wake_latency: Percentiles,
    pub compute: Percentiles,
    pub state_age: Percentiles,
    pub rss_kib_start: [u64; 2],
    pub rss_kib_end: [u64; 2],
    pub wall_s: f64,
}

/// VmRSS of a process, KiB (0 when it cannot be read).
pub fn rss_kib(pid: u32) -> u64 {
    std::fs::read_to_string(format!("/proc/{pid}/status"))
        .ok()
        .and_then(|s| {
            s.lines()
                .find_map(|l| l.strip_prefix("VmRSS:"))
                .and_then(|v| v.split_whitespace().next()?.parse().ok())
        })
        .unwrap_or(0)
}

fn start_stress(seconds: u64) -> std::result::Result<Child, String> {
    crate::launch::command("stress-ng")
        .args(["--cpu", "1", "--taskset", "0", "--timeout"])
        .arg(format!("{seconds}s"))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .map_err(|e| {
            format!(
                "not run: stress-ng unavailable ({e}); install it with `apt-get install stress-ng`"
            )
        })
}

/// Runs the soak; `progress` gets the seconds done after each second.
pub fn soak(
    req: &SoakRequest,
    stop: &AtomicBool,
    progress: impl Fn(u64) + Sync,
) -> Result<SoakReport> {
    let total = Duration::from_secs(req.minutes * 60);
    let sys = System::start(SystemOptions {
        daemon_args: vec!["--cpu".into(), "1".into()],
        deadline_ms: req.deadline_ms,
        priority: req.priority,
        ..SystemOptions::default()
    })?;
    let pids = [sys.pid(DAEMON).unwrap_or(0), sys.pid(PLANT).unwrap_or(0)];
    let mut stress_child = None;
    let stress = if req.stress {
        match start_stress(total.as_secs() + 5) {
            Ok(c) => {
                stress_child = Some(c);
                "on (stress-ng --cpu 1 on CPU 0)".to_string()
            }
            Err(why) => why,
        }
    } else {
        "off".to_string()
    };
    let started = Instant::now();
    let mut hist: [TimingHistogram; 4] = std::array::from_fn(|_| TimingHistogram::new());
    let (mut runs, mut ticks, mut overruns, mut missing, mut late) = (0u64, 0u64, 0u64, 0u64, 0u64);
    let mut faults = Vec::new();
    let rss_start = [AtomicU64::new(0), AtomicU64::new(0)];
    let done = AtomicBool::new(false);
    let result = std::thread::scope(|s| {
        s.spawn(|| {
            while !done.load(Ordering::Relaxed) {
                let t = started.elapsed();
                progress(t.as_secs().min(total.as_secs()));
                // Memory once the services are warm: two seconds into the first run.
                if t > Duration::from_secs(2) && rss_start[0].load(Ordering::Relaxed) == 0 {
                    for (a, pid) in rss_start.iter().zip(pids) {
                        a.store(rss_kib(pid), Ordering::Relaxed);
                    }
                }
                std::thread::sleep(Duration::from_millis(500));
            }
        });
        let out = (|| -> Result<()> {
            while started.elapsed() + Duration::from_secs(1) < total
                && !stop.load(Ordering::Relaxed)
            {
                let left = total.saturating_sub(started.elapsed());
                let mut scenario = ScenarioId::Tracking.scenario();
                scenario.ticks = left.as_millis() as u64;
                let settings = RunSettings {
                    sync: SyncMode::Free,
                    pace: Pace::Realtime,
                    control: ControlOptions::default(),
                    plant_path: [0; shm_schema::PLANT_PATH_LEN],
                    switch: None,
                };
                let run = ipc::run(
                    sys.connection(),
                    &req.gains.gains,
                    &scenario,
                    settings,
                    false,
                    stop,
                )?;
                account(
                    &run,
                    &mut hist,
                    &mut runs,
                    &mut ticks,
                    &mut overruns,
                    &mut missing,
                    &mut late,
                    &mut faults,
                    started,
                );
            }
            Ok(())
        })();
        done.store(true, Ordering::Relaxed);
        out
    });
    let rss_end = [rss_kib(pids[0]), rss_kib(pids[1])];
    if let Some(mut c) = stress_child {
        let _ = c.kill();
        let _ = c.wait();
    }
    result?;
    Ok(SoakReport {
        minutes: req.minutes,
        controller: req.gains.controller().to_string(),
        gains: req.gains.origin.clone(),
        deadline_ms: req.deadline_ms,
        priority: req.priority,
        stress,
        runs,
        ticks,
        overruns,
        missing_samples: missing,
        late_commands: late,
        faults,
        wake_latency: hist[shm_schema::figure::WAKE_LATENCY].summary().into(),
        compute: hist[shm_schema::figure::COMPUTE].summary().into(),
        state_age: hist[shm_schema::figure::STATE_AGE].summary().into(),
        rss_kib_start: [
            rss_start[0].load(Ordering::Relaxed),
            rss_start[1].load(Ordering::Relaxed),
        ],
        rss_kib_end: rss_end,
        wall_s: started.elapsed().as_secs_f64(),
    })
}

#[allow(clippy::too_many_arguments)]
fn account(
    run: &crate::collect::IpcRun,
    hist: &mut [TimingHistogram; 4],
    runs: &mut u64,
    ticks: &mut u64,
    overruns: &mut u64,
    missing: &mut u64,
    late: &mut u64,
    faults: &mut Vec<SoakFault>,
    started: Instant,
) {
    *runs += 1;
    *ticks += run.metrics.samples;
    *overruns += run.timing.overruns;
    *missing += run.timing.missing_samples;
    *late += run.timing.late_commands;
    for (h, r) in hist.iter_mut().zip(&run.histograms) {
        h.add(r);
    }
    for p in &run.problems {
        faults.push(SoakFault {
            after_s: started.elapsed().as_secs_f64(),
            problem: p.clone(),
        });
    }
}

/// The report as text.
pub fn print(r: &SoakReport) {
    println!(
        "Soak: {} min, {} with gains {}, free coupling at 1 kHz, deadlines {}, {}, stress {}",
        r.minutes,
        r.controller,
        r.gains,
        r.deadline_ms
            .map_or("default (3 periods / 3 ms)".to_string(), |d| format!(
                "{d} ms"
            )),
        crate::launch::priority_text(r.priority),
        r.stress
    );
    println!(
        "  {} runs, {} ticks in {:.0} s; overruns {}, missing telemetry samples {}, late commands {}",
        r.runs, r.ticks, r.wall_s, r.overruns, r.missing_samples, r.late_commands
    );
    print!(
        "{}",
        crate::collect::timing_table(&[
            ("wake-up latency", Some(r.wake_latency)),
            ("compute", Some(r.compute)),
            ("state age", Some(r.state_age)),
        ])
    );
    println!(
        "  RSS KiB, fofpidd {} → {}, plant-sim {} → {}",
        r.rss_kib_start[0], r.rss_kib_end[0], r.rss_kib_start[1], r.rss_kib_end[1]
    );
    println!("  faults and early ends: {}", r.faults.len());
    for f in r.faults.iter().take(20) {
        println!("    at {:.1} s: {}", f.after_s, f.problem);
    }
}
