//! `fofpidctl inject`: a fault on cue in the running plant-sim's current run.

use anyhow::{bail, Result};
use clap::builder::{PossibleValuesParser, TypedValueParser};
use clap::{Args as ClapArgs, ValueEnum};
use hardware::FaultKind;
use ops::connection::Connection;
use shm_schema::{DaemonCommand, DaemonFault, DaemonRequest, PlantCommand, PlantRequest, WireEnum};

/// The daemon-side fault: fofpidd's next controller output made NaN.
const CONTROLLER_NAN: &str = "controller-nan";

/// A fault of the plant's, or fofpidd's `controller-nan`.
#[derive(Clone, Copy, Debug)]
enum Kind {
    Plant(FaultKind),
    ControllerNan,
}

fn kinds() -> impl TypedValueParser<Value = Kind> {
    let mut names: Vec<clap::builder::PossibleValue> = FaultKind::value_variants()
        .iter()
        .filter_map(|k| k.to_possible_value())
        .collect();
    names.push(clap::builder::PossibleValue::new(CONTROLLER_NAN));
    PossibleValuesParser::new(names).map(|s: String| {
        if s == CONTROLLER_NAN {
            Kind::ControllerNan
        } else {
            FaultKind::from_str(&s, false).map_or(Kind::ControllerNan, Kind::Plant)
        }
    })
}

use super::args::{number_in, NamespaceArgs};

/// Inject a fault into the running plant-sim's current run (set up or in progress), at run
/// time --at (default: now) for --for seconds (default: to the end of the run). What fofpidd
/// does about each is in the README ("Use it as a hardware stand-in"); schedule faults for
/// offline and later runs with [[fault]] in a plant file instead.
#[derive(ClapArgs, Debug)]
pub struct Args {
    #[command(flatten)]
    target: NamespaceArgs,
    /// Which fault: sensor-freeze, spike, nan, dropout, torque-loss or payload in the plant's
    /// states and drives, or controller-nan: fofpidd's next controller output is NaN (needs
    /// fofpidd --allow-inject; shows the configured [fallback] taking over, or the fault).
    #[arg(long, value_parser = kinds())]
    fault: Kind,
    /// Joint 1-3 (ignored by dropout).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=3))]
    joint: u32,
    /// Start, seconds of run time (0-86400); default: now.
    #[arg(long, value_parser = seconds)]
    at: Option<f64>,
    /// Duration, seconds (0.001-86400); default: to the end of the run.
    #[arg(long = "for", value_parser = seconds_positive)]
    for_s: Option<f64>,
    /// Spike size in rad (default 20) or payload in kg (default 0.05); -1000 to 1000.
    #[arg(long, value_parser = value)]
    value: Option<f64>,
}

fn seconds(s: &str) -> Result<f64, String> {
    number_in(s, 0.0, 86_400.0)
}
fn seconds_positive(s: &str) -> Result<f64, String> {
    number_in(s, 1e-3, 86_400.0)
}
fn value(s: &str) -> Result<f64, String> {
    number_in(s, -1e3, 1e3)
}

pub fn exec(args: Args) -> Result<()> {
    let conn = Connection::open(&args.target.namespace)?;
    let kind = match args.fault {
        Kind::Plant(k) => k,
        Kind::ControllerNan => {
            let r = conn.daemon(DaemonRequest {
                fault: DaemonFault::NanOutput.to_wire(),
                ..DaemonRequest::command(DaemonCommand::Inject)
            })?;
            if r.ok == 0 {
                bail!("fofpidd refused the fault: {}", r.message());
            }
            println!("fofpidd: the controller's next output will be NaN");
            return Ok(());
        }
    };
    let req = PlantRequest {
        fault_kind: kind.code(),
        fault_joint: args.joint - 1,
        fault_at_s: args.at.unwrap_or(-1.0),
        fault_for_s: args.for_s.unwrap_or(f64::INFINITY),
        fault_value: args.value.unwrap_or(kind.default_value()),
        ..PlantRequest::command(PlantCommand::Inject)
    };
    let r = conn.plant(req)?;
    if r.ok == 0 {
        bail!("plant-sim refused the fault: {}", r.message());
    }
    println!("{}", r.message());
    Ok(())
}
