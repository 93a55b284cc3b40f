//! `fofpidctl top`, `exporter` and `foxglove`: watching a running system from outside it.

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

/// The running system live in the Foxglove app: a Foxglove WebSocket server (the official
/// Foxglove SDK) in this process, one watcher of the live telemetry like `top`, so the cycle
/// does no extra work. Channels: /fofpid/telemetry (every signal of every cycle, JSON with
/// its schema and units), /fofpid/status (both services' state, counters and last fault),
/// /fofpid/timing (the daemon's percentiles), /fofpid/scene and /tf (the arm, the desired arm
/// and path in 3D) and /log (runs, state changes, faults, lost samples). In Foxglove: Open
/// connection → Foxglove WebSocket → ws://127.0.0.1:8765, then import the layout
/// deploy/foxglove/fofpid.json. With --replay FILE it serves a recording instead (from
/// `record` or `run --mcap`), with Foxglove's playback control: play, pause, speed, seek.
#[derive(ClapArgs, Debug)]
pub struct FoxgloveArgs {
    #[command(flatten)]
    target: NamespaceArgs,
    /// Address to listen on: loopback only (forward the port to watch from another machine,
    /// e.g. `ssh -L 8765:127.0.0.1:8765 HOST`); port 0 picks a free one, printed at start.
    #[arg(long, default_value = "127.0.0.1:8765", value_parser = loopback)]
    listen: SocketAddr,
    /// Publish every N-th telemetry sample (1-1000; 1 = every cycle). The scene has its own
    /// rate; the first and last sample of a run always go out.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..=1000))]
    every: u64,
    /// 3D scene updates per second of the run's time (1-1000).
    #[arg(long, default_value_t = 30, value_parser = clap::value_parser!(u64).range(1..=1000))]
    scene_hz: u64,
    /// How often to ask fofpidd and plant-sim for their status, ms (100-60000).
    #[arg(long, default_value_t = 500, value_parser = clap::value_parser!(u64).range(100..=60_000))]
    refresh_ms: u64,
    /// Serve this MCAP recording with playback control instead of the running system.
    #[arg(long, value_name = "FILE.mcap")]
    replay: Option<std::path::PathBuf>,
    /// With --replay: draw the shipped layout's panels from the recording into this PNG and
    /// exit, instead of serving it (for a reader without the Foxglove app).
    #[arg(long, value_name = "OUT.png", requires = "replay")]
    draw: Option<std::path::PathBuf>,
}

fn loopback(s: &str) -> Result<SocketAddr, String> {
    let a: SocketAddr = s
        .parse()
        .map_err(|_| format!("`{s}` is not an address such as 127.0.0.1:8765"))?;
    if !a.ip().is_loopback() {
        return Err(format!(
            "{} is not a loopback address: this server binds to 127.0.0.0/8 or ::1 only; to watch from another machine, forward the port (`ssh -L 8765:127.0.0.1:8765 HOST`)",
            a.ip()
        ));
    }
    Ok(a)
}

pub fn foxglove(args: FoxgloveArgs) -> Result<()> {
    let stop = stop_flag()?;
    if let Some(file) = &args.replay {
        if let Some(png) = &args.draw {
            research::files::check_writable(png)?;
            let rec = ops::recording::Recording::read(file)?;
            ops::foxglove::draw::draw(&rec, file, png)?;
            println!("drew {}", png.display());
            return Ok(());
        }
        ops::foxglove::replay(file, args.listen, &stop)?;
        return Ok(());
    }
    ops::foxglove::serve(
        &args.target.namespace,
        &ops::foxglove::FoxgloveOptions {
            listen: args.listen,
            every: args.every,
            scene_hz: args.scene_hz as f64,
            refresh: Duration::from_millis(args.refresh_ms),
        },
        &stop,
    )?;
    Ok(())
}
