//! `fofpidctl bench-latency`: the IPC system's latency benchmark. Starts plant-sim and fofpidd
//! as children (like `demo`) and measures, over N cycles each:
//! 1. the lockstep round trip (state publish → torque receipt at the plant) at full speed;
//! 2. the wake-up latency of the daemon's `timer` loop (free coupling, 1 kHz real time);
//! 3. `cyclictest` (rt-tests) on the same machine in the same invocation, at the same priority,
//!    so the timer loop is judged against what the machine itself delivers.

use std::process::Command;
use std::sync::atomic::AtomicBool;

use arm::ScenarioId;
use control::{ControlOptions, ControllerId, GainSet};
use shm_schema::{Pace, SyncMode};

use crate::collect::Percentiles;
use crate::ipc::{self, RunSettings};
use crate::launch::{System, SystemOptions};
use crate::{ClientError, Result};

/// Figures of one benchmark invocation.
#[derive(Clone, Debug, serde::Serialize)]
pub struct LatencyReport {
    pub cycles: u64,
    pub lockstep_round_trip: Percentiles,
    pub lockstep_compute: Percentiles,
    pub timer_wake_latency: Percentiles,
    pub timer_overruns: u64,
    pub cyclictest: Option<Percentiles>,
    /// Timer wake-up p99 over cyclictest's p99.
    pub p99_ratio: Option<f64>,
}

/// A gain set with the fofpd-fopid structure but zero scaling gains: the cycle does all the
/// work of the real controller, while the arm just holds still under gravity compensation, so
/// a stall of the machine cannot make the benchmark's arm diverge.
fn hold_still() -> Result<GainSet> {
    let j = [0.0, 0.0, 0.0, 0.0, 0.0, 0.5, 0.5, 0.5];
    Ok(GainSet::from_flat(ControllerId::FofpdFopid, &j.repeat(3))?)
}

fn bench_error(message: String) -> ClientError {
    ClientError::Tool {
        tool: "bench-latency",
        message,
    }
}

pub fn run(
    cycles: u64,
    cyclictest: bool,
    priority: i32,
    stop: &AtomicBool,
) -> Result<LatencyReport> {
    // The daemon on its own CPU; plant-sim and this client share the other.
    let sys = System::start(SystemOptions {
        daemon_args: vec!["--cpu".into(), "1".into()],
        ..SystemOptions::default()
    })?;
    let conn = sys.connection();
    let paper = GainSet::resolve("paper", ControllerId::FofpdFopid)?;
    let mut scenario = ScenarioId::Tracking.scenario();
    scenario.ticks = cycles;

    tracing::info!("1/3 lockstep round trip, {cycles} cycles as fast as possible ...");
    let settings = RunSettings {
        sync: SyncMode::Lockstep,
        pace: Pace::Asap,
        control: ControlOptions::default(),
    };
    let lock = ipc::run(conn, &paper.gains, &scenario, settings, false, stop)?;
    if !lock.timing.valid {
        return Err(bench_error(format!(
            "lockstep benchmark run invalid: {}",
            lock.problems.join("; ")
        )));
    }
    let round_trip = lock
        .timing
        .round_trip
        .ok_or_else(|| bench_error("lockstep run has no round trip".into()))?;
    if round_trip.count + 1 < cycles {
        return Err(bench_error(format!(
            "lockstep run ended after {} of {cycles} cycles (diverged?)",
            round_trip.count + 1
        )));
    }

    tracing::info!(
        "2/3 timer loop wake-up, {cycles} cycles at 1 kHz ({} s) ...",
        cycles / 1000
    );
    let settings = RunSettings {
        sync: SyncMode::Free,
        pace: Pace::Realtime,
        control: ControlOptions::default(),
    };
    let free = ipc::run(conn, &hold_still()?.gains, &scenario, settings, false, stop)?;
    if !free.timing.valid {
        return Err(bench_error(format!(
            "timer benchmark run invalid: {}",
            free.problems.join("; ")
        )));
    }
    drop(sys);

    let ct = if cyclictest {
        tracing::info!("3/3 cyclictest, {cycles} cycles at 1 kHz, SCHED_FIFO {priority} ...");
        Some(run_cyclictest(cycles, priority)?)
    } else {
        None
    };
    let p99_ratio = ct.map(|c| free.timing.wake_latency.p99_us / c.p99_us.max(1.0));
    Ok(LatencyReport {
        cycles,
        lockstep_round_trip: round_trip,
        lockstep_compute: lock.timing.compute,
        timer_wake_latency: free.timing.wake_latency,
        timer_overruns: free.timing.overruns,
        cyclictest: ct,
        p99_ratio,
    })
}

/// Runs cyclictest with a µs histogram and reads its percentiles.
fn run_cyclictest(cycles: u64, priority: i32) -> Result<Percentiles> {
    let out = Command::new("cyclictest")
        .args([
            "-t1",
            &format!("-p{priority}"),
            "-i1000",
            &format!("-l{cycles}"),
            "-m",
            "-q",
            "-h",
            "100000",
            "--clock=0",
        ])
        .output()
        .map_err(|e| ClientError::Tool {
            tool: "cyclictest",
            message: format!(
                "{e} (install it with `apt-get install rt-tests`, or pass --no-cyclictest)"
            ),
        })?;
    if !out.status.success() {
        return Err(ClientError::Tool {
            tool: "cyclictest",
            message: format!("failed: {}", String::from_utf8_lossy(&out.stderr)),
        });
    }
    parse_cyclictest_histogram(&String::from_utf8_lossy(&out.stdout))
}

/// Percentiles from cyclictest's `-h` output (one `µs count` line per bucket, then `#` lines
/// with the max and the overflow count).
pub fn parse_cyclictest_histogram(text: &str) -> Result<Percentiles> {
    let mut buckets: Vec<(u64, u64)> = Vec::new();
    let mut max = None;
    let mut overflows = 0;
    for line in text.lines() {
        let line = line.trim();
        if let Some(rest) = line.strip_prefix("# Max Latencies:") {
            max = rest
                .split_whitespace()
                .next()
                .and_then(|x| x.parse::<u64>().ok());
        } else if let Some(rest) = line.strip_prefix("# Histogram Overflows:") {
            overflows = rest
                .split_whitespace()
                .next()
                .and_then(|x| x.parse::<u64>().ok())
                .unwrap_or(0);
        } else if !line.starts_with('#') {
            let mut it = line.split_whitespace();
            if let (Some(a), Some(b)) = (it.next(), it.next()) {
                if let (Ok(us), Ok(n)) = (a.parse::<u64>(), b.parse::<u64>()) {
                    buckets.push((us, n));
                }
            }
        }
    }
    let total: u64 = buckets.iter().map(|b| b.1).sum::<u64>() + overflows;
    let none = |what: &str| ClientError::Tool {
        tool: "cyclictest",
        message: format!("printed no {what}"),
    };
    if total == 0 {
        return Err(none("histogram"));
    }
    let max = max.ok_or_else(|| none("max latency"))?;
    let at = |q: f64| -> f64 {
        let want = (q * total as f64).ceil() as u64;
        let mut seen = 0;
        for (us, n) in &buckets {
            seen += n;
            if seen >= want {
                return *us as f64;
            }
        }
        max as f64
    };
    Ok(Percentiles {
        p50_us: at(0.5),
        p99_us: at(0.99),
        p999_us: at(0.999),
        max_us: max as f64,
        count: total,
    })
}

pub fn print(r: &LatencyReport) {
    println!("Latency benchmark, {} cycles per figure (µs)", r.cycles);
    let mut rows = vec![
        ("lockstep round trip", Some(r.lockstep_round_trip)),
        ("lockstep compute", Some(r.lockstep_compute)),
        ("timer wake-up", Some(r.timer_wake_latency)),
    ];
    if let Some(c) = r.cyclictest {
        rows.push(("cyclictest", Some(c)));
    }
    print!("{}", crate::results::timing_table(&rows));
    println!("  timer overruns (skipped ticks): {}", r.timer_overruns);
    match r.p99_ratio {
        Some(x) => println!("  timer wake-up p99 / cyclictest p99 = {x:.2} (target <= 1.2)"),
        None => println!("  cyclictest not run"),
    }
    println!(
        "  lockstep round trip p99 target <= 20 µs: {}",
        if r.lockstep_round_trip.p99_us <= 20.0 {
            "met"
        } else {
            "not met"
        }
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_cyclictest_histogram() {
        let text = "# /dev/cpu_dma_latency set to 0us\n000000 000000\n000001 000050\n000002 000040\n000003 000009\n000004 000001\n# Total: 000000100\n# Min Latencies: 00001\n# Avg Latencies: 00001\n# Max Latencies: 00004\n# Histogram Overflows: 00000\n";
        let p = parse_cyclictest_histogram(text).unwrap();
        assert_eq!(
            (p.p50_us, p.p99_us, p.p999_us, p.max_us, p.count),
            (1.0, 3.0, 4.0, 4.0, 100)
        );
    }
}
