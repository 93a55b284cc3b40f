use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{CommandFactory, FromArgMatches, Parser};
use fofpidd::config;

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
    /// Check the configuration, print it as TOML (a file that reads back the same) and exit
    /// without starting.
    #[arg(long)]
    check_config: bool,
}

/// The command line: `Args` and a flag for every setting of `config::PARAMS`.
fn cli() -> clap::Command {
    svc::params::augment(Args::command(), config::PARAMS)
}

fn main() -> ExitCode {
    let matches = cli().get_matches();
    let cfg = match configure(&matches) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("error: {e:#}");
            return ExitCode::FAILURE;
        }
    };
    if matches.get_flag("check_config") {
        print!("{}", cfg.settings.to_toml());
        return ExitCode::SUCCESS;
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

fn configure(m: &clap::ArgMatches) -> anyhow::Result<config::Config> {
    let args = Args::from_arg_matches(m)?;
    let flags = svc::params::given(config::PARAMS, m);
    let cfg = config::load(args.config.as_deref(), &flags)?;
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
    /// `--help` explains every option.
    #[test]
    fn every_option_has_help() {
        let cmd = super::cli();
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
