//! The command line `fofpidctl` as a library: its arguments ([`Cli`]) and [`main`], which the
//! binary (`src/main.rs`) calls and nothing else does. A library so that its test
//! (`tests/help.rs`: every subcommand and option explains itself) links this code instead of
//! compiling all of it a second time as the binary's own test harness.

use std::process::ExitCode;

use clap::{CommandFactory, Subcommand};

mod commands;
use commands::*;

/// fofpidctl: drive, measure and tune the fractional-order fuzzy PID arm controller.
///
/// Offline (in this process): simulate, tune, sweep, report, sim-to-real, fuzzy,
/// fuzzy-surface, oustaloup.
/// Over iceoryx2 against a running `plant-sim` and `fofpidd`: run, suite, status, stop,
/// switch, set, record, top, exporter, foxglove, inject; replay re-runs a recording offline.
/// With a system of their own: demo, bench, soak, report --via ipc.
/// On the machine itself: calibrate (the deadlines it needs).
///
/// Gain sets: `tuned` (the default: MVPA on the paper's objective), `robust` (MVPA on all five
/// scenarios, FO structures), `hardware` (MVPA on deploy/plants/realistic.toml's sensors and
/// drives, with derivative filters), `paper` (Table III), or a TOML gain file (`./NAME` for a
/// file that shares a built-in set's name).
#[derive(clap::Parser, Debug)]
#[command(name = "fofpidctl", version, about, long_about)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
    /// Diagnostics on stderr as text (timestamps; colour only on a terminal) or JSON.
    #[arg(long, value_enum, global = true, default_value_t = svc::log::LogFormat::Text)]
    log_format: svc::log::LogFormat,
    /// Diagnostics level: error, warn, info, debug or trace; RUST_LOG overrides it.
    #[arg(long, global = true, default_value = "info", value_parser = ["error", "warn", "info", "debug", "trace"])]
    log_level: String,
}

#[derive(Subcommand, Debug)]
enum Command {
    Run(run::Args),
    Suite(suite::Args),
    Status(status::Args),
    Stop(stop::Args),
    Demo(demo::Args),
    Tune(tune::Args),
    Sweep(sweep::Args),
    Report(report::Args),
    SimToReal(sim_to_real::Args),
    #[command(alias = "bench-latency")]
    Bench(bench::Args),
    #[command(hide = true)]
    BenchEcho(bench::EchoArgs),
    BenchSwitch(bench::SwitchArgs),
    Simulate(simulate::Args),
    Inject(inject::Args),
    Switch(switch::SwitchCmd),
    Set(switch::SetCmd),
    Record(record::RecordArgs),
    Top(watch::TopArgs),
    Exporter(watch::ExporterArgs),
    Foxglove(watch::FoxgloveArgs),
    Replay(record::ReplayArgs),
    Soak(soak::Args),
    Calibrate(calibrate::Args),
    Fuzzy(inspect::FuzzyArgs),
    FuzzySurface(inspect::SurfaceArgs),
    Oustaloup(inspect::OustaloupArgs),
    Completions(completions::Args),
}

/// The command line: [`Cli`]'s, where every option's value may start with a minus
/// (`--duration -1` gets `--duration`'s own range error, not clap's "unexpected argument").
pub fn command() -> clap::Command {
    svc::params::negative_values(Cli::command())
}

/// The whole program: parses the arguments, runs the subcommand, turns its result into the
/// exit code.
pub fn main() -> ExitCode {
    // Behave like other Unix tools when the reader goes away (`fofpidctl ... | head`): Rust
    // ignores SIGPIPE by default, which turns a closed pipe into a panic.
    // SAFETY: setting a signal's disposition to its default at start-up, before any thread.
    unsafe { libc::signal(libc::SIGPIPE, libc::SIG_DFL) };
    let cli: Cli = svc::params::parse();
    svc::log::init(cli.log_format, &cli.log_level, "fofpidctl");
    let result = match cli.command {
        Command::Run(a) => run::exec(a),
        Command::Suite(a) => suite::exec(a),
        Command::Status(a) => status::exec(a),
        Command::Stop(a) => stop::exec(a),
        Command::Demo(a) => demo::exec(a),
        Command::Tune(a) => tune::exec(a),
        Command::Sweep(a) => sweep::exec(a),
        Command::Report(a) => report::exec(a),
        Command::SimToReal(a) => sim_to_real::exec(a),
        Command::Bench(a) => bench::exec(a),
        Command::BenchEcho(a) => bench::echo(a),
        Command::BenchSwitch(a) => bench::switch(a),
        Command::Simulate(a) => simulate::exec(a),
        Command::Inject(a) => inject::exec(a),
        Command::Switch(a) => switch::switch(a),
        Command::Set(a) => switch::set(a),
        Command::Record(a) => record::record(a),
        Command::Top(a) => watch::top(a),
        Command::Exporter(a) => watch::exporter(a),
        Command::Foxglove(a) => watch::foxglove(a),
        Command::Replay(a) => record::replay(a),
        Command::Soak(a) => soak::exec(a),
        Command::Calibrate(a) => calibrate::exec(a),
        Command::Fuzzy(a) => inspect::fuzzy(a),
        Command::FuzzySurface(a) => inspect::surface(a),
        Command::Oustaloup(a) => inspect::oustaloup(a),
        Command::Completions(a) => completions::exec(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => match e.downcast_ref::<Exit>() {
            Some(Exit(code, message)) => {
                eprintln!("{message}");
                ExitCode::from(*code)
            }
            None => {
                eprintln!("error: {e:#}");
                ExitCode::FAILURE
            }
        },
    }
}
