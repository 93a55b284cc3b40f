use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::Parser;
use fofpidd::config::{self, ConfigFile, Overrides};
use shm_schema::Trigger;
use svc::log::LogFormat;

/// fofpidd: the fractional-order fuzzy PID controller daemon.
///
/// Runs the 1 kHz cycle (read joint state → controller + feedback linearisation → write torque)
/// over iceoryx2 shared memory on a real-time thread, publishes one telemetry sample per
/// cycle, and takes commands (load, start, stop, status, shutdown) from fofpidctl. Lockstep
/// runs are driven by each joint state; free-coupled runs by the trigger. No fresh joint state
/// for the deadline, a bad state or a non-finite output puts it in `fault` with a zero
/// (safe) torque. Settings come from --config FILE, overridden by the flags below. SIGTERM or
/// Ctrl-C stop it safely; a second one exits at once.
#[derive(Parser, Debug)]
#[command(name = "fofpidd", version, about, long_about)]
struct Args {
    /// TOML configuration file (see the README's "Run it as a service"); flags override it.
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Check the configuration, print it as TOML and exit without starting.
    #[arg(long)]
    check_config: bool,
    /// Prefix of every service name, so several systems share one machine [default: fofpid].
    #[arg(long)]
    namespace: Option<String>,
    /// What starts a cycle in free coupling [default: timer].
    #[arg(long, value_enum)]
    trigger: Option<Trigger>,
    /// SCHED_FIFO priority of the cycle thread (1-99); 0 keeps the default scheduler [default: 80].
    #[arg(long, value_parser = clap::value_parser!(i32).range(0..=99))]
    priority: Option<i32>,
    /// Do not lock memory (mlockall).
    #[arg(long)]
    no_mlock: bool,
    /// Hold /dev/cpu_dma_latency at this many µs while running (0-10000), as cyclictest does:
    /// keeps CPUs out of deep idle states, which halves the timer's wake-up median on a VM,
    /// at the cost of power [default: 0].
    #[arg(long, value_parser = clap::value_parser!(u64).range(0..=10_000))]
    cpu_dma_latency_us: Option<u64>,
    /// Leave CPU idle states to the kernel (no /dev/cpu_dma_latency request).
    #[arg(long, conflicts_with = "cpu_dma_latency_us")]
    no_cpu_dma_latency: bool,
    /// Pin the cycle thread to this CPU (0-1023).
    #[arg(long, value_parser = clap::value_parser!(u16).range(0..1024))]
    cpu: Option<u16>,
    /// Timer trigger: how long after the plant publishes a state the cycle wakes, µs (0-999) [default: 500].
    #[arg(long, value_parser = clap::value_parser!(u64).range(0..1000))]
    phase_us: Option<u64>,
    /// Waiting for a state: busy-poll this long after a cycle before sleeping, µs (0-1000) [default: 300].
    #[arg(long, value_parser = clap::value_parser!(u64).range(0..=1000))]
    spin_us: Option<u64>,
    /// No fresh joint state for this many periods during a run → fault (1-1000) [default: 3].
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=1000))]
    state_deadline: Option<u64>,
    /// The controllers' model for feedback linearisation from this plant file's [arm], instead
    /// of Table I's (model mismatch on purpose).
    #[arg(long, value_name = "FILE")]
    nominal: Option<PathBuf>,
    /// Accept `inject` commands (cycle stalls, for watchdog tests); never in production.
    #[arg(long)]
    allow_inject: bool,
    /// Log lines on stderr as text (timestamps; colour only on a terminal) or JSON [default: text];
    /// when stderr is the systemd journal, its native protocol instead (levels as priorities).
    #[arg(long, value_enum)]
    log_format: Option<LogFormat>,
    /// Log level: error, warn, info, debug or trace [default: info]; RUST_LOG overrides it.
    #[arg(long)]
    log_level: Option<String>,
}

fn main() -> ExitCode {
    let args = Args::parse();
    let cfg = match configure(&args) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("error: {e:#}");
            return ExitCode::FAILURE;
        }
    };
    if args.check_config {
        match toml::to_string(&cfg) {
            Ok(t) => {
                print!("{t}");
                return ExitCode::SUCCESS;
            }
            Err(e) => {
                eprintln!("error: {e}");
                return ExitCode::FAILURE;
            }
        }
    }
    let sink = svc::log::init(cfg.log_format, &cfg.log_level, "fofpidd");
    match run(&cfg, sink) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            tracing::error!("{e:#}");
            ExitCode::FAILURE
        }
    }
}

fn configure(args: &Args) -> anyhow::Result<config::Config> {
    let file = match &args.config {
        Some(p) => Some((p.as_path(), ConfigFile::read(p)?)),
        None => None,
    };
    let o = Overrides {
        namespace: args.namespace.clone(),
        trigger: args.trigger,
        priority: args.priority,
        cpu: args.cpu,
        no_mlock: args.no_mlock,
        cpu_dma_latency_us: args.cpu_dma_latency_us,
        no_cpu_dma_latency: args.no_cpu_dma_latency,
        phase_us: args.phase_us,
        spin_us: args.spin_us,
        allow_inject: args.allow_inject,
        nominal: args.nominal.clone(),
        state_periods: args.state_deadline,
        log_format: args.log_format,
        log_level: args.log_level.clone(),
    };
    let cfg = config::resolve(file, &o)?;
    // Checked before anything starts, and by --check-config.
    if let Some(p) = &cfg.nominal {
        hardware::PlantDesc::read_nominal(p)?;
    }
    Ok(cfg)
}

fn run(cfg: &config::Config, sink: svc::log::Sink) -> anyhow::Result<()> {
    let stop = svc::signals::install().context("installing the signal handler")?;
    let lock = cfg.lock_memory.then(svc::rt::lock_memory);
    // Held for the life of the process; released by the kernel when the file closes.
    let dma = cfg
        .cpu_dma_latency_us
        .map(|us| svc::rt::hold_cpu_dma_latency(us as u32));
    let mut started = fofpidd::start(
        cfg,
        fofpidd::ProcessRt {
            lock,
            dma: dma.as_ref(),
        },
    )?;
    if started.cleaned > 0 {
        tracing::info!(
            "cleaned {} dead iceoryx2 node(s) left by killed processes",
            started.cleaned
        );
    }
    if let Some((controller, gains)) = &cfg.startup {
        let id: control::ControllerId = controller.parse()?;
        let set = control::GainSet::resolve(gains, id)?;
        started
            .supervisor
            .load_at_start(&set)
            .map_err(anyhow::Error::msg)
            .with_context(|| format!("loading {controller} with {gains} at start"))?;
    }
    svc::rt::log_readback(&started.rt, fofpidd::CYCLE_THREAD);
    tracing::info!(
        "fofpidd serving namespace `{}`: trigger {}, state deadline {} periods, watchdog {}, log to {sink}; {}",
        cfg.namespace,
        cfg.trigger,
        cfg.state_periods,
        started
            .supervisor
            .notifier()
            .watchdog()
            .map_or("off".to_string(), |d| format!("{} ms", d.as_millis())),
        started.rt.summary(fofpidd::CYCLE_THREAD),
    );
    // Once, at start: does the deadline fit what this machine was measured to need?
    match svc::calibration::check(svc::calibration::Deadline::State(cfg.state_periods)) {
        Ok(line) => tracing::info!("{line}"),
        Err(warning) => tracing::warn!("{warning}"),
    }
    started.supervisor.serve(&stop)?;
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
