//! `demo`, `suite` and `status`: the commands built on [`crate::ipc`].

use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use fofpidd::{ControlOptions, ControllerId, GainSet};
use indicatif::{ProgressBar, ProgressStyle};
use plant_sim::ScenarioId;
use shm_schema::*;

use crate::ipc::{self, Connection, IpcRun, Percentiles, RunSettings};

/// A workspace binary next to the running `fofpidctl`.
pub fn sibling(name: &str) -> Result<PathBuf> {
    let exe = std::env::current_exe().context("locating fofpidctl")?;
    let p = exe.with_file_name(name);
    if !p.exists() {
        bail!("{} not found next to fofpidctl; build the whole workspace first: `cargo build --release`", p.display());
    }
    Ok(p)
}

/// Child processes that are shut down (then killed, if they must be) when dropped.
pub struct Children {
    conn: Option<Connection>,
    kids: Vec<(String, Child, PathBuf)>,
}

impl Children {
    fn spawn(&mut self, name: &str, namespace: &str, extra: &[&str]) -> Result<()> {
        let log =
            std::env::temp_dir().join(format!("fofpidctl-demo-{}-{name}.log", std::process::id()));
        let file =
            std::fs::File::create(&log).with_context(|| format!("creating {}", log.display()))?;
        let child = Command::new(sibling(name)?)
            .args(["--namespace", namespace])
            .args(extra)
            .stdin(Stdio::null())
            .stdout(file.try_clone()?)
            .stderr(file)
            .spawn()
            .with_context(|| format!("starting {name}"))?;
        self.kids.push((name.to_string(), child, log));
        Ok(())
    }
}

impl Drop for Children {
    fn drop(&mut self) {
        if let Some(conn) = &self.conn {
            let _ = conn.shutdown_both();
        }
        let deadline = Instant::now() + Duration::from_secs(3);
        for (name, child, log) in &mut self.kids {
            loop {
                match child.try_wait() {
                    Ok(Some(status)) => {
                        if !status.success() {
                            eprintln!("{name} exited with {status}; its log: {}", log.display());
                        } else {
                            let _ = std::fs::remove_file(&*log);
                        }
                        break;
                    }
                    Ok(None) if Instant::now() < deadline => {
                        std::thread::sleep(Duration::from_millis(20))
                    }
                    _ => {
                        eprintln!(
                            "{name} did not stop in time; killing it (log: {})",
                            log.display()
                        );
                        let _ = child.kill();
                        let _ = child.wait();
                        break;
                    }
                }
            }
        }
    }
}

impl Children {
    /// Starts `plant-sim` and `fofpidd` (with `daemon_args`) in a private namespace and waits
    /// until both answer. Dropping the result shuts both down.
    pub fn start_system(daemon_args: &[&str]) -> Result<(Connection, Children)> {
        let ns = format!("demo-{}", std::process::id());
        let mut kids = Children {
            conn: None,
            kids: Vec::new(),
        };
        kids.spawn("plant-sim", &ns, &[])?;
        kids.spawn("fofpidd", &ns, daemon_args)?;
        let conn = Connection::open(&ns)?;
        kids.wait_ready(&conn)?;
        kids.conn = Some(Connection::open(&ns)?);
        eprintln!("plant-sim and fofpidd running in namespace `{ns}`");
        Ok((conn, kids))
    }

    fn wait_ready(&mut self, conn: &Connection) -> Result<()> {
        let deadline = Instant::now() + Duration::from_secs(10);
        loop {
            match (conn.daemon_status(), conn.plant_status()) {
                (Ok(_), Ok(_)) => break,
                (d, p) if Instant::now() > deadline => {
                    let why = d
                        .err()
                        .or(p.err())
                        .map(|e| e.to_string())
                        .unwrap_or_default();
                    bail!("plant-sim and fofpidd did not come up within 10 s: {why}");
                }
                _ => std::thread::sleep(Duration::from_millis(50)),
            }
            for (name, child, log) in &mut self.kids {
                if let Ok(Some(status)) = child.try_wait() {
                    bail!(
                        "{name} exited during start-up ({status}); its log: {}",
                        log.display()
                    );
                }
            }
        }
        Ok(())
    }
}

/// Starts `plant-sim` and `fofpidd` in a private namespace, runs one scenario in lockstep, and
/// stops both children, also on Ctrl-C.
pub fn demo(
    gains: &GainSet,
    scenario: ScenarioId,
    pace: Pace,
    stop: &AtomicBool,
) -> Result<IpcRun> {
    let (conn, kids) = Children::start_system(&[])?;
    eprintln!(
        "demo: {} on {} at 1 kHz ({}), lockstep",
        gains.controller,
        scenario,
        pace.as_str()
    );
    let settings = RunSettings {
        sync: SyncMode::Lockstep,
        pace,
        control: ControlOptions::default(),
    };
    let run = ipc::run(&conn, gains, &scenario.scenario(), settings, false, stop);
    drop(kids);
    run
}

/// All 8 controllers × 5 scenarios over IPC; returns the Markdown table.
pub fn suite(
    conn: &Connection,
    gains: &str,
    settings: RunSettings,
    stop: &AtomicBool,
) -> Result<String> {
    let total = (ControllerId::ALL.len() * ScenarioId::ALL.len()) as u64;
    let bar = ProgressBar::new(total);
    bar.set_style(
        ProgressStyle::with_template(
            "{bar:40} {pos}/{len} runs  {msg}  [{elapsed_precise}, ETA {eta}]",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let mut rows = Vec::new();
    for id in ControllerId::ALL {
        let set = GainSet::resolve(gains, id)?;
        let mut cells = Vec::new();
        for sid in ScenarioId::ALL {
            bar.set_message(format!("{id} / {sid}"));
            if stop.load(std::sync::atomic::Ordering::Relaxed) {
                bar.abandon_with_message("interrupted");
                bail!("interrupted after {} of {total} runs", bar.position());
            }
            let run = ipc::run(conn, &set, &sid.scenario(), settings, false, stop)?;
            cells.push(cell(&run));
            bar.inc(1);
        }
        rows.push(format!("| {id} | {} |", cells.join(" | ")));
    }
    bar.finish_with_message("done");
    let header = format!(
        "| controller | {} |\n|---|{}",
        ScenarioId::ALL
            .iter()
            .map(|s| s.as_str())
            .collect::<Vec<_>>()
            .join(" | "),
        "---|".repeat(ScenarioId::ALL.len())
    );
    Ok(format!(
        "ITSE over IPC ({} / {}), gains `{gains}`; \"div. @ t\" = diverged at t s\n\n{header}\n{}",
        settings.sync.as_str(),
        settings.pace.as_str(),
        rows.join("\n")
    ))
}

fn cell(run: &IpcRun) -> String {
    if !run.timing.valid {
        return "INVALID".into();
    }
    match (run.metrics.itse, run.metrics.stop_s) {
        (Some(x), _) => format!("{x:.3e}"),
        (None, Some(t)) => format!("div. @ {t:.3}"),
        _ => "n/a".into(),
    }
}

/// Prints `status`.
pub fn print_status(d: &DaemonReply, p: Option<&PlantReply>, json: bool) {
    let state = DaemonState::from_u32(d.state).map_or("unknown", |s| s.as_str());
    let controller = ControllerId::from_code(d.controller).map_or("none", |c| c.as_str());
    let names = timing::NAMES;
    if json {
        let t: serde_json::Map<String, serde_json::Value> = names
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
            "trigger": Trigger::from_u32(d.trigger).map_or("?", |t| t.as_str()),
            "realtime": d.realtime != 0,
            "message": message(&d.message),
            "timing": t,
            "plant": p.map(|p| serde_json::json!({"state": plant_state::name(p.state), "tick": p.tick, "late": p.late, "missing": p.missing, "message": message(&p.message)})),
        });
        println!("{v}");
        return;
    }
    println!(
        "fofpidd: {state}, controller {controller}, {} cycles, {} overruns",
        d.cycles, d.overruns
    );
    println!(
        "  trigger {} (free coupling), SCHED_FIFO {}; {}",
        Trigger::from_u32(d.trigger).map_or("?", |t| t.as_str()),
        if d.realtime != 0 { "on" } else { "off" },
        message(&d.message)
    );
    let rows: Vec<(&str, Option<Percentiles>)> = names
        .iter()
        .zip(d.timing.iter())
        .map(|(n, s)| (*n, Some(Percentiles::from(*s))))
        .collect();
    print!("{}", crate::results::timing_table(&rows));
    match p {
        Some(p) => println!(
            "plant-sim: {}, tick {}, late {}, missing {}; {}",
            plant_state::name(p.state),
            p.tick,
            p.late,
            p.missing,
            message(&p.message)
        ),
        None => println!("plant-sim: not answering"),
    }
}
