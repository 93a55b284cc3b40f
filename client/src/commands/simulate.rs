//! `fofpidctl simulate`.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args as ClapArgs;
use research::{files, results};
use serde_json::json;

use super::args::{ControlArgs, SwitchArgs, TargetArgs};

/// Run one scenario in this process (plant and controller in one loop, SPEC §4) and print
/// ITSE and the per-joint rise time, settling time and overshoot.
#[derive(ClapArgs, Debug)]
pub struct Args {
    #[command(flatten)]
    target: TargetArgs,
    /// Print one JSON object (`itse`, `divergent`, `stop_s`, `joints`, ...) instead of the table.
    #[arg(long)]
    json: bool,
    /// Write every sample (t, θr, θ, e, τ per joint, x, y) to this CSV file.
    #[arg(long, value_name = "FILE")]
    csv: Option<PathBuf>,
    /// Plant description file (arm, sensors, actuators, friction), as plant-sim's --plant:
    /// the run is what plant-sim with that file and fofpidd give in lockstep, to the bit.
    #[arg(long, value_name = "FILE")]
    plant: Option<PathBuf>,
    /// The controller's model (feedback linearisation) from this file's [arm] instead of
    /// Table I's, as fofpidd's --nominal: model mismatch on purpose.
    #[arg(long, value_name = "FILE")]
    nominal: Option<PathBuf>,
    #[command(flatten)]
    control: ControlArgs,
    #[command(flatten)]
    switch: SwitchArgs,
}

pub fn exec(args: Args) -> Result<()> {
    let gains = args.target.gain_set()?;
    if let Some(p) = &args.csv {
        files::check_writable(p)?;
    }
    let (id, sid) = (args.target.controller, args.target.scenario);
    let named = args.target.scenario_title();
    let nominal = match &args.nominal {
        Some(p) => Some(hardware::PlantDesc::read_nominal(p)?),
        None => None,
    };
    let desc = match &args.plant {
        Some(p) => Some(hardware::PlantDesc::read_offline(p)?),
        None => None,
    };
    let rig = engine::Rig {
        hardware: desc,
        nominal,
    };
    // A compensation for friction the plant does not have pushes the arm instead: say so.
    if gains.gains.compensates_friction() && desc.is_none_or(|d| d.friction.is_none()) {
        eprintln!(
            "note: {} compensates joint friction (its friction_* keys) but this plant has none: \
             the compensation acts as a disturbance here (take the keys out for a frictionless arm)",
            gains.origin
        );
    }
    // The scenario on the rig's arm (for the trajectory's end-effector positions).
    let base = args.target.run_scenario();
    let scen = rig.scenario(&base);
    let switches = args.switch.offline(args.control.options(), &base)?;
    let out = if switches.is_empty() {
        engine::simulate(
            &gains.gains,
            &base,
            &rig,
            args.control.options(),
            args.csv.is_some(),
        )
    } else {
        engine::simulate_switched(
            &gains.gains,
            &base,
            &rig,
            args.control.options(),
            &switches,
            args.csv.is_some(),
        )
    };
    let figures = desc.map(|d| results::PlantFigures {
        measured_itse: out.metrics.itse,
        true_itse: out.true_itse,
        sensor_floor: engine::sensor_floor(&d, &base),
    });
    // A nominal model alone runs on the ideal plant, and says so.
    let desc = desc.or_else(|| nominal.map(|_| hardware::PlantDesc::ideal()));
    if let Some(path) = &args.csv {
        results::write_trajectory_csv(path, &out.trajectory, &scen.plant)?;
    }
    if args.json {
        let mut v = results::metrics_json(&out.metrics);
        v["controller"] = json!(id.as_str());
        v["scenario"] = json!(sid.as_str());
        // The run time asked for (the scenario's, or --duration's), s.
        v["duration_s"] = json!(args.target.run_seconds());
        v["gains"] = json!(gains.origin);
        if let Some(d) = &desc {
            v["plant"] = json!(d.describe());
        }
        if let Some(a) = nominal {
            v["nominal"] = json!({"masses": a.m, "lengths": a.l, "gravity": a.g});
        }
        if let Some(f) = &figures {
            v["plant_figures"] = f.json();
        }
        println!("{v}");
    } else {
        let title = match &desc {
            Some(d) => format!(
                "{id} on {named} (gains {}), offline, plant: {}",
                gains.origin,
                d.describe()
            ),
            None => format!("{id} on {named} (gains {}), offline", gains.origin),
        };
        print!("{}", results::metrics_table(&title, &out.metrics));
        if let Some(f) = &figures {
            println!("  {}", f.line());
        }
        if let Some(p) = &args.csv {
            println!("  trajectory: {}", p.display());
        }
    }
    Ok(())
}
