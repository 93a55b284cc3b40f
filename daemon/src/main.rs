use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use clap::Parser;
use fofpidd::rt::{self, RtRequest};
use fofpidd::service::{Daemon, DaemonConfig};
use shm_schema::{Names, Trigger, DEFAULT_NAMESPACE};

/// fofpidd: the fractional-order fuzzy PID controller daemon.
///
/// Runs the 1 kHz cycle (read joint state → controller + feedback linearisation → write torque)
/// over iceoryx2 shared memory, publishes one telemetry sample per cycle, and takes commands
/// (load, start, stop, status, shutdown) from fofpidctl. Lockstep runs are driven by each joint
/// state; free-coupled runs by the trigger below. Stop with Ctrl-C or SIGTERM.
#[derive(Parser, Debug)]
#[command(name = "fofpidd", version, about, long_about)]
struct Args {
    /// Prefix of every service name, so several systems share one machine.
    #[arg(long, default_value = DEFAULT_NAMESPACE)]
    namespace: String,
    /// What starts a cycle in free coupling: `timer` (absolute 1 ms deadlines,
    /// clock_nanosleep TIMER_ABSTIME on CLOCK_MONOTONIC) or `state` (each new joint state).
    #[arg(long, default_value = "timer", value_name = "timer|state")]
    trigger: String,
    /// SCHED_FIFO priority (1-99); 0 keeps the default scheduler.
    #[arg(long, default_value_t = 80)]
    priority: i32,
    /// Do not lock memory (mlockall).
    #[arg(long)]
    no_mlock: bool,
    /// Pin the cycle to this CPU.
    #[arg(long)]
    cpu: Option<usize>,
    /// Timer trigger: how long after the plant publishes a state the cycle wakes, µs.
    #[arg(long, default_value_t = 500)]
    phase_us: u64,
    /// State trigger: busy-poll this long before sleeping between polls, µs.
    #[arg(long, default_value_t = 300)]
    spin_us: u64,
}

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_target(false)
        .init();
    let args = Args::parse();
    match run(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            tracing::error!("{e}");
            ExitCode::FAILURE
        }
    }
}

fn run(args: Args) -> Result<(), String> {
    let trigger = match args.trigger.as_str() {
        "timer" => Trigger::Timer,
        "state" => Trigger::State,
        t => return Err(format!("--trigger `{t}` unknown; valid: timer, state")),
    };
    if !(0..=99).contains(&args.priority) {
        return Err(format!(
            "--priority {} out of range; allowed 0 (off) or 1-99",
            args.priority
        ));
    }
    if args.phase_us >= 1000 {
        return Err(format!(
            "--phase-us {} must be below the 1000 µs period",
            args.phase_us
        ));
    }
    let names = Names::new(&args.namespace)?;
    let stop = Arc::new(AtomicBool::new(false));
    let s = stop.clone();
    ctrlc::set_handler(move || s.store(true, Ordering::Relaxed))
        .map_err(|e| format!("signal handler: {e}"))?;

    let (status, warnings) = rt::apply(RtRequest {
        priority: args.priority,
        lock_memory: !args.no_mlock,
        cpu: args.cpu,
    });
    for w in &warnings {
        tracing::warn!("real-time set-up: {w}");
    }
    let config = DaemonConfig {
        trigger,
        phase_ns: args.phase_us * 1000,
        spin_ns: args.spin_us * 1000,
        realtime: status.fifo,
    };
    let mut daemon = Daemon::new(&names, config)?;
    tracing::info!(
        "fofpidd serving namespace `{}`: trigger {}, SCHED_FIFO {}, mlockall {}, pinned {}",
        names.namespace,
        trigger.as_str(),
        status.fifo,
        status.memory_locked,
        status.pinned
    );
    daemon.serve(&stop)?;
    tracing::info!("fofpidd stopped");
    Ok(())
}
