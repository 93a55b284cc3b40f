//! `fofpidctl calibrate`: how late this machine makes each side of a lockstep run, measured
//! the way the services wait. Two threads exchange a state and its answer once a period for
//! N seconds: a SCHED_OTHER one as plant-sim's loop (sleep to the tick, publish, wait for the
//! answer spinning then polling: [`timing::poll::TORQUE_SPIN_NS`]) and a SCHED_FIFO one at the
//! daemon's priority as fofpidd's cycle (wait for the next state with fofpidd's
//! [`StatePoller`], answer at once). Each side counts its waiting with the services' own
//! [`PeerDeadline`], so a figure here is what the torque deadline and the state deadline would
//! have counted; then which deadlines would have held and the ones to set.
//!
//! Why the exchange and not two threads each sleeping 1 ms: on a VM the services' many short
//! sleeps meet the host's tail far more often than one sleep a period (measured on a 2-vCPU
//! EPYC guest: a minute of 1 ms sleeps saw at most 1.1 ms of lateness, while lockstep runs
//! beside it ended every 25–60 s on a 3–5.6 ms stall; `perf sched` showed the daemon's 250 µs
//! sleep on an idle vCPU waking 5.4 ms late).
//!
//! The result is written where both services look for it at start
//! ([`svc::calibration::default_path`]).

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use arm::PERIOD_NS;
use svc::calibration::{Calibration, Lateness, STEPS_MS};
use timing::poll::{StatePoller, Wait, SPIN_AFTER_CYCLE_US, TORQUE_POLL_NS, TORQUE_SPIN_NS};
use timing::{monotonic_ns, sleep_until_ns, PeerDeadline, TimingHistogram};

/// A wait given up as lost, ns: the measurement goes on with the next period (each wait is
/// bounded; a stall this long is recorded as this long).
pub const GIVE_UP_NS: u64 = 1_000_000_000;

/// What to measure.
#[derive(Clone, Copy, Debug)]
pub struct CalibrateRequest {
    pub seconds: u64,
    /// SCHED_FIFO priority of the daemon's side (fofpidd's `--priority`).
    pub priority: i32,
    /// CPU of the daemon's side (fofpidd's `--cpu`), if pinned.
    pub cpu: Option<usize>,
    /// SCHED_FIFO priority of the plant's side (plant-sim's `--priority`); 0: SCHED_OTHER.
    pub plant_priority: i32,
}

/// One deadline: how many waits would have used it up.
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct DeadlineRow {
    pub deadline_ms: u64,
    /// The plant's torque deadline: waits for fofpidd's answer this long or longer.
    pub fifo_misses: u64,
    /// The daemon's state deadline: waits for plant-sim's next state this long or longer.
    pub other_misses: u64,
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct CalibrateReport {
    pub calibration: Calibration,
    pub rows: Vec<DeadlineRow>,
    /// What either side could not get (priority, CPU), if anything.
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

/// The exchange's shared words: the plant's last state (number, publish time) and the
/// number of the state the daemon's side last answered.
#[derive(Default)]
struct Link {
    state_seq: AtomicU64,
    state_ns: AtomicU64,
    answer_seq: AtomicU64,
}

/// What each side counted: the plant's waits for an answer, and the daemon's waits for the
/// next state less the period it normally takes (its lateness).
struct Waits {
    torque: TimingHistogram,
    state_late: TimingHistogram,
    /// The daemon's raw waits, for the deadline rows.
    state: TimingHistogram,
}

/// plant-sim's loop: sleep to the tick, publish, wait for the answer as `await_torque` does.
fn plant_side(link: &Link, cycles: u64, stop: &AtomicBool, done: &AtomicU64) -> TimingHistogram {
    let mut torque = TimingHistogram::new();
    let mut next = monotonic_ns() + PERIOD_NS;
    for k in 1..=cycles {
        if stop.load(Ordering::Relaxed) {
            break;
        }
        sleep_until_ns(next);
        let published = monotonic_ns();
        link.state_ns.store(published, Ordering::Relaxed);
        link.state_seq.store(k, Ordering::Release);
        let mut wait = PeerDeadline::new(GIVE_UP_NS, GIVE_UP_NS);
        wait.start(published);
        let spin_until = published + TORQUE_SPIN_NS;
        while link.answer_seq.load(Ordering::Acquire) != k {
            let now = monotonic_ns();
            wait.looked(now);
            if wait.expired().is_some() || stop.load(Ordering::Relaxed) {
                break;
            }
            if now < spin_until {
                std::hint::spin_loop();
            } else {
                sleep_until_ns(now + TORQUE_POLL_NS);
            }
        }
        torque.record(wait.waited_ns() as i64);
        // As plant-sim: the next tick a period on, whenever the answer came.
        next += PERIOD_NS;
        if k % 1000 == 0 {
            done.fetch_add(1, Ordering::Relaxed);
        }
    }
    torque
}

/// fofpidd's cycle in lockstep: wait for a fresh state with its poller, answer it at once.
fn daemon_side(link: &Link, finished: &AtomicBool) -> (TimingHistogram, TimingHistogram) {
    let poller = StatePoller::new(SPIN_AFTER_CYCLE_US * 1000);
    let mut state = TimingHistogram::new();
    let mut late = TimingHistogram::new();
    let mut watch = PeerDeadline::new(GIVE_UP_NS, GIVE_UP_NS);
    let mut last_seq = 0;
    let mut expected = None;
    let mut spin_until = monotonic_ns();
    watch.start(spin_until);
    while !finished.load(Ordering::Relaxed) {
        let now = monotonic_ns();
        let seq = link.state_seq.load(Ordering::Acquire);
        if seq > last_seq {
            // The first state has no wait before it that the state deadline counts.
            if last_seq > 0 {
                state.record(watch.waited_ns() as i64);
                late.record(watch.waited_ns().saturating_sub(PERIOD_NS) as i64);
            }
            watch.heard(now);
            expected = Some(link.state_ns.load(Ordering::Relaxed) + PERIOD_NS);
            last_seq = seq;
            link.answer_seq.store(seq, Ordering::Release);
            spin_until = monotonic_ns() + poller.spin_ns;
            continue;
        }
        watch.looked(now);
        if watch.expired().is_some() {
            // Nothing for a second (the plant's side stopped): start counting again.
            watch.start(now);
        }
        match poller.wait(now, spin_until, expected) {
            Wait::Spin => std::hint::spin_loop(),
            Wait::SleepUntil(t) => sleep_until_ns(t),
        }
    }
    (state, late)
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
    let link = Link::default();
    let mut problems = Vec::new();
    let (waits, daemon_problems, plant_problems) = std::thread::scope(|s| {
        let daemon = s.spawn(|| {
            let _ = svc::rt::lock_memory();
            let problems = svc::rt::apply_to_thread_problems(req.priority, req.cpu);
            (daemon_side(&link, &finished), problems)
        });
        let plant = s.spawn(|| {
            let problems = if req.plant_priority > 0 {
                svc::rt::apply_to_thread_problems(req.plant_priority, None)
            } else {
                Vec::new()
            };
            (plant_side(&link, cycles, stop, &done), problems)
        });
        s.spawn(|| {
            while !finished.load(Ordering::Relaxed) {
                progress(done.load(Ordering::Relaxed));
                std::thread::sleep(std::time::Duration::from_millis(250));
            }
        });
        let p = plant.join();
        finished.store(true, Ordering::Relaxed);
        let d = daemon.join();
        let (torque, pp) = p.unwrap_or_else(|_| {
            (
                TimingHistogram::new(),
                vec!["the plant's side panicked".into()],
            )
        });
        let ((state, state_late), dp) = d.unwrap_or_else(|_| {
            (
                (TimingHistogram::new(), TimingHistogram::new()),
                vec!["the daemon's side panicked".into()],
            )
        });
        (
            Waits {
                torque,
                state_late,
                state,
            },
            dp,
            pp,
        )
    });
    problems.extend(
        daemon_problems
            .into_iter()
            .map(|p| format!("the daemon's side: {p}")),
    );
    problems.extend(
        plant_problems
            .into_iter()
            .map(|p| format!("the plant's side: {p}")),
    );
    let rows = STEPS_MS
        .into_iter()
        .map(|ms| {
            let from = ms * 1_000_000;
            let misses = |h: &TimingHistogram| {
                let h = h.histogram();
                h.count_between(from, h.max().max(from))
            };
            DeadlineRow {
                deadline_ms: ms,
                fifo_misses: misses(&waits.torque),
                other_misses: misses(&waits.state),
            }
        })
        .collect();
    let m = crate::bench::machine();
    let fifo = lateness(&waits.torque, req.priority);
    let other = lateness(&waits.state_late, req.plant_priority);
    CalibrateReport {
        calibration: Calibration {
            measured_utc: crate::bench::now_utc(),
            machine: format!("{} ({} CPUs)", m.cpu_model, m.cpus),
            seconds: fifo.samples / 1000,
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
        "A lockstep exchange on {}, {} s, each side waiting as the service does (µs):",
        c.machine, c.seconds
    );
    println!("  wait                                                      p50      p99    p99.9      max");
    for (name, l) in [
        (
            format!("plant-sim for fofpidd's answer ({})", c.fifo.class()),
            c.fifo,
        ),
        (
            format!(
                "fofpidd for the next state, past a period ({})",
                c.other.class()
            ),
            c.other,
        ),
    ] {
        println!(
            "  {name:<53} {:>8.1} {:>8.1} {:>8.1} {:>8.1}",
            l.p50_us, l.p99_us, l.p999_us, l.max_us
        );
    }
    for p in &r.problems {
        println!("  ({p})");
    }
    println!("Deadlines that would have held (waits as long as the deadline, as the services count them):");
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
        "To set on this machine ({}× the longest lateness seen, plus a period):",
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
