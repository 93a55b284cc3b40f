//! `fofpidctl calibrate`.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args as ClapArgs;
use ops::calibrate::{self, CalibrateRequest};

use super::args::stop_flag;

/// Measure how long fofpidd and plant-sim would wait for each other on this machine (a
/// lockstep exchange between a thread of each, each waiting as the service does), say which
/// deadlines would have held and which to set, and record it where both services look at start (they
/// then warn, once, when their deadline is below it). Run it before starting the services by
/// hand on a shared or virtual machine; the services' defaults (3 periods / 3 ms) are for a
/// machine that keeps a 1 kHz loop on time.
#[derive(ClapArgs, Debug)]
pub struct Args {
    /// How long to measure, s (5-3600): a longer measurement sees more of the tail.
    #[arg(long, default_value_t = 60, value_parser = clap::value_parser!(u64).range(5..=3600))]
    seconds: u64,
    /// SCHED_FIFO priority of the real-time thread, as fofpidd's `--priority` (1-99).
    #[arg(long, default_value_t = 80, value_parser = clap::value_parser!(i32).range(1..=99))]
    priority: i32,
    /// Pin the real-time thread to this CPU, as fofpidd's `--cpu` (0-1023).
    #[arg(long, value_parser = clap::value_parser!(u16).range(0..=1023))]
    cpu: Option<u16>,
    /// SCHED_FIFO priority of the plant's thread, as plant-sim's `--priority` (0-99; 0, the
    /// default, keeps the default scheduler, as plant-sim does).
    #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(i32).range(0..=99))]
    plant_priority: i32,
    /// Where to record the result; default: $FOFPID_CALIBRATION, else
    /// $XDG_STATE_HOME/fofpid/calibration.toml, else ~/.local/state/fofpid/calibration.toml,
    /// which is where fofpidd and plant-sim look.
    #[arg(long, value_name = "FILE")]
    out: Option<PathBuf>,
    /// Measure and print only; record nothing.
    #[arg(long, conflicts_with = "out")]
    no_write: bool,
    /// Print the report as JSON.
    #[arg(long)]
    json: bool,
}

pub fn exec(args: Args) -> Result<()> {
    let out = if args.no_write {
        None
    } else {
        Some(
            args.out
                .clone()
                .or_else(svc::calibration::default_path)
                .context(
                    "no place to record the calibration (no $HOME): give --out FILE or --no-write",
                )?,
        )
    };
    if let Some(p) = &out {
        if let Some(dir) = p.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)
                .with_context(|| format!("cannot create {}", dir.display()))?;
        }
        research::files::check_writable(p)?;
    }
    let stop = stop_flag()?;
    let bar = research::progress::bar(
        args.seconds,
        false,
        "{pos}/{len} s  measuring a lockstep exchange",
    );
    let r = calibrate::calibrate(
        CalibrateRequest {
            seconds: args.seconds,
            priority: args.priority,
            cpu: args.cpu.map(usize::from),
            plant_priority: args.plant_priority,
        },
        &stop,
        |s| bar.set_position(s),
    );
    bar.finish_and_clear();
    if stop.load(std::sync::atomic::Ordering::Relaxed) {
        anyhow::bail!(
            "interrupted after {} s: nothing recorded (a short measurement would understate the tail)",
            r.calibration.seconds
        );
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
    } else {
        calibrate::print(&r);
    }
    if let Some(p) = &out {
        research::files::write_atomically(p, r.calibration.to_toml().as_bytes())?;
        eprintln!(
            "recorded in {} (fofpidd and plant-sim read it at start)",
            p.display()
        );
    }
    Ok(())
}
