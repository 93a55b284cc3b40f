//! Runs over IPC beyond a single one: `demo` (a system of its own, one run) and `suite` (all
//! 8 controllers × 5 scenarios against a running system).

use std::sync::atomic::{AtomicBool, Ordering};

use arm::ScenarioId;
use control::{ControlOptions, ControllerId, GainSet};
use shm_schema::{Pace, SyncMode};

use crate::collect::IpcRun;
use crate::connection::Connection;
use crate::ipc::{self, RunSettings};
use crate::launch::{System, SystemOptions};
use crate::{OpsError, Result};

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

/// All 8 controllers × 5 scenarios over IPC; returns the Markdown table.
pub fn suite(
    conn: &Connection,
    gains: &str,
    settings: RunSettings,
    stop: &AtomicBool,
) -> Result<String> {
    let total = (ControllerId::ALL.len() * ScenarioId::ALL.len()) as u64;
    let bar = research::progress::runs_bar(total, false);
    let mut rows = Vec::new();
    for id in ControllerId::ALL {
        let set = GainSet::resolve(gains, id)?;
        let mut cells = Vec::new();
        for sid in ScenarioId::ALL {
            bar.set_message(format!("{id} / {sid}"));
            if stop.load(Ordering::Relaxed) {
                bar.abandon_with_message("interrupted");
                return Err(OpsError::Interrupted(format!(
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

/// `report --via ipc`'s runs: each one lockstep over iceoryx2, paced as fast as possible,
/// against `sys`; a run that is not VALID is an error naming why.
pub fn report_runner<'a>(
    sys: &'a System,
    stop: &'a AtomicBool,
) -> impl FnMut(
    &control::Gains,
    &arm::Scenario,
) -> research::Result<(control::metrics::RunMetrics, Vec<engine::Sample>)>
       + 'a {
    move |g, scenario| {
        let settings = RunSettings {
            sync: SyncMode::Lockstep,
            pace: Pace::Asap,
            control: ControlOptions::default(),
            plant_path: [0; shm_schema::PLANT_PATH_LEN],
            switch: None,
        };
        let what = format!("{} / {} over IPC", g.controller(), scenario.id);
        let r = ipc::run(sys.connection(), g, scenario, settings, true, stop)
            .map_err(|e| research::ResearchError::Run(format!("{what}: {e}")))?;
        if !r.timing.valid {
            return Err(research::ResearchError::invalid(
                what,
                format!("the run is invalid: {}", r.problems.join("; ")),
            ));
        }
        Ok((r.metrics, r.trajectory))
    }
}
