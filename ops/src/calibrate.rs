//! `fofpidctl calibrate`: how late this machine wakes the two kinds of thread the services
//! run on, measured side by side for N seconds (a SCHED_FIFO thread at the daemon's priority,
//! like fofpidd's cycle, and a SCHED_OTHER one, like plant-sim's default loop), each sleeping
//! to absolute deadlines 1 ms apart; then which deadlines would have held and the ones to set.
//! The result is written where both services look for it at start
//! ([`svc::calibration::default_path`]).

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use arm::PERIOD_NS;
use svc::calibration::{Calibration, Lateness, STEPS_MS};
use timing::{monotonic_ns, sleep_until_ns, TimingHistogram};

/// What to measure.
#[derive(Clone, Copy, Debug)]
pub struct CalibrateRequest {
    pub seconds: u64,
    /// SCHED_FIFO priority of the real-time thread (the daemon's `--priority`).
    pub priority: i32,
    /// CPU of the real-time thread (the daemon's `--cpu`), if pinned.
    pub cpu: Option<usize>,
}

/// One deadline: how many wake-ups were late enough to use it up (a wait of one period plus
/// the lateness reaching it).
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct DeadlineRow {
    pub deadline_ms: u64,
    /// fofpidd's cycle late by that much: the plant's torque deadline would have passed.
    pub fifo_misses: u64,
    /// plant-sim's loop late by that much: the daemon's state deadline would have passed.
    pub other_misses: u64,
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct CalibrateReport {
    pub calibration: Calibration,
    pub rows: Vec<DeadlineRow>,
    /// What the real-time thread could not get (priority, CPU), if anything.
    pub problems: Vec<String>,
}

fn lateness(h: &TimingHistogram, priority: i32) -> Lateness {
    let s = h.summary();
    let us = |ns: u64| ns as f64 / 1000.0;
    Lateness {
        priority,
        samples: s.count,
        p50_us: us(s.p50_ns),
        p99_us: us(s.p99_ns),
        p999_us: us(s.p999_ns),
        max_us: us(s.max_ns),
    }
}

/// Sleeps to deadlines 1 ms apart until `stop`, `cycles` done, recording the lateness.
fn sleeper(cycles: u64, stop: &AtomicBool, done: &AtomicU64) -> TimingHistogram {
    let mut h = TimingHistogram::new();
    let mut next = monotonic_ns() + PERIOD_NS;
    for i in 0..cycles {
        if stop.load(Ordering::Relaxed) {
            break;
        }
        sleep_until_ns(next);
        let now = monotonic_ns();
        h.record(now as i64 - next as i64);
        // Like the services' loops: a late wake-up does not make the next ones burst.
        next = (next + PERIOD_NS).max(now);
        if i % 1000 == 999 {
            done.fetch_add(1, Ordering::Relaxed);
        }
    }
    h
}

/// Measures; `progress` gets the seconds done, about once a second.
pub fn calibrate(
    req: CalibrateRequest,
    stop: &AtomicBool,
    progress: impl Fn(u64) + Sync,
) -> CalibrateReport {
    let cycles = req.seconds * 1000;
    let done = AtomicU64::new(0);
    let finished = AtomicBool::new(false);
    let (fifo, other) = std::thread::scope(|s| {
        let fifo = s.spawn(|| {
            let _ = svc::rt::lock_memory();
            let problems = svc::rt::apply_to_thread_problems(req.priority, req.cpu);
            (sleeper(cycles, stop, &AtomicU64::new(0)), problems)
        });
        let other = s.spawn(|| sleeper(cycles, stop, &done));
        s.spawn(|| {
            while !finished.load(Ordering::Relaxed) {
                progress(done.load(Ordering::Relaxed));
                std::thread::sleep(std::time::Duration::from_millis(250));
            }
        });
        let f = fifo.join();
        let o = other.join();
        finished.store(true, Ordering::Relaxed);
        (f, o)
    });
    let (fifo, problems) = fifo.unwrap_or_else(|_| {
        (
            TimingHistogram::new(),
            vec!["the real-time thread panicked".into()],
        )
    });
    let other = other.unwrap_or_else(|_| TimingHistogram::new());
    let rows = STEPS_MS
        .into_iter()
        .map(|ms| {
            // Lateness of (ms − 1 period) or more uses up a deadline of `ms`.
            let from = (ms.saturating_sub(1) * 1_000_000).max(1);
            let misses = |h: &TimingHistogram| {
                let h = h.histogram();
                h.count_between(from, h.max().max(from))
            };
            DeadlineRow {
                deadline_ms: ms,
                fifo_misses: misses(&fifo),
                other_misses: misses(&other),
            }
        })
        .collect();
    let m = crate::bench::machine();
    let (fifo, other) = (lateness(&fifo, req.priority), lateness(&other, 0));
    CalibrateReport {
        calibration: Calibration {
            measured_utc: crate::bench::now_utc(),
            machine: format!("{} ({} CPUs)", m.cpu_model, m.cpus),
            seconds: fifo.samples.max(other.samples) / 1000,
            state_periods: Calibration::needed_ms(other.max_us),
            torque_ms: Calibration::needed_ms(fifo.max_us),
            fifo,
            other,
        },
        rows,
        problems,
    }
}

/// The report as text: the two tails, the table, and what to set.
pub fn print(r: &CalibrateReport) {
    let c = &r.calibration;
    println!(
        "Wake-up lateness on {}, {} s, threads sleeping to deadlines 1 ms apart (µs):",
        c.machine, c.seconds
    );
    println!("  thread                         p50      p99    p99.9      max");
    for (name, l) in [
        (format!("SCHED_FIFO {} (fofpidd)", c.fifo.priority), c.fifo),
        ("SCHED_OTHER (plant-sim)".to_string(), c.other),
    ] {
        println!(
            "  {name:<26} {:>8.1} {:>8.1} {:>8.1} {:>8.1}",
            l.p50_us, l.p99_us, l.p999_us, l.max_us
        );
    }
    for p in &r.problems {
        println!("  (the real-time thread: {p})");
    }
    println!("Deadlines that would have held (wake-ups late enough to use the deadline up):");
    println!("  deadline   plant's torque deadline (fofpidd late)   daemon's state deadline (plant late)");
    for row in &r.rows {
        let say = |n: u64| {
            if n == 0 {
                "held".to_string()
            } else {
                format!("{n} miss{}", if n == 1 { "" } else { "es" })
            }
        };
        println!(
            "  {:>5} ms   {:<40} {}",
            row.deadline_ms,
            say(row.fifo_misses),
            say(row.other_misses)
        );
    }
    println!(
        "To set on this machine ({}× the longest wake-up seen, plus a period):",
        svc::calibration::MARGIN
    );
    for (who, p, v) in [
        ("fofpidd:  ", svc::params::STATE_PERIODS, c.state_periods),
        ("plant-sim:", svc::params::TORQUE_MS, c.torque_ms),
    ] {
        println!(
            "  {who} {} = {v}   (or {} {v})",
            p.key,
            p.flag_name().unwrap_or_default()
        );
    }
    if c.state_periods <= 3 && c.torque_ms <= 3 {
        println!("  (the defaults, 3 periods / 3 ms, hold here)");
    }
}
