//! `fofpidctl run`: one scenario over IPC against a running system.

use std::path::PathBuf;

use anyhow::{bail, Result};
use clap::Args as ClapArgs;
use control::GainSet;
use ops::collect::IpcRun;
use ops::connection::Connection;
use ops::ipc;
use ops::recording::{self, RunInfo};
use research::{files, results};
use serde_json::json;

use super::args::{stop_flag, ControlArgs, IpcArgs, SwitchArgs, TargetArgs};

/// Run one scenario over iceoryx2 against a running fofpidd and plant-sim, collect every
/// telemetry sample, and print ITSE, the per-joint metrics and the timing table. Exits
/// non-zero when the run is INVALID (samples lost, interrupted, a peer stalled).
#[derive(ClapArgs, Debug)]
pub struct Args {
    #[command(flatten)]
    target: TargetArgs,
    #[command(flatten)]
    ipc: IpcArgs,
    /// Print one JSON object (the `simulate` keys plus `valid`, `problems` and `timing`).
    #[arg(long)]
    json: bool,
    /// Write every sample (t, θr, θ, e, τ per joint, x, y) to this CSV file; the path is
    /// checked before the run starts.
    #[arg(long, value_name = "FILE")]
    csv: Option<PathBuf>,
    /// Record the run (telemetry, joint states, torques, and the run's controller, gains and
    /// scenario) to this MCAP file, for Foxglove or PlotJuggler and for `fofpidctl replay`.
    #[arg(long, value_name = "FILE.mcap")]
    mcap: Option<PathBuf>,
    /// A plant description file for this run: plant-sim (on this machine) reads it at setup
    /// instead of its own --plant; checked here first.
    #[arg(long, value_name = "FILE")]
    plant: Option<PathBuf>,
    #[command(flatten)]
    control: ControlArgs,
    #[command(flatten)]
    switch: SwitchArgs,
}

pub fn exec(args: Args) -> Result<()> {
    let gains = args.target.gain_set()?;
    let mut settings = args.ipc.settings(&args.control)?;
    settings.switch = args.switch.order(settings.control)?;
    // The plant file's text, checked here first and kept for the recording (`replay`).
    let mut plant_text = None;
    if let Some(p) = &args.plant {
        let text = std::fs::read_to_string(p)
            .map_err(|e| anyhow::anyhow!("--plant {}: {e}", p.display()))?;
        hardware::PlantDesc::parse(&text, &p.display().to_string())?;
        let abs = std::fs::canonicalize(p)
            .map_err(|e| anyhow::anyhow!("--plant {}: {e}", p.display()))?;
        let bytes = abs.to_string_lossy().into_owned().into_bytes();
        if bytes.len() > shm_schema::PLANT_PATH_LEN {
            bail!(
                "--plant {}: the absolute path is longer than {} bytes",
                abs.display(),
                shm_schema::PLANT_PATH_LEN
            );
        }
        settings.plant_path[..bytes.len()].copy_from_slice(&bytes);
        plant_text = Some((abs.display().to_string(), text));
    }
    for p in [&args.csv, &args.mcap].into_iter().flatten() {
        files::check_writable(p)?;
    }
    let scen = args.target.run_scenario();
    // The switch asked for, as the recording keeps it for `replay` (refused here, before any
    // connection, if the run ends first).
    let switches = args.switch.offline(settings.control, &scen)?;
    let stop = stop_flag()?;
    let conn = Connection::open(&args.ipc.target.namespace)?;
    let go = || {
        ipc::run(
            &conn,
            &gains.gains,
            &scen,
            settings,
            args.csv.is_some(),
            &stop,
        )
    };
    let out = match &args.mcap {
        None => go()?,
        Some(path) => {
            let (out, summary) =
                recording::record_during(&args.ipc.target.namespace, path, || {
                    let out = go()?;
                    let info = RunInfo {
                        controller: args.target.controller,
                        gains: gains.flat(),
                        gains_origin: gains.origin.clone(),
                        scenario: args.target.scenario,
                        ticks: scen.ticks,
                        sync: settings.sync,
                        pace: settings.pace,
                        options: settings.control,
                        valid: out.outcome.counts(),
                        itse: out.metrics.itse,
                        switches: switches.clone(),
                        plant: plant_text.clone(),
                        filters: recording::filters_wire(&gains.gains),
                        friction: gains.gains.friction_wire(),
                    };
                    Ok((out, Some(info)))
                })?;
            eprintln!("recorded {}: {}", path.display(), summary.describe());
            out
        }
    };
    if let Some(path) = &args.csv {
        results::write_trajectory_csv(path, &out.trajectory, &scen.plant)?;
    }
    // What the daemon did with the switch asked for.
    let switch = settings
        .switch
        .and_then(|_| conn.daemon_status().ok())
        .map(|r| r.switch);
    if args.json {
        let mut v = run_json(&out, &args.target, &gains);
        if let Some(r) = &switch {
            v["switch"] = switch_json(r);
        }
        println!("{v}");
    } else {
        print_run(&out, &args.target, &gains);
        if let Some(r) = &switch {
            println!("  switch: {}", ops::switch::describe(r));
        }
    }
    let o = out.outcome;
    if o.exit_code() != 0 {
        return Err(super::Exit(
            o.exit_code(),
            format!(
                "the run is {} (exit {}): {}",
                o.as_str().to_uppercase(),
                o.exit_code(),
                out.problems.join("; ")
            ),
        )
        .into());
    }
    Ok(())
}

pub fn run_json(run: &IpcRun, target: &TargetArgs, gains: &GainSet) -> serde_json::Value {
    let mut v = results::metrics_json(&run.metrics);
    v["controller"] = json!(target.controller.as_str());
    v["scenario"] = json!(target.scenario.as_str());
    // The run time asked for (the scenario's, or --duration's), s.
    v["duration_s"] = json!(target.run_seconds());
    v["gains"] = json!(gains.origin);
    // The plant file plant-sim ran it on (this run's --plant, or its own), null: the ideal arm.
    v["plant"] = json!(run.plant);
    // VALID: it counts as the controller's result (a true divergence included, SPEC §9).
    v["valid"] = json!(run.outcome.counts());
    v["outcome"] = json!(run.outcome.as_str());
    v["exit_code"] = json!(run.outcome.exit_code());
    v["measurement_complete"] = json!(run.timing.valid);
    v["daemon_fault"] = json!(run
        .daemon_fault
        .map(|(c, seq)| json!({"cause": c.as_str(), "seq": seq})));
    v["fallback"] = json!(run.fallback);
    v["problems"] = json!(run.problems);
    // A fault the daemon cannot see still shows here (the plant flags the states it shaped).
    v["plant_fault"] = json!(run.plant_fault);
    v["samples"] = json!(run.metrics.samples);
    // The telemetry samples the daemon flagged as a switch of controller or gains.
    v["switched_at"] = json!(run
        .switched_at
        .iter()
        .map(|(seq, t)| json!({"seq": seq, "t": t}))
        .collect::<Vec<_>>());
    v["timing"] = serde_json::to_value(&run.timing).unwrap_or_default();
    v
}

/// A switch record as JSON (`fofpidctl run --json`, `switch --json`).
pub fn switch_json(r: &shm_schema::SwitchRecord) -> serde_json::Value {
    let name = |c| control::ControllerId::from_code(c).map(|c| c.as_str());
    json!({
        "count": r.count,
        "from": name(r.from),
        "to": name(r.to),
        "transfer": <shm_schema::TransferKind as shm_schema::WireEnum>::from_wire(r.transfer).map(|t| t.as_str()),
        "ramp_periods": r.ramp_periods,
        "gains_only": r.gains_only != 0,
        "unmatched_joints": (0..3).filter(|j| r.unmatched & (1 << j) != 0).map(|j| j + 1).collect::<Vec<_>>(),
        "seq": r.seq,
        "t": r.t,
        "latency_periods": r.applied_ns.saturating_sub(r.requested_ns) as f64 / arm::PERIOD_NS as f64,
        "compute_ns": r.compute_ns,
        "description": ops::switch::describe(r),
    })
}

/// How `run` and `status` name a plant file, or its absence.
pub fn plant_text(file: Option<&str>) -> String {
    file.map_or("the ideal arm (no plant file)".to_string(), |f| {
        format!("plant file {f}")
    })
}

pub fn print_run(run: &IpcRun, target: &TargetArgs, gains: &GainSet) {
    let title = format!(
        "{} on {} (gains {}), over IPC",
        target.controller,
        target.scenario_title(),
        gains.origin
    );
    print!("{}", results::metrics_table(&title, &run.metrics));
    print!("{}", ops::collect::run_timing_table(&run.timing));
    println!("  plant: {}", plant_text(run.plant.as_deref()));
    println!(
        "  verdict: {} (exit {})",
        run.outcome.as_str().to_uppercase(),
        run.outcome.exit_code()
    );
    for p in &run.problems {
        println!("  problem: {p}");
    }
}
