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
use crate::switch::{switch_request, SwitchOrder};
use crate::Result;

/// How a run is coupled and paced.
#[derive(Clone, Copy, Debug)]
pub struct RunSettings {
    pub sync: SyncMode,
    pub pace: Pace,
    pub control: ControlOptions,
    /// A plant file for this run, as an absolute path plant-sim reads (NUL-padded; all zero:
    /// the plant's own).
    pub plant_path: [u8; PLANT_PATH_LEN],
    /// A switch of controller during the run, staged before the plant starts (so a lockstep
    /// run switches at exactly its state, as `simulate --switch-at` does).
    pub switch: Option<SwitchOrder>,
}

impl RunSettings {
    pub fn new(sync: SyncMode, pace: Pace, control: ControlOptions) -> Self {
        RunSettings {
            sync,
            pace,
            control,
            plant_path: [0; PLANT_PATH_LEN],
            switch: None,
        }
    }
}

/// Nothing received for this long ends a run as stalled, even if both peers say they run.
const STALL: Duration = Duration::from_secs(3);
/// Nothing received for this long: ask both peers whether they are still there.
const SILENCE: Duration = Duration::from_millis(100);
/// How often the run's leases at both peers are renewed (they expire after 1 s by default).
const RENEW: Duration = Duration::from_millis(250);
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
    conn.daemon_ok(
        crate::connection::load_request(gains, settings.control),
        "the gain set",
    )?;
    let plant_file = conn
        .plant_ok(
            PlantRequest {
                plant_path: settings.plant_path,
                ..PlantRequest::setup(scenario, run_id, settings.sync, settings.pace)
            },
            "the scenario",
        )?
        .plant_file();
    // Samples of earlier runs still buffered are not ours.
    let telemetry = conn.telemetry()?;
    while let Ok(Some(_)) = telemetry.receive() {}
    // The plant's own states: in free coupling they are the run; in lockstep their flags
    // tell of the plant's safe action or abort.
    let observer = joint_state_observer(conn.node(), &conn.names)?;
    conn.daemon_ok(
        DaemonRequest {
            run_id,
            sync: settings.sync.to_wire(),
            // For the run's start event (recordings, replay).
            scenario: scenario.id.to_wire(),
            ticks: scenario.ticks,
            ..DaemonRequest::command(DaemonCommand::Start)
        },
        "start",
    )?;
    if let Some(order) = &settings.switch {
        if let Err(e) = conn.daemon_ok(switch_request(order), "the switch") {
            let _ = conn.daemon(DaemonRequest::command(DaemonCommand::Stop));
            return Err(e);
        }
    }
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
    let mut last_renewal = Instant::now();
    let mut asked_after_silence = false;
    let mut grace_until: Option<Instant> = None;
    let cut = 'collect: loop {
        let before = c.accepted();
        while let Some(sample) = telemetry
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
        while let Some(sample) = observer
            .receive()
            .map_err(|error| TransportError::Receive {
                what: "joint state",
                error,
            })?
        {
            match c.state(sample.payload()) {
                Progress::Continue => {}
                // The plant's stream (free coupling) is ahead of the daemon, which reads each
                // state a phase after its publish: let fofpidd see the diverged state and give
                // its own account (a fault naming the joint and value) before anything stops it.
                Progress::Diverged => {
                    drain_for(telemetry, &mut c, GRACE);
                    break 'collect Cut::None;
                }
                Progress::Cut => {
                    // The daemon's sample of the same cycle may still be on its way.
                    drain_for(telemetry, &mut c, GRACE);
                    c.prefer_daemon_account();
                    break 'collect Cut::None;
                }
                // Let the daemon's last telemetry arrive before stopping.
                Progress::Finished => grace_until = Some(Instant::now() + GRACE),
            }
        }
        if grace_until.is_some_and(|g| Instant::now() > g) {
            break Cut::None;
        }
        if stop.load(Ordering::Relaxed) {
            break Cut::Interrupted;
        }
        if c.accepted() > before {
            last_rx = Instant::now();
            asked_after_silence = false;
        } else if last_rx.elapsed() > STALL {
            break Cut::Stalled(stall_message(conn, c.telemetry_count()));
        }
        // Renew the leases; a silence makes it ask at once. A peer that is gone, or says the
        // run is over, ends the run now instead of after the stall limit.
        let silent = last_rx.elapsed() > SILENCE && !asked_after_silence;
        if silent || last_renewal.elapsed() > RENEW {
            asked_after_silence |= silent;
            last_renewal = Instant::now();
            if let Some(why) = renew(conn, run_id) {
                // What the peers published before they went away is still in the buffers.
                std::thread::sleep(Duration::from_millis(5));
                while let Ok(Some(sample)) = telemetry.receive() {
                    if c.telemetry(sample.payload()) != Progress::Continue {
                        break 'collect Cut::None;
                    }
                }
                while let Ok(Some(sample)) = observer.receive() {
                    if c.state(sample.payload()) != Progress::Continue {
                        break 'collect Cut::None;
                    }
                }
                break Cut::Stalled(why);
            }
        }
        // The buffers hold a whole run: draining once a millisecond loses nothing and keeps
        // the client from waking the machine thousands of times a second beside the loop.
        std::thread::sleep(Duration::from_millis(1));
    };
    let wall_s = started.elapsed().as_secs_f64();
    // States already published (in lockstep the last one can follow its telemetry): their
    // flags still name a fault that shaped them.
    while let Ok(Some(sample)) = observer.receive() {
        let _ = c.state(sample.payload());
    }
    if !c.completed() {
        // Diverged, cut, interrupted or stalled: end the run where it is still going. A
        // daemon in `fault` stays there for the operator to see (`status`); the next `load`
        // or a `stop` clears it.
        if conn
            .daemon_status()
            .is_ok_and(|d| d.state() == Ok(DaemonState::Running))
        {
            let _ = conn.daemon(DaemonRequest::command(DaemonCommand::Stop));
        }
        if conn
            .plant_status()
            .is_ok_and(|p| p.state() == Ok(PlantState::Running))
        {
            let _ = conn.plant(PlantRequest::command(PlantCommand::Stop));
        }
    }
    // A deadline passed: say whether the peer it waited for is alive (late) or not (dead).
    let liveness = c.late_peer().map(|who| {
        shm_schema::PeerLiveness::of(&format!("{who}-{}", conn.names.namespace)).describe(who)
    });
    // A peer that died is not there to ask: its counts are then unknown (0).
    let plant = conn.plant_status().unwrap_or_default();
    let mut run = c.finish(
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
    );
    if let (Some(l), Some(first)) = (liveness, run.problems.first_mut()) {
        first.push_str("; ");
        first.push_str(&l);
    }
    // What fofpidd recorded of this run: a fault's joint and value, the fallback's take-over.
    if let Ok(d) = conn.daemon_status() {
        if d.fault.run_id == run_id && d.fault.cause() != Cause::None {
            let f = d.fault;
            if f.fallback != 0 {
                run.fallback = Some(format!(
                    "the fallback controller took over at state {}: {}{}",
                    f.seq,
                    f.cause().describe(),
                    f.detail()
                ));
            } else if run.daemon_fault.is_some() {
                run.problems.push(format!(
                    "fofpidd faulted at state {}: {}{}",
                    f.seq,
                    f.cause().describe(),
                    f.detail()
                ));
            }
        }
    }
    if let Some(f) = &run.fallback {
        run.problems.push(f.clone());
    }
    if let Some(span) = &run.plant_fault {
        run.problems.push(span.describe());
    }
    run.plant = plant_file;
    run.outcome = crate::collect::Outcome::of(&run);
    Ok(run)
}

/// Takes the daemon's telemetry for `span` (its last samples of a run that ended).
fn drain_for(
    telemetry: &iceoryx2::port::subscriber::Subscriber<
        iceoryx2::prelude::ipc::Service,
        Telemetry,
        (),
    >,
    c: &mut Collector,
    span: Duration,
) {
    let until = Instant::now() + span;
    while Instant::now() < until {
        while let Ok(Some(s)) = telemetry.receive() {
            let _ = c.telemetry(s.payload());
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}

/// Renews run `run_id` at both peers; why the run cannot go on, if it cannot. A peer that has
/// already completed the run normally is fine: its last samples are on their way.
fn renew(conn: &Connection, run_id: u64) -> Option<String> {
    let d = conn.daemon(DaemonRequest {
        run_id,
        ..DaemonRequest::command(DaemonCommand::Status)
    });
    let p = conn.plant(PlantRequest {
        run_id,
        ..PlantRequest::command(PlantCommand::Status)
    });
    let (d, p) = match (d, p) {
        (Err(e), _) | (_, Err(e)) => return Some(format!("{e} (it stopped during the run)")),
        (Ok(d), Ok(p)) => (d, p),
    };
    let daemon_ok = match d.state() {
        Ok(DaemonState::Running) => d.run_id == run_id,
        // Complete: no fault record of this run, or only the fallback's take-over.
        Ok(DaemonState::Idle) => {
            d.run_id == run_id && (d.fault.run_id != run_id || d.fault.fallback != 0)
        }
        _ => false,
    };
    if !daemon_ok {
        return Some(format!(
            "fofpidd is no longer running the run ({}: {})",
            d.state().map_or("?", |s| s.as_str()),
            d.message()
        ));
    }
    let plant_ok = match p.state() {
        Ok(PlantState::Running) => p.run_id == run_id,
        Ok(PlantState::Done) => p.run_id == run_id && p.fault.run_id != run_id,
        _ => false,
    };
    if !plant_ok {
        return Some(format!(
            "plant-sim is no longer running the run ({}: {})",
            p.state().map_or("?", |s| s.as_str()),
            p.message()
        ));
    }
    None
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
