//! Runs over IPC beyond a single one: `demo` (a system of its own, one run) and `suite` (all
//! 8 controllers × 5 scenarios against a running system).

use std::sync::atomic::{AtomicBool, Ordering};

use arm::ScenarioId;
use control::{ControlOptions, ControllerId, GainSet};
use indicatif::{ProgressBar, ProgressStyle};
use shm_schema::{Pace, SyncMode};

use crate::collect::IpcRun;
use crate::connection::Connection;
use crate::ipc::{self, RunSettings};
use crate::launch::{System, SystemOptions};
use crate::{ClientError, Result};

/// Starts `plant-sim` and `fofpidd` in a private namespace, runs one scenario in lockstep,
/// and stops both children (also on Ctrl-C). Says on stderr what it runs.
pub fn demo(
    gains: &GainSet,
    scenario: ScenarioId,
    pace: Pace,
    stop: &AtomicBool,
) -> Result<IpcRun> {
    let opts = SystemOptions::default();
    let sys = System::start(opts.clone())?;
    tracing::info!(
        "plant-sim and fofpidd running in namespace `{}` (deadlines {} ms for this demo; the services default to 3)",
        sys.namespace,
        opts.deadline_ms.unwrap_or(3)
    );
    tracing::info!(
        "demo: {} on {} with gains {} at 1 kHz ({}), lockstep",
        gains.controller(),
        scenario,
        gains.origin,
        pace.as_str()
    );
    let settings = RunSettings::new(SyncMode::Lockstep, pace, ControlOptions::default());
    ipc::run(
        sys.connection(),
        &gains.gains,
        &scenario.scenario(),
        settings,
        false,
        stop,
    )
}

/// A progress bar over `total` runs (hidden when `quiet`).
pub fn runs_bar(total: u64, quiet: bool) -> ProgressBar {
    let bar = if quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(total)
    };
    bar.set_style(
        ProgressStyle::with_template(
            "{bar:40} {pos}/{len} runs  {msg}  [{elapsed_precise}, ETA {eta}]",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar
}

/// All 8 controllers × 5 scenarios over IPC; returns the Markdown table.
pub fn suite(
    conn: &Connection,
    gains: &str,
    settings: RunSettings,
    stop: &AtomicBool,
) -> Result<String> {
    let total = (ControllerId::ALL.len() * ScenarioId::ALL.len()) as u64;
    let bar = runs_bar(total, false);
    let mut rows = Vec::new();
    for id in ControllerId::ALL {
        let set = GainSet::resolve(gains, id)?;
        let mut cells = Vec::new();
        for sid in ScenarioId::ALL {
            bar.set_message(format!("{id} / {sid}"));
            if stop.load(Ordering::Relaxed) {
                bar.abandon_with_message("interrupted");
                return Err(ClientError::Interrupted(format!(
                    "after {} of {total} runs",
                    bar.position()
                )));
            }
            let run = ipc::run(conn, &set.gains, &sid.scenario(), settings, false, stop)?;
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
