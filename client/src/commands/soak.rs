//! `fofpidctl soak`.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args as ClapArgs;
use control::{ControllerId, GainSet};
use ops::soak::{self, SoakRequest};

use super::args::{stop_flag, GAINS_HELP};

/// Soak test: N minutes at 1 kHz in free coupling against a system of its own (the daemon
/// pinned to CPU 1), run after run, optionally with stress-ng on the other core. Reports
/// overruns, faults, telemetry gaps, timing percentiles and both processes' memory at start
/// and end. With --chaos: short runs, each with one fault from a seeded schedule (every
/// inject kind, SIGSTOP of either service below and above its deadline, SIGKILL of either
/// service, restarted, or of the client, a command flood, or none), each verdict checked;
/// exits non-zero if any was wrong or any step hung. Its figures are in the README.
#[derive(ClapArgs, Debug)]
pub struct Args {
    /// How long, minutes (1-1440).
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..=1440))]
    minutes: u64,
    /// Load the other core (CPU 0) with `stress-ng --cpu 1` (says so when it is not installed).
    #[arg(long)]
    stress: bool,
    /// Controller.
    #[arg(long, value_enum, default_value_t = ControllerId::FofpdI)]
    controller: ControllerId,
    #[arg(long, default_value = "tuned", help = GAINS_HELP)]
    gains: String,
    /// Deadlines of the services, ms (1-1000); default: theirs (3 periods / 3 ms), so every
    /// deadline the machine misses shows as a fault.
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=1000))]
    deadline_ms: Option<u64>,
    /// SCHED_FIFO priority of both services of the soak's system (1-99): fofpidd's cycle
    /// thread and plant-sim's loop; default: theirs (80 for the cycle, the default scheduler
    /// for the plant). Above another real-time system's on the same cores, that system's
    /// lockstep runs cannot starve the soak's.
    #[arg(long, value_parser = clap::value_parser!(u8).range(1..=99))]
    priority: Option<u8>,
    /// A chaos soak: a seeded random fault in each run, every verdict checked.
    #[arg(long)]
    chaos: bool,
    /// Seed of the chaos schedule (0-2^64-1): the same seed, the same faults in the same order.
    #[arg(long, default_value_t = 1, requires = "chaos")]
    seed: u64,
    /// Stop the chaos soak after this many runs (1-100000), or at --minutes if that comes
    /// first: the schedule's first N faults whatever the machine's speed, so that a seed and a
    /// count name exactly the faults done (seed 71011's first 16 runs hold every kind).
    #[arg(long, requires = "chaos", value_parser = clap::value_parser!(u64).range(1..=100_000))]
    runs: Option<u64>,
    /// Run time of each chaos run, s (1-60).
    #[arg(long, default_value_t = 3, requires = "chaos", value_parser = clap::value_parser!(u64).range(1..=60))]
    run_seconds: u64,
    /// Print the report as JSON.
    #[arg(long)]
    json: bool,
    /// Also write the JSON report to this file (checked before the soak starts).
    #[arg(long, value_name = "FILE")]
    out: Option<PathBuf>,
}

pub fn exec(args: Args) -> Result<()> {
    let gains = GainSet::resolve(&args.gains, args.controller)?;
    if let Some(p) = &args.out {
        research::files::check_writable(p)?;
    }
    let stop = stop_flag()?;
    if args.chaos {
        return chaos(&args, &stop);
    }
    let bar = research::progress::bar(
        args.minutes * 60,
        false,
        "{pos}/{len} s  [{elapsed_precise}, ETA {eta}]",
    );
    let req = SoakRequest {
        minutes: args.minutes,
        gains,
        stress: args.stress,
        deadline_ms: args.deadline_ms,
        priority: args.priority,
    };
    let r = soak::soak(&req, &stop, |s| bar.set_position(s))?;
    bar.finish_and_clear();
    emit(&args, &r, soak::print)
}

/// The report: to `--out` (kept even if printing fails), then as JSON or text.
fn emit<T: serde::Serialize>(args: &Args, r: &T, print: impl Fn(&T)) -> Result<()> {
    let json = serde_json::to_string_pretty(r)?;
    if let Some(p) = &args.out {
        research::files::write_or_rescue(p, json.as_bytes())?;
    }
    if args.json {
        println!("{json}");
    } else {
        print(r);
    }
    Ok(())
}

fn chaos(args: &Args, stop: &std::sync::atomic::AtomicBool) -> Result<()> {
    use ops::chaos::{self, ChaosRequest};
    // The services' deadlines: given, else what this machine was measured to need, else the
    // 100 ms the systems fofpidctl starts for itself use.
    let deadline_ms = match args.deadline_ms {
        Some(d) => d,
        None => svc::calibration::default_path()
            .and_then(|p| svc::calibration::Calibration::read(&p).ok().flatten())
            .map_or(ops::launch::PRIVATE_DEADLINE_MS, |c| {
                c.state_periods.max(c.torque_ms)
            }),
    };
    let limit = match args.runs {
        Some(n) => format!("{n} runs (at most {} min)", args.minutes),
        None => format!("{} min", args.minutes),
    };
    eprintln!(
        "chaos soak: {limit}, seed {}, deadlines {deadline_ms} ms, runs of {} s, {}",
        args.seed,
        args.run_seconds,
        ops::launch::priority_text(args.priority)
    );
    // The bar counts what ends the soak: runs when they are limited, else seconds.
    let bar = match args.runs {
        Some(n) => research::progress::bar(n, false, "{pos}/{len} runs  {msg}"),
        None => research::progress::bar(args.minutes * 60, false, "{pos}/{len} s  {msg}"),
    };
    let req = ChaosRequest {
        minutes: args.minutes as f64,
        runs: args.runs,
        seed: args.seed,
        deadline_ms,
        run_s: args.run_seconds as f64,
        priority: args.priority,
    };
    let r = chaos::soak(&req, stop, |n, s| match args.runs {
        Some(_) => bar.set(n, format!("{s} s")),
        None => bar.set(s, format!("{n} runs")),
    })?;
    bar.finish_and_clear();
    emit(args, &r, chaos::print)?;
    let wrong = r.episodes.len() - r.right();
    if wrong > 0 || r.hangs() > 0 {
        let runs = args.runs.map_or(String::new(), |n| format!(" --runs {n}"));
        anyhow::bail!(
            "{wrong} of {} verdicts wrong, {} hangs (seed {}: `fofpidctl soak --chaos --minutes {}{runs} --seed {}` replays the schedule)",
            r.episodes.len(),
            r.hangs(),
            r.seed,
            args.minutes,
            r.seed
        );
    }
    Ok(())
}
