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
/// and end. Not part of the tests; its figures are in the README.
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
    let bar = indicatif::ProgressBar::new(args.minutes * 60);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:40} {pos}/{len} s  [{elapsed_precise}, ETA {eta}]",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let req = SoakRequest {
        minutes: args.minutes,
        gains,
        stress: args.stress,
        deadline_ms: args.deadline_ms,
    };
    let r = soak::soak(&req, &stop, |s| bar.set_position(s))?;
    bar.finish_and_clear();
    let json = serde_json::to_string_pretty(&r)?;
    if let Some(p) = &args.out {
        research::files::write_or_rescue(p, json.as_bytes())?;
    }
    if args.json {
        println!("{json}");
    } else {
        soak::print(&r);
    }
    Ok(())
}
