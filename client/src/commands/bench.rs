//! `fofpidctl bench` (alias `bench-latency`) and its hidden helper `bench-echo`.

use std::path::PathBuf;

use anyhow::{bail, Result};
use clap::Args as ClapArgs;
use ops::bench::{self, BenchOptions, Couplings, Load, OsFloor};
use shm_schema::Trigger;

use super::args::stop_flag;

/// Latency benchmark against the machine's own floors, in one invocation: the OS wake-up
/// floor (cyclictest, or a built-in sleeper when it is missing), fofpidd's free-coupled
/// trigger wake-up, the raw iceoryx2 round trip between two processes, and the lockstep round
/// trip, each for --duration seconds at 1 kHz (about 4 × duration in all), interleaved in
/// --slice second slices. Writes bench.md,
/// bench.json (with the machine), one .hgrm percentile file and one HdrHistogram V2 file
/// (.hdr, mergeable) per figure, and bench.png into --out; prints bench.md. Exits non-zero
/// when a phase failed, after writing what was measured.
#[derive(ClapArgs, Debug)]
pub struct Args {
    /// Seconds per phase (1-3600).
    #[arg(long, default_value_t = 60, value_parser = clap::value_parser!(u64).range(1..=3600))]
    duration: u64,
    /// The phases alternate in slices of this many seconds (1-3600), each floor just before
    /// its figure, so the machine's noise weighs on both alike.
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..=3600))]
    slice: u64,
    /// fofpidd's trigger in free coupling.
    #[arg(long, value_enum, default_value_t = Trigger::Timer)]
    trigger: Trigger,
    /// Which couplings to measure (each with its floor).
    #[arg(long, value_enum, default_value_t = Couplings::Both)]
    sync: Couplings,
    /// SCHED_FIFO priority of fofpidd, plant-sim and both floors (1-99).
    #[arg(long, default_value_t = 80, value_parser = clap::value_parser!(i32).range(1..=99))]
    priority: i32,
    /// CPU of fofpidd's cycle, cyclictest and the echo (0-1023) [default: 1, or 0 on one CPU].
    #[arg(long, value_parser = clap::value_parser!(u16).range(0..1024))]
    cpu: Option<u16>,
    /// CPU of plant-sim and the floor's ping (0-1023) [default: 0, or 1 when --cpu is 0].
    #[arg(long, value_parser = clap::value_parser!(u16).range(0..1024))]
    plant_cpu: Option<u16>,
    /// Background load during every phase (stress-ng; without it the run says so and goes on unloaded).
    #[arg(long, value_enum, default_value_t = Load::None)]
    load: Load,
    /// Where the OS floor comes from.
    #[arg(long, value_enum, default_value_t = OsFloor::Auto)]
    os_floor: OsFloor,
    /// Directory for the outputs (made if missing).
    #[arg(long, value_name = "DIR", default_value = "bench-results")]
    out: PathBuf,
    /// A shell command attached to the benchmark's own system for its whole length, `{ns}`
    /// replaced by the system's namespace (a watcher or the ROS 2 bridge, to see what it costs
    /// the cycle), e.g. `--attach 'fofpidctl top --plain --namespace {ns} >/dev/null'`; ended
    /// (SIGTERM to its process group) when the benchmark ends.
    #[arg(long, value_name = "CMD")]
    attach: Option<String>,
    /// Seconds (0-60) between starting --attach's command and the first phase, so that its
    /// start-up (discovery, connections) is not in the figures.
    #[arg(long, value_name = "SECONDS", default_value_t = 3, requires = "attach",
          value_parser = clap::value_parser!(u64).range(0..=60))]
    attach_settle: u64,
}

pub fn exec(args: Args) -> Result<()> {
    let cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
    let cpu = usize::from(args.cpu.unwrap_or(if cpus > 1 { 1 } else { 0 }));
    let plant_cpu = usize::from(
        args.plant_cpu
            .unwrap_or(if cpu == 0 && cpus > 1 { 1 } else { 0 }),
    );
    for (flag, c) in [("--cpu", cpu), ("--plant-cpu", plant_cpu)] {
        if c >= cpus {
            bail!("{flag} {c}: this machine has CPUs 0 to {}", cpus - 1);
        }
    }
    if cpu == plant_cpu && cpus > 1 {
        tracing::warn!(
            "--cpu and --plant-cpu are both {cpu}: the two ends of each round trip share a CPU"
        );
    }
    research::files::check_dir_writable(&args.out)?;
    let stop = stop_flag()?;
    // As a user types it: the program's name, not this machine's path to it.
    let command_line = std::iter::once("fofpidctl".to_string())
        .chain(std::env::args().skip(1))
        .collect::<Vec<_>>()
        .join(" ");
    let opts = BenchOptions {
        duration_s: args.duration,
        slice_s: args.slice,
        trigger: args.trigger,
        couplings: args.sync,
        priority: args.priority,
        cpu,
        plant_cpu,
        load: args.load,
        os_floor: args.os_floor,
        attach: args.attach,
        attach_settle_s: args.attach_settle,
    };
    let report = bench::run(opts, command_line, &stop);
    print!("{}", bench::markdown(&report));
    let written = bench::write(&report, &args.out)?;
    println!(
        "\nwrote {} files into {}",
        written.len(),
        args.out.display()
    );
    if !report.problems.is_empty() {
        bail!(
            "{} phase(s) had problems (see above); what was measured is written",
            report.problems.len()
        );
    }
    Ok(())
}

/// The raw iceoryx2 floor's answering side (started by `bench`): answers every joint state
/// in --namespace with a torque command, nothing else.
#[derive(ClapArgs, Debug)]
pub struct EchoArgs {
    /// Namespace of the floor's services.
    #[arg(long)]
    namespace: String,
    /// CPU to pin to (0-1023).
    #[arg(long, value_parser = clap::value_parser!(u16).range(0..1024))]
    cpu: u16,
    /// SCHED_FIFO priority (0-99; 0 keeps the default scheduler).
    #[arg(long, value_parser = clap::value_parser!(i32).range(0..=99))]
    priority: i32,
    /// Busy-poll this long after each answer before sleeping, µs (0-1000), as fofpidd's --spin-us.
    #[arg(long, default_value_t = 300, value_parser = clap::value_parser!(u64).range(0..=1000))]
    spin_us: u64,
}

pub fn echo(args: EchoArgs) -> Result<()> {
    let stop = stop_flag()?;
    bench::echo(
        &args.namespace,
        usize::from(args.cpu),
        args.priority,
        args.spin_us,
        &stop,
    )?;
    Ok(())
}

/// What a controller switch costs the cycle: against a system of its own, one free real-time
/// run during which fofpidd switches --switches times, bumpless, between fofpd-fopid and
/// ob-fofpid; prints the command-to-swap latency in periods and the switch period's compute
/// time (p50, p99, max) beside every period's compute time.
#[derive(clap::Args, Debug)]
pub struct SwitchArgs {
    /// Number of switches (1-10000).
    #[arg(long, default_value_t = 50, value_parser = clap::value_parser!(u64).range(1..=10_000))]
    switches: u64,
    /// Time between switches, ms (10-10000).
    #[arg(long, default_value_t = 100, value_parser = clap::value_parser!(u64).range(10..=10_000))]
    spacing_ms: u64,
    /// Print the figures as JSON.
    #[arg(long)]
    json: bool,
}

pub fn switch(args: SwitchArgs) -> Result<()> {
    let stop = super::args::stop_flag()?;
    let b = ops::bench::switching::run(
        args.switches as usize,
        std::time::Duration::from_millis(args.spacing_ms),
        &stop,
    )?;
    if args.json {
        println!("{}", serde_json::to_string(&b)?);
    } else {
        print!("{}", b.markdown());
    }
    Ok(())
}
