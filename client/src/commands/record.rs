//! `fofpidctl record` and `fofpidctl replay`.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{bail, Result};
use clap::Args as ClapArgs;
use ops::recording::{self, Recording};

use super::args::{stop_flag, NamespaceArgs};

/// Record a running system's telemetry, joint states and torque commands to an MCAP file
/// (JSON messages with a JSON Schema per channel: Foxglove and PlotJuggler show named
/// fields). Log time is each message's publish time; sequence numbers are kept and every gap
/// is reported. Once subscribed it logs `recording NS into FILE: subscribed` (at info): every
/// message published from then on is recorded, so a script can wait for that line before it
/// starts a run. Runs until --duration or Ctrl-C; the file appears complete or not at all.
#[derive(ClapArgs, Debug)]
pub struct RecordArgs {
    #[command(flatten)]
    target: NamespaceArgs,
    /// The MCAP file to write.
    #[arg(long, value_name = "FILE.mcap")]
    out: PathBuf,
    /// Stop after this many seconds (0.1-604800); without it, at Ctrl-C.
    #[arg(long, value_parser = duration_s)]
    duration: Option<f64>,
}

fn duration_s(s: &str) -> Result<f64, String> {
    let v: f64 = s
        .parse()
        .map_err(|_| format!("`{s}` is not a number of seconds"))?;
    if !(0.1..=604_800.0).contains(&v) {
        return Err(format!("{v} is outside 0.1 to 604800 s"));
    }
    Ok(v)
}

pub fn record(args: RecordArgs) -> Result<()> {
    research::files::check_writable(&args.out)?;
    let stop = stop_flag()?;
    let s = recording::record(
        &args.target.namespace,
        &args.out,
        args.duration.map(Duration::from_secs_f64),
        &stop,
    )?;
    println!("recorded {}: {}", args.out.display(), s.describe());
    if s.gaps() > 0 {
        bail!(
            "{} gap(s) in the sequence numbers: the recorder fell behind and samples were lost",
            s.gaps()
        );
    }
    Ok(())
}

/// Re-run a lockstep run recorded with `fofpidctl run --mcap` offline (same controller, exact
/// gains, scenario and options) and say whether every telemetry sample matches bit for bit.
/// Exits non-zero when it does not.
#[derive(ClapArgs, Debug)]
pub struct ReplayArgs {
    /// The MCAP file.
    file: PathBuf,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
    /// The plant file the run's plant-sim used (its own --plant): the replay runs on it, as
    /// `simulate --plant` does. A recording made with `run --plant FILE --mcap` holds its file
    /// and needs none.
    #[arg(long, value_name = "FILE")]
    plant: Option<PathBuf>,
    /// The controller's model fofpidd ran with (its --nominal FILE), as `simulate --nominal`.
    #[arg(long, value_name = "FILE")]
    nominal: Option<PathBuf>,
}

pub fn replay(args: ReplayArgs) -> Result<()> {
    let plant = args
        .plant
        .as_deref()
        .map(hardware::PlantDesc::read_offline)
        .transpose()?;
    let nominal = args
        .nominal
        .as_deref()
        .map(hardware::PlantDesc::read_nominal)
        .transpose()?;
    let rec = Recording::read(&args.file)?;
    let r = recording::replay(&rec, plant, nominal)?;
    if args.json {
        println!("{}", serde_json::to_string(&r)?);
    } else {
        println!(
            "{} on {}: {} samples recorded, {} offline, on {}",
            r.controller,
            r.scenario,
            r.recorded_samples,
            r.samples,
            r.plant.as_deref().unwrap_or("the ideal arm")
        );
        if let Some(end) = &r.ended_early {
            println!("the recorded run ended early, {end}: no offline run ends so");
        }
        match (&r.difference, &r.ended_early) {
            (None, None) => println!("replay matches the recording bit for bit"),
            (None, Some(_)) => println!(
                "its {} samples before that match offline bit for bit",
                r.compared_samples
            ),
            (Some(d), _) => println!("replay differs: {d}"),
        }
        match (r.itse_recorded, r.itse_offline, &r.ended_early) {
            (Some(a), Some(b), None) => println!("ITSE recorded {a:e}, offline {b:e}"),
            (Some(a), Some(b), Some(_)) => {
                println!("ITSE recorded {a:e} (the part that ran), offline {b:e} (the whole run)")
            }
            _ => {}
        }
    }
    match (&r.difference, &r.ended_early) {
        (None, None) => {}
        (None, Some(_)) => bail!(
            "the recording is of a run that ended early: its {} samples before the end match \
             offline bit for bit; the rest never ran",
            r.compared_samples
        ),
        (Some(_), _) if r.plant.is_none() => bail!(
            "the replay does not match the recording (replayed on the ideal arm: if the run's \
             plant-sim read a plant file, give it with --plant FILE)"
        ),
        (Some(_), _) => bail!("the replay does not match the recording"),
    }
    Ok(())
}
