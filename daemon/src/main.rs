use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use anyhow::Context;
use clap::Parser;
use fofpidd::rt::{self, RtRequest};
use fofpidd::service::{Daemon, DaemonConfig, MAX_GL_MEMORY};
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
    /// What starts a cycle in free coupling.
    #[arg(long, value_enum, default_value_t = Trigger::Timer)]
    trigger: Trigger,
    /// SCHED_FIFO priority (1-99); 0 keeps the default scheduler.
    #[arg(long, default_value_t = 80, value_parser = clap::value_parser!(i32).range(0..=99))]
    priority: i32,
    /// Do not lock memory (mlockall).
    #[arg(long)]
    no_mlock: bool,
    /// Pin the cycle to this CPU (0-1023).
    #[arg(long, value_parser = clap::value_parser!(u16).range(0..1024))]
    cpu: Option<u16>,
    /// Timer trigger: how long after the plant publishes a state the cycle wakes, µs (0-999).
    #[arg(long, default_value_t = 500, value_parser = clap::value_parser!(u64).range(0..1000))]
    phase_us: u64,
    /// Waiting for a state: busy-poll this long after a cycle before sleeping, µs (0-1000).
    #[arg(long, default_value_t = 300, value_parser = clap::value_parser!(u64).range(0..=1000))]
    spin_us: u64,
}

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_target(false)
        .init();
    match run(Args::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            tracing::error!("{e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(args: Args) -> anyhow::Result<()> {
    let names = Names::new(&args.namespace)?;
    let stop = Arc::new(AtomicBool::new(false));
    let s = stop.clone();
    ctrlc::set_handler(move || s.store(true, Ordering::Relaxed)).context("signal handler")?;

    let (status, warnings) = rt::apply(RtRequest {
        priority: args.priority,
        lock_memory: !args.no_mlock,
        cpu: args.cpu.map(usize::from),
    });
    for w in &warnings {
        tracing::warn!("real-time set-up: {w}");
    }
    let config = DaemonConfig {
        trigger: args.trigger,
        phase_ns: args.phase_us * 1000,
        spin_ns: args.spin_us * 1000,
        realtime: status.fifo,
        max_gl_memory: MAX_GL_MEMORY,
    };
    let mut daemon = Daemon::new(&names, config)?;
    tracing::info!(
        "fofpidd serving namespace `{}`: trigger {}, SCHED_FIFO {}, mlockall {}, pinned {}",
        names.namespace,
        args.trigger,
        status.fifo,
        status.memory_locked,
        status.pinned
    );
    daemon.serve(&stop)?;
    tracing::info!("fofpidd stopped");
    Ok(())
}

#[cfg(test)]
mod tests {
    use clap::CommandFactory;

    /// `--help` explains every option.
    #[test]
    fn every_option_has_help() {
        let cmd = super::Args::command();
        cmd.clone().debug_assert();
        for arg in cmd.get_arguments() {
            if ["help", "version"].contains(&arg.get_id().as_str()) {
                continue;
            }
            assert!(
                arg.get_help().is_some(),
                "fofpidd --{} has no help",
                arg.get_id()
            );
        }
    }
}
