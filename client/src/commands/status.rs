//! `fofpidctl status`.

use anyhow::Result;
use clap::Args as ClapArgs;
use control::ControllerId;
use ops::collect::Percentiles;
use ops::connection::Connection;
use shm_schema::{figure, DaemonReply, PlantReply};

use super::args::NamespaceArgs;

/// The daemon's state (unconfigured / idle / running / fault), loaded controller, cycle count
/// and timing figures, and the plant's state.
#[derive(ClapArgs, Debug)]
pub struct Args {
    #[command(flatten)]
    target: NamespaceArgs,
    /// Print one JSON object (`state`, `controller`, `cycles`, `overruns`, `trigger`,
    /// `realtime`, `message`, `timing`, `plant`).
    #[arg(long)]
    json: bool,
}

pub fn exec(args: Args) -> Result<()> {
    let conn = Connection::open(&args.target.namespace)?;
    let d = conn.daemon_status()?;
    let p = conn.plant_status();
    print_status(&d, p.as_ref().ok(), args.json);
    if let Err(e) = p {
        tracing::warn!("{e}");
    }
    Ok(())
}

fn print_status(d: &DaemonReply, p: Option<&PlantReply>, json: bool) {
    let state = d.state().map_or("unknown", |s| s.as_str());
    let controller = ControllerId::from_code(d.controller).map_or("none", |c| c.as_str());
    let trigger = d.trigger().map_or("?", |t| t.as_str());
    let message = d.message();
    if json {
        let t: serde_json::Map<String, serde_json::Value> = figure::NAMES
            .iter()
            .zip(d.timing.iter())
            .map(|(n, s)| {
                (
                    n.replace([' ', '-'], "_"),
                    serde_json::to_value(Percentiles::from(*s)).unwrap_or_default(),
                )
            })
            .collect();
        let v = serde_json::json!({
            "state": state,
            "controller": controller,
            "cycles": d.cycles,
            "overruns": d.overruns,
            "trigger": trigger,
            "realtime": d.realtime != 0,
            "message": message,
            "timing": t,
            "plant": p.map(|p| serde_json::json!({
                "state": p.state().map_or("unknown", |s| s.as_str()),
                "tick": p.tick,
                "late": p.late,
                "missing": p.missing,
                "message": p.message(),
            })),
        });
        println!("{v}");
        return;
    }
    println!(
        "fofpidd: {state}, controller {controller}, {} cycles, {} overruns",
        d.cycles, d.overruns
    );
    let mut line = format!(
        "  trigger {trigger} (free coupling), SCHED_FIFO {}",
        if d.realtime != 0 { "on" } else { "off" }
    );
    if !message.is_empty() {
        line += &format!("; {message}");
    }
    println!("{line}");
    let rows: Vec<(&str, Option<Percentiles>)> = figure::NAMES
        .iter()
        .zip(d.timing.iter())
        .map(|(n, s)| (*n, Some(Percentiles::from(*s))))
        .collect();
    print!("{}", ops::collect::timing_table(&rows));
    match p {
        Some(p) => {
            let msg = p.message();
            println!(
                "plant-sim: {}, tick {}, late {}, missing {}{}",
                p.state().map_or("unknown", |s| s.as_str()),
                p.tick,
                p.late,
                p.missing,
                if msg.is_empty() {
                    String::new()
                } else {
                    format!("; {msg}")
                }
            )
        }
        None => println!("plant-sim: not answering"),
    }
}
