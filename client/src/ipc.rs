//! Talking to a running `fofpidd` and `plant-sim` over iceoryx2: acknowledged commands with a
//! one-second answer limit, and a scenario run that collects every telemetry sample.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{anyhow, bail, Result};
use fofpidd::closed_loop::Sample;
use fofpidd::metrics::{MetricsAccumulator, RunMetrics, Verdict};
use fofpidd::operators::FractionalMethod;
use fofpidd::timing::TimingHistogram;
use fofpidd::{ControlOptions, GainSet};
use iceoryx2::port::client::Client;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use nalgebra::Vector3;
use plant_sim::{Disturbance, Scenario};
use shm_schema::clock::monotonic_ns;
use shm_schema::*;

/// An open connection to one namespace's daemon and plant.
pub struct Connection {
    pub names: Names,
    _node: Node<ipc::Service>,
    daemon: Client<ipc::Service, DaemonRequest, (), DaemonReply, ()>,
    plant: Client<ipc::Service, PlantRequest, (), PlantReply, ()>,
    telemetry: Subscriber<ipc::Service, Telemetry, ()>,
}

fn request<
    Req: core::fmt::Debug + ZeroCopySend + Copy,
    Rep: core::fmt::Debug + ZeroCopySend + Copy,
>(
    client: &Client<ipc::Service, Req, (), Rep, ()>,
    req: Req,
    who: &str,
    service: &str,
    ns: &str,
) -> Result<Rep> {
    let pending = client
        .send_copy(req)
        .map_err(|e| anyhow!("sending to {who} on `{service}`: {e:?}"))?;
    if pending.number_of_server_connections() == 0 {
        bail!("{who} is not running in namespace `{ns}` (nothing serves `{service}`); start it first, e.g. `{who} --namespace {ns}`, or use `fofpidctl demo`");
    }
    let deadline = Instant::now() + REPLY_TIMEOUT;
    loop {
        if let Some(r) = pending
            .receive()
            .map_err(|e| anyhow!("reply from {who}: {e:?}"))?
        {
            return Ok(*r.payload());
        }
        if Instant::now() > deadline {
            bail!(
                "{who} in namespace `{ns}` did not answer within {} s",
                REPLY_TIMEOUT.as_secs()
            );
        }
        std::thread::sleep(Duration::from_micros(100));
    }
}

impl Connection {
    pub fn open(namespace: &str) -> Result<Self> {
        let names = Names::new(namespace).map_err(anyhow::Error::msg)?;
        let node =
            node(&format!("fofpidctl-{}", std::process::id())).map_err(anyhow::Error::msg)?;
        Ok(Connection {
            daemon: daemon_client(&node, &names).map_err(anyhow::Error::msg)?,
            plant: plant_client(&node, &names).map_err(anyhow::Error::msg)?,
            telemetry: telemetry_subscriber(&node, &names).map_err(anyhow::Error::msg)?,
            _node: node,
            names,
        })
    }

    pub fn daemon(&self, req: DaemonRequest) -> Result<DaemonReply> {
        let r = request(
            &self.daemon,
            req,
            "fofpidd",
            &self.names.daemon_control(),
            &self.names.namespace,
        )?;
        check_protocol(r.protocol, "fofpidd")?;
        Ok(r)
    }

    pub fn plant(&self, req: PlantRequest) -> Result<PlantReply> {
        let r = request(
            &self.plant,
            req,
            "plant-sim",
            &self.names.plant_control(),
            &self.names.namespace,
        )?;
        check_protocol(r.protocol, "plant-sim")?;
        Ok(r)
    }

    fn daemon_ok(&self, req: DaemonRequest, what: &str) -> Result<DaemonReply> {
        let r = self.daemon(req)?;
        if r.ok == 0 {
            bail!("fofpidd refused {what}: {}", message(&r.message));
        }
        Ok(r)
    }

    fn plant_ok(&self, req: PlantRequest, what: &str) -> Result<PlantReply> {
        let r = self.plant(req)?;
        if r.ok == 0 {
            bail!("plant-sim refused {what}: {}", message(&r.message));
        }
        Ok(r)
    }

    pub fn daemon_status(&self) -> Result<DaemonReply> {
        self.daemon(DaemonRequest::default())
    }

    pub fn plant_status(&self) -> Result<PlantReply> {
        self.plant(PlantRequest::default())
    }

    pub fn shutdown_both(&self) -> (Result<DaemonReply>, Result<PlantReply>) {
        (
            self.daemon(DaemonRequest {
                kind: daemon_cmd::SHUTDOWN,
                ..Default::default()
            }),
            self.plant(PlantRequest {
                kind: plant_cmd::SHUTDOWN,
                ..Default::default()
            }),
        )
    }
}

fn check_protocol(v: u32, who: &str) -> Result<()> {
    if v != PROTOCOL_VERSION {
        bail!(
            "{who} speaks protocol v{v}, this fofpidctl v{PROTOCOL_VERSION}: run matching versions"
        );
    }
    Ok(())
}

/// How a run is coupled and paced.
#[derive(Clone, Copy, Debug)]
pub struct RunSettings {
    pub sync: SyncMode,
    pub pace: Pace,
    pub control: ControlOptions,
}

/// p50 / p99 / p99.9 / max of one timing figure over a run, in µs.
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct Percentiles {
    pub p50_us: f64,
    pub p99_us: f64,
    pub p999_us: f64,
    pub max_us: f64,
    pub count: u64,
}

impl From<TimingSummary> for Percentiles {
    fn from(s: TimingSummary) -> Self {
        let us = |ns: u64| ns as f64 / 1000.0;
        Percentiles {
            p50_us: us(s.p50_ns),
            p99_us: us(s.p99_ns),
            p999_us: us(s.p999_ns),
            max_us: us(s.max_ns),
            count: s.count,
        }
    }
}

/// Timing figures and data-integrity counters of one IPC run.
#[derive(Clone, Debug, serde::Serialize)]
pub struct RunTiming {
    pub sync: &'static str,
    pub pace: &'static str,
    pub trigger: &'static str,
    pub realtime: bool,
    pub wake_latency: Percentiles,
    pub compute: Percentiles,
    pub state_age: Percentiles,
    /// Lockstep only.
    pub round_trip: Option<Percentiles>,
    pub overruns: u64,
    /// Telemetry (and, in free coupling, joint-state) sequence gaps: must be 0 for the run
    /// to count.
    pub missing_samples: u64,
    /// Plant states the daemon never answered (free coupling).
    pub missed_states: u64,
    /// Cycles that re-used an already answered state (free coupling, timer trigger).
    pub stale_cycles: u64,
    /// Plant periods integrated with an older torque, or none (free coupling).
    pub late_commands: u64,
    pub missing_commands: u64,
    pub valid: bool,
    pub wall_s: f64,
}

/// The result of one run over IPC.
#[derive(Clone, Debug)]
pub struct IpcRun {
    pub metrics: RunMetrics,
    pub timing: RunTiming,
    pub trajectory: Vec<Sample>,
    /// Why the run is invalid, if it is.
    pub problems: Vec<String>,
}

fn gains_request(gains: &GainSet, control: &ControlOptions) -> DaemonRequest {
    let (method, gl_memory) = match control.method {
        FractionalMethod::Oustaloup => (method::OUSTALOUP, 0),
        FractionalMethod::GrunwaldLetnikov { memory } => (method::GRUNWALD_LETNIKOV, memory as u32),
    };
    DaemonRequest {
        kind: daemon_cmd::LOAD,
        controller: gains.controller.code(),
        method,
        gl_memory,
        feedforward: control.feedforward as u32,
        gains: gains.joints,
        ..Default::default()
    }
}

fn plant_setup(s: &Scenario, run_id: u64, settings: &RunSettings) -> PlantRequest {
    let (amp, omega) = match s.disturbance {
        Disturbance::None => (0.0, 0.0),
        Disturbance::Sine { amplitude, omega } => (amplitude, omega),
    };
    PlantRequest {
        kind: plant_cmd::SETUP,
        run_id,
        scenario: s.id.code(),
        sync: settings.sync as u32,
        pace: settings.pace as u32,
        q0: s.q0,
        dq0: s.dq0,
        m3: s.plant.m[2],
        disturbance_amplitude: amp,
        disturbance_omega: omega,
        ticks: s.ticks,
        ..Default::default()
    }
}

/// Runs `scenario` with `gains` on the running daemon and plant and collects every sample.
/// `stop` (Ctrl-C) ends the run early; what was recorded is kept and marked incomplete.
pub fn run(
    conn: &Connection,
    gains: &GainSet,
    scenario: &Scenario,
    settings: RunSettings,
    record: bool,
    stop: &AtomicBool,
) -> Result<IpcRun> {
    let status = conn.daemon_status()?;
    conn.plant_status()?;
    let run_id = monotonic_ns() ^ ((std::process::id() as u64) << 40);
    conn.daemon_ok(gains_request(gains, &settings.control), "the gain set")?;
    conn.plant_ok(plant_setup(scenario, run_id, &settings), "the scenario")?;
    while conn
        .telemetry
        .receive()
        .map_err(|e| anyhow!("telemetry: {e:?}"))?
        .is_some()
    {}
    // Free coupling only: the plant's own states (lockstep telemetry already has them all).
    let observer = match settings.sync {
        SyncMode::Free => {
            Some(joint_state_observer(&conn._node, &conn.names).map_err(anyhow::Error::msg)?)
        }
        SyncMode::Lockstep => None,
    };
    conn.daemon_ok(
        DaemonRequest {
            kind: daemon_cmd::START,
            run_id,
            sync: settings.sync as u32,
            ..Default::default()
        },
        "start",
    )?;
    let started = Instant::now();
    conn.plant_ok(
        PlantRequest {
            kind: plant_cmd::START,
            run_id,
            ..Default::default()
        },
        "start",
    )?;

    let free = settings.sync == SyncMode::Free;
    let mut metrics = MetricsAccumulator::new(plant_sim::TS);
    let mut hist: [TimingHistogram; 4] = std::array::from_fn(|_| TimingHistogram::new());
    let cap = if record {
        scenario.ticks as usize + 1
    } else {
        0
    };
    let mut trajectory = Vec::with_capacity(cap);
    // Free coupling: the plant's states, and the torque the daemon computed for each.
    let mut states: Vec<JointState> = Vec::with_capacity(cap);
    let mut tau_of_state: Vec<[f64; 3]> = Vec::with_capacity(cap);
    let mut problems = Vec::new();
    let (mut next_seq, mut last_state, mut gaps, mut missed, mut stale, mut overruns) =
        (0u64, None::<u64>, 0u64, 0u64, 0u64, 0u64);
    let (mut next_state, mut state_gaps) = (0u64, 0u64);
    let mut last_rx = Instant::now();
    let mut finished = false;
    let mut diverged = false;
    let mut grace_until: Option<Instant> = None;
    'collect: loop {
        let mut got = false;
        while let Some(sample) = conn
            .telemetry
            .receive()
            .map_err(|e| anyhow!("telemetry: {e:?}"))?
        {
            let t = *sample.payload();
            if t.run_id != run_id {
                continue;
            }
            got = true;
            if t.seq != next_seq {
                gaps += t.seq.saturating_sub(next_seq);
            }
            next_seq = t.seq + 1;
            overruns = t.overruns;
            hist[timing::WAKE_LATENCY].record(t.wake_latency_ns);
            hist[timing::COMPUTE].record(t.compute_ns as i64);
            hist[timing::STATE_AGE].record(t.state_age_ns);
            if t.round_trip_ns > 0 {
                hist[timing::ROUND_TRIP].record(t.round_trip_ns as i64);
            }
            let fin = t.flags & TELEMETRY_FINAL != 0;
            let expected = last_state.map_or(0, |s| s + 1);
            if last_state == Some(t.state_seq) {
                stale += 1;
                continue;
            }
            if t.state_seq != expected {
                missed += t.state_seq.saturating_sub(expected);
            }
            last_state = Some(t.state_seq);
            if free {
                let k = t.state_seq as usize;
                if tau_of_state.len() <= k {
                    tau_of_state.resize(k + 1, [f64::NAN; 3]);
                }
                tau_of_state[k] = t.tau;
                continue;
            }
            // Lockstep: the telemetry is the run, one sample per plant tick.
            let (e, q, dq, tau) = (
                Vector3::from(t.e),
                Vector3::from(t.q),
                Vector3::from(t.dq),
                Vector3::from(t.tau),
            );
            if record {
                trajectory.push(Sample {
                    k: t.state_seq,
                    t: t.t,
                    theta_r: Vector3::from(t.theta_r),
                    q,
                    dq,
                    e,
                    tau,
                });
            }
            if metrics.push(&e, &q, &dq, (!fin).then_some(&tau)) == Verdict::Diverged {
                diverged = true;
                break 'collect;
            }
            if fin {
                finished = true;
                break 'collect;
            }
        }
        // The plant's own states: in free coupling they are the run (every tick, whatever the
        // daemon managed to answer); the torque check uses what the daemon sent, if anything.
        while let Some(sample) = match &observer {
            Some(o) => o.receive().map_err(|e| anyhow!("joint state: {e:?}"))?,
            None => None,
        } {
            let st = *sample.payload();
            if st.run_id != run_id || grace_until.is_some() {
                continue;
            }
            got = true;
            if st.seq != next_state {
                state_gaps += st.seq.saturating_sub(next_state);
            }
            next_state = st.seq + 1;
            let q = Vector3::from(st.q);
            let dq = Vector3::from(st.dq);
            let e = q - plant_sim::reference::theta(st.t);
            states.push(st);
            if metrics.push(&e, &q, &dq, None) == Verdict::Diverged {
                diverged = true;
                break 'collect;
            }
            if st.flags & STATE_FINAL != 0 {
                // Let the daemon's last telemetry arrive before stopping.
                grace_until = Some(Instant::now() + Duration::from_millis(50));
            }
        }
        if let Some(g) = grace_until {
            if Instant::now() > g {
                finished = true;
                break;
            }
        }
        if got {
            last_rx = Instant::now();
            // The buffer holds a whole run: draining once a millisecond loses nothing and
            // leaves the cores to the plant and the daemon, even at full speed.
            std::thread::sleep(Duration::from_millis(1));
        } else {
            if stop.load(Ordering::Relaxed) {
                problems.push("interrupted before the end of the run".to_string());
                break;
            }
            if last_rx.elapsed() > Duration::from_secs(3) {
                let d = conn.daemon_status().map(|r| {
                    format!(
                        "fofpidd {}: {}",
                        DaemonState::from_u32(r.state).map_or("?", |s| s.as_str()),
                        message(&r.message)
                    )
                });
                let p = conn.plant_status().map(|r| {
                    format!(
                        "plant-sim {}: {}",
                        plant_state::name(r.state),
                        message(&r.message)
                    )
                });
                problems.push(format!(
                    "no telemetry for 3 s after {} samples ({}; {})",
                    next_seq,
                    d.unwrap_or_else(|e| e.to_string()),
                    p.unwrap_or_else(|e| e.to_string())
                ));
                break;
            }
            // The buffers hold a whole run: polling every 1 ms loses nothing and keeps the
            // client from waking the machine 5000 times a second next to the real-time loop.
            std::thread::sleep(Duration::from_millis(1));
        }
    }
    if free && record {
        for st in &states {
            let q = Vector3::from(st.q);
            let theta_r = plant_sim::reference::theta(st.t);
            let tau = tau_of_state
                .get(st.seq as usize)
                .copied()
                .unwrap_or([f64::NAN; 3]);
            trajectory.push(Sample {
                k: st.seq,
                t: st.t,
                theta_r,
                q,
                dq: Vector3::from(st.dq),
                e: q - theta_r,
                tau: Vector3::from(tau),
            });
        }
    }
    let wall_s = started.elapsed().as_secs_f64();
    if !finished {
        // Diverged, interrupted or stalled: bring both back to idle.
        let _ = conn.plant(PlantRequest {
            kind: plant_cmd::STOP,
            run_id,
            ..Default::default()
        });
        let _ = conn.daemon(DaemonRequest {
            kind: daemon_cmd::STOP,
            run_id,
            ..Default::default()
        });
    }
    let plant = conn.plant_status()?;
    if gaps > 0 {
        problems.push(format!("{gaps} telemetry samples missing (sequence gaps)"));
    }
    if state_gaps > 0 {
        problems.push(format!("{state_gaps} joint states missing (sequence gaps)"));
    }
    if !free && missed > 0 {
        problems.push(format!(
            "{missed} plant states never answered by the daemon in lockstep"
        ));
    }
    if !free && stale > 0 {
        problems.push(format!("{stale} stale cycles in lockstep"));
    }
    let valid = (finished || diverged) && problems.is_empty();
    let timing = RunTiming {
        sync: settings.sync.as_str(),
        pace: settings.pace.as_str(),
        trigger: if settings.sync == SyncMode::Lockstep {
            "state"
        } else {
            Trigger::from_u32(status.trigger).map_or("?", |t| t.as_str())
        },
        realtime: status.realtime != 0,
        wake_latency: hist[timing::WAKE_LATENCY].summary().into(),
        compute: hist[timing::COMPUTE].summary().into(),
        state_age: hist[timing::STATE_AGE].summary().into(),
        round_trip: (settings.sync == SyncMode::Lockstep)
            .then(|| hist[timing::ROUND_TRIP].summary().into()),
        overruns,
        missing_samples: gaps + state_gaps,
        missed_states: missed,
        stale_cycles: stale,
        late_commands: plant.late,
        missing_commands: plant.missing,
        valid,
        wall_s,
    };
    Ok(IpcRun {
        metrics: metrics.finish(),
        timing,
        trajectory,
        problems,
    })
}
