//! One scenario run against a running `fofpidd` and `plant-sim`: load, set up, start, then a
//! thin polling loop that feeds every telemetry sample (and, in free coupling, every joint
//! state) to the [`Collector`].

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use arm::Scenario;
use control::{ControlOptions, Gains};
use shm_schema::*;

use crate::collect::{Collector, Cut, IpcRun, PeerFigures, Progress};
use crate::connection::Connection;
use crate::Result;

/// How a run is coupled and paced.
#[derive(Clone, Copy, Debug)]
pub struct RunSettings {
    pub sync: SyncMode,
    pub pace: Pace,
    pub control: ControlOptions,
}

/// Nothing received for this long ends a run as stalled.
const STALL: Duration = Duration::from_secs(3);
/// Free coupling: after the plant's final state, wait this long for the daemon's last cycles.
const GRACE: Duration = Duration::from_millis(50);

/// Runs `scenario` with `gains` on the running daemon and plant and collects every sample.
/// `stop` (Ctrl-C) ends the run early; what was recorded is kept and the run is invalid.
pub fn run(
    conn: &Connection,
    gains: &Gains,
    scenario: &Scenario,
    settings: RunSettings,
    record: bool,
    stop: &AtomicBool,
) -> Result<IpcRun> {
    let status = conn.daemon_status()?;
    conn.plant_status()?;
    let run_id = timing::monotonic_ns() ^ ((std::process::id() as u64) << 40);
    conn.daemon_ok(DaemonRequest::load(gains, settings.control), "the gain set")?;
    conn.plant_ok(
        PlantRequest::setup(scenario, run_id, settings.sync, settings.pace),
        "the scenario",
    )?;
    // Samples of earlier runs still buffered are not ours.
    while let Ok(Some(_)) = conn.telemetry.receive() {}
    // Free coupling only: the plant's own states (lockstep telemetry already has them all).
    let observer = match settings.sync {
        SyncMode::Free => Some(joint_state_observer(conn.node(), &conn.names)?),
        SyncMode::Lockstep => None,
    };
    conn.daemon_ok(
        DaemonRequest {
            run_id,
            sync: settings.sync.to_wire(),
            ..DaemonRequest::command(DaemonCommand::Start)
        },
        "start",
    )?;
    let started = Instant::now();
    conn.plant_ok(
        PlantRequest {
            run_id,
            ..PlantRequest::command(PlantCommand::Start)
        },
        "start",
    )?;

    let mut c = Collector::new(run_id, settings.sync, scenario.ticks, record);
    let mut last_rx = Instant::now();
    let mut grace_until: Option<Instant> = None;
    let cut = 'collect: loop {
        let before = c.accepted();
        while let Some(sample) =
            conn.telemetry
                .receive()
                .map_err(|error| TransportError::Receive {
                    what: "telemetry",
                    error,
                })?
        {
            if c.telemetry(sample.payload()) != Progress::Continue {
                break 'collect Cut::None;
            }
        }
        if let Some(o) = &observer {
            while let Some(sample) = o.receive().map_err(|error| TransportError::Receive {
                what: "joint state",
                error,
            })? {
                match c.state(sample.payload()) {
                    Progress::Continue => {}
                    Progress::Diverged => break 'collect Cut::None,
                    // Let the daemon's last telemetry arrive before stopping.
                    Progress::Finished => grace_until = Some(Instant::now() + GRACE),
                }
            }
        }
        if grace_until.is_some_and(|g| Instant::now() > g) {
            break Cut::None;
        }
        if c.accepted() > before {
            last_rx = Instant::now();
        } else if stop.load(Ordering::Relaxed) {
            break Cut::Interrupted;
        } else if last_rx.elapsed() > STALL {
            break Cut::Stalled(stall_message(conn, c.telemetry_count()));
        }
        // The buffers hold a whole run: draining once a millisecond loses nothing and keeps
        // the client from waking the machine thousands of times a second beside the loop.
        std::thread::sleep(Duration::from_millis(1));
    };
    let wall_s = started.elapsed().as_secs_f64();
    if !c.completed() {
        // Diverged, interrupted or stalled: bring both back to idle.
        let _ = conn.stop_both();
    }
    let plant = conn.plant_status()?;
    Ok(c.finish(
        cut,
        PeerFigures {
            sync: settings.sync,
            pace: settings.pace,
            trigger: status.trigger().map_or("?", |t| t.as_str()),
            realtime: status.realtime != 0,
            late_commands: plant.late,
            missing_commands: plant.missing,
            wall_s,
        },
    ))
}

fn stall_message(conn: &Connection, samples: u64) -> String {
    let d = conn.daemon_status().map(|r| {
        format!(
            "fofpidd {}: {}",
            r.state().map_or("?", |s| s.as_str()),
            r.message()
        )
    });
    let p = conn.plant_status().map(|r| {
        format!(
            "plant-sim {}: {}",
            r.state().map_or("?", |s| s.as_str()),
            r.message()
        )
    });
    format!(
        "no telemetry for {} s after {samples} samples ({}; {})",
        STALL.as_secs(),
        d.unwrap_or_else(|e| e.to_string()),
        p.unwrap_or_else(|e| e.to_string())
    )
}
