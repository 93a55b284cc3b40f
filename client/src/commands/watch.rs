//! `fofpidctl top` and `fofpidctl exporter`: watching a running system from outside it.

use std::io::IsTerminal;
use std::net::SocketAddr;
use std::time::Duration;

use anyhow::Result;
use clap::Args as ClapArgs;

use super::args::{stop_flag, NamespaceArgs};

/// Live monitor of a running system: fofpidd's and plant-sim's state, controller, run,
/// cycles/s, each timing figure's p50/p99/max over the last second and since `top` started,
/// overruns, stale cycles, faults, a sparkline of wake-up latency and the joint errors. It
/// reads what the daemon already publishes (telemetry and status replies): the cycle does
/// no extra work. `q` or Esc quits. With --plain, or when stdout is not a terminal, one line
/// a second instead.
#[derive(ClapArgs, Debug)]
pub struct TopArgs {
    #[command(flatten)]
    target: NamespaceArgs,
    /// One plain line a second (for logs and pipes) instead of the terminal UI.
    #[arg(long)]
    plain: bool,
    /// With --plain: stop after this many lines (1-1000000000).
    #[arg(long, requires = "plain", value_parser = clap::value_parser!(u64).range(1..=1_000_000_000))]
    count: Option<u64>,
}

pub fn top(args: TopArgs) -> Result<()> {
    let stop = stop_flag()?;
    if args.plain || !std::io::stdout().is_terminal() {
        ops::top::plain(&args.target.namespace, args.count, &stop)?;
    } else {
        ops::top::interactive(&args.target.namespace, &stop)?;
    }
    Ok(())
}

/// Prometheus exporter: serves the running system's metrics as Prometheus text at
/// http://LISTEN/metrics, from this process (the daemon has no HTTP server). Counters: cycles,
/// overruns, stale cycles, faults, runs, telemetry samples and gaps; gauges: up, daemon and
/// plant state, state age; histograms: wake-up latency, compute time, round trip.
#[derive(ClapArgs, Debug)]
pub struct ExporterArgs {
    #[command(flatten)]
    target: NamespaceArgs,
    /// Address to listen on (port 0 picks a free one, printed at start).
    #[arg(long, default_value = "127.0.0.1:9464")]
    listen: SocketAddr,
    /// How often to ask fofpidd and plant-sim for their status, ms (100-60000).
    #[arg(long, default_value_t = 1000, value_parser = clap::value_parser!(u64).range(100..=60_000))]
    refresh_ms: u64,
}

pub fn exporter(args: ExporterArgs) -> Result<()> {
    let stop = stop_flag()?;
    ops::exporter::serve(
        &args.target.namespace,
        args.listen,
        Duration::from_millis(args.refresh_ms),
        &stop,
    )?;
    Ok(())
}
