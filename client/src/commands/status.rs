//! `fofpidctl status`.

use anyhow::Result;
use clap::Args as ClapArgs;
use control::ControllerId;
use ops::collect::Percentiles;
use ops::connection::Connection;
use shm_schema::{figure, DaemonReply, DaemonState, PlantReply, RtState, SyncMode, WireEnum};

use super::args::NamespaceArgs;

/// The daemon's state (unconfigured / idle / running / fault), loaded controller, cycle count
/// and timing figures, and the plant's state.
#[derive(ClapArgs, Debug)]
pub struct Args {
    #[command(flatten)]
    target: NamespaceArgs,
    /// Print one JSON object (`state`, `controller`, `cycles`, `overruns` (the last run's), `overruns_total`, `trigger`,
    /// `realtime`, `rt`, `message`, `timing`, `plant` with its own `rt`). `rt` is the
    /// real-time set-up each service read back from the kernel: `policy`, `priority`,
    /// `requested_priority`, `memory_locked`, `locked_kib`, `cpus`, `cpu_dma_latency_us`,
    /// `complete`, `limits` and `problems` (what was refused, with the limit that refused it).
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
    if d.state() == Ok(DaemonState::Fault) {
        return Err(super::Exit(
            ops::collect::Outcome::Fault.exit_code(),
            format!("fofpidd is in fault: {}", d.message()),
        )
        .into());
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
            "overruns_total": d.overruns_total,
            "trigger": trigger,
            "coupling": SyncMode::from_wire(d.sync).map(|s| s.as_str()),
            "fallback_active": d.fallback_active != 0,
            "switch": super::run::switch_json(&d.switch),
            "realtime": d.realtime != 0,
            "rt": rt_json(&d.rt),
            "message": message,
            "timing": t,
            "plant": p.map(|p| serde_json::json!({
                "state": p.state().map_or("unknown", |s| s.as_str()),
                "tick": p.tick,
                "late": p.late,
                "missing": p.missing,
                "message": p.message(),
                // The plant file of the run set up (or plant-sim's own); null: the ideal arm.
                "plant_file": p.plant_file(),
                "rt": rt_json(&p.rt),
            })),
        });
        println!("{v}");
        return;
    }
    println!(
        "fofpidd: {state}, controller {controller}, {} cycles, {} overruns in the last run ({} since it started)",
        d.cycles, d.overruns, d.overruns_total
    );
    // The coupling in force: lockstep cycles are driven by each state, whatever the trigger.
    let mut line = match SyncMode::from_wire(d.sync) {
        Some(SyncMode::Lockstep) => {
            "  coupling lockstep (each joint state drives a cycle)".to_string()
        }
        Some(SyncMode::Free) => format!("  coupling free, trigger {trigger}"),
        None => format!("  no run yet; free-coupling trigger {trigger}"),
    };
    if d.fallback_active != 0 {
        line += "; the FALLBACK controller runs in place of the loaded one";
    }
    if !message.is_empty() {
        line += &format!("; {message}");
    }
    println!("{line}");
    print_rt(&d.rt);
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
                "plant-sim: {}, state {}, late {}, missing {}{}",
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
    if let Some(p) = p {
        println!(
            "  plant: {}",
            super::run::plant_text(p.plant_file().as_deref())
        );
        print_rt(&p.rt);
    }
}

/// The real-time set-up a service read back, and what of the request was refused and why.
fn print_rt(rt: &RtState) {
    if rt.known == 0 {
        println!("  real-time set-up: not reported");
        return;
    }
    let degraded = if rt.complete != 0 { "" } else { "DEGRADED: " };
    println!("  real-time set-up: {degraded}{}", rt.summary());
    for p in rt.problems() {
        println!("    refused: {p}");
    }
}

fn rt_json(rt: &RtState) -> serde_json::Value {
    if rt.known == 0 {
        return serde_json::Value::Null;
    }
    let limit = |v: u64| {
        if v == u64::MAX {
            serde_json::json!("unlimited")
        } else {
            serde_json::json!(v)
        }
    };
    serde_json::json!({
        "policy": rt.policy_name(),
        "priority": rt.priority,
        "requested_priority": rt.requested_priority,
        "lock_requested": rt.lock_requested != 0,
        "memory_locked": rt.memory_locked != 0,
        "locked_kib": rt.locked_kib,
        "cpus": rt.cpus(),
        "cpu_dma_latency_us": (rt.dma_latency_us >= 0).then_some(rt.dma_latency_us),
        "threads": rt.threads,
        "complete": rt.complete != 0,
        "limits": {
            "rtprio": limit(rt.rlimit_rtprio),
            "memlock_bytes": limit(rt.rlimit_memlock),
            "cap_sys_nice": rt.caps & 1 != 0,
            "cap_ipc_lock": rt.caps & 2 != 0,
        },
        "summary": rt.summary(),
        "problems": rt.problems(),
    })
}
