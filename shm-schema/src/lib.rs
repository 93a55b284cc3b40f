//! Shared-memory payloads and service names of the fofpid system.
//!
//! Three processes talk only through these iceoryx2 services, all under one namespace prefix
//! (`--namespace`, default `fofpid`) so that several systems share a machine:
//!
//! | service | pattern | from → to | payload |
//! |---|---|---|---|
//! | `NS/joint_state` | publish-subscribe | plant-sim → fofpidd (and observers) | [`JointState`] |
//! | `NS/torque` | publish-subscribe | fofpidd → plant-sim | [`TorqueCommand`] |
//! | `NS/telemetry` | publish-subscribe | fofpidd → fofpidctl | [`Telemetry`] |
//! | `NS/daemon/control` | request-response | fofpidctl → fofpidd | [`DaemonRequest`] / [`DaemonReply`] |
//! | `NS/plant/control` | request-response | fofpidctl → plant-sim | [`PlantRequest`] / [`PlantReply`] |
//!
//! Type names carry the protocol version, so a peer built from another version fails to open
//! a service (`IncompatibleTypes`), which [`open_error`] turns into a clear message; every
//! command and reply also carries [`PROTOCOL_VERSION`].

use iceoryx2::prelude::*;

pub mod clock;
pub mod services;
pub use services::*;

/// Version of every payload below. Bump it with any change of layout or meaning.
pub const PROTOCOL_VERSION: u32 = 1;
/// Default namespace prefix of the service names.
pub const DEFAULT_NAMESPACE: &str = "fofpid";
/// Parameters per joint in a gain vector (the largest structures have 8).
pub const MAX_PARAMS: usize = 8;
/// Length of the fixed text field in replies.
pub const MESSAGE_LEN: usize = 240;

/// Joint state, published by the plant at every tick `seq`.
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("fofpid.JointState.v1")]
pub struct JointState {
    pub run_id: u64,
    /// Tick index `k` of this state.
    pub seq: u64,
    /// Sample time `t_k` in s.
    pub t: f64,
    pub q: [f64; 3],
    pub dq: [f64; 3],
    /// CLOCK_MONOTONIC ns at publish.
    pub publish_ns: u64,
    /// Lockstep only: publish of state `seq − 1` to receipt of its torque, ns (0 = n/a).
    pub prev_round_trip_ns: u64,
    /// `STATE_*` flags.
    pub flags: u32,
    pub _reserved: u32,
}

/// The last state of a run: measured for the metrics, no torque is applied after it.
pub const STATE_FINAL: u32 = 1;

/// Torque command, published by the daemon in answer to one joint state.
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("fofpid.TorqueCommand.v1")]
pub struct TorqueCommand {
    pub run_id: u64,
    /// The `JointState::seq` this command answers.
    pub answers_seq: u64,
    /// Commanded torque, N·m, already limited to ±200.
    pub tau: [f64; 3],
    /// `JointState::publish_ns` of the state it answers.
    pub state_publish_ns: u64,
    /// CLOCK_MONOTONIC ns when the daemon read the state.
    pub read_ns: u64,
    /// CLOCK_MONOTONIC ns at publish.
    pub publish_ns: u64,
    /// `STATUS_*` flags.
    pub status: u32,
    pub _reserved: u32,
}

/// The state was not finite or out of range: the command is a safe zero torque.
pub const STATUS_BAD_STATE: u32 = 1;

/// One sample per daemon cycle.
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("fofpid.Telemetry.v1")]
pub struct Telemetry {
    pub run_id: u64,
    /// Cycle index within the run: consecutive, so a gap is a lost sample.
    pub seq: u64,
    /// The joint state the cycle used.
    pub state_seq: u64,
    pub t: f64,
    pub theta_r: [f64; 3],
    pub q: [f64; 3],
    pub dq: [f64; 3],
    pub e: [f64; 3],
    pub tau: [f64; 3],
    /// Actual minus scheduled wake time, ns (timer trigger; for the state trigger, detection
    /// of the new state minus its publish time).
    pub wake_latency_ns: i64,
    /// Time to compute the torque, ns.
    pub compute_ns: u64,
    /// Read time minus the plant's publish time, ns.
    pub state_age_ns: i64,
    /// Lockstep round trip of the previous tick as the plant measured it, ns (0 = n/a).
    pub round_trip_ns: u64,
    /// Ticks skipped so far in this run because a cycle was late.
    pub overruns: u64,
    /// `TELEMETRY_*` flags.
    pub flags: u32,
    pub _reserved: u32,
}

/// The cycle answered the run's final state.
pub const TELEMETRY_FINAL: u32 = 1;
/// The state was rejected (non-finite or out of range); the torque sent was zero.
pub const TELEMETRY_BAD_STATE: u32 = 2;
/// The cycle re-used a state it had already answered (free coupling).
pub const TELEMETRY_STALE: u32 = 4;

/// How the plant and the daemon are coupled.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum SyncMode {
    /// State `k` is published, the plant waits for the torque answering `k`, then integrates.
    Lockstep = 0,
    /// The plant runs on its own clock and holds the last torque it received.
    Free = 1,
}

/// How the plant paces itself in lockstep.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum Pace {
    Realtime = 0,
    Asap = 1,
}

/// What starts a daemon cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum Trigger {
    /// Absolute 1 ms deadlines on CLOCK_MONOTONIC.
    Timer = 0,
    /// Each new joint state.
    State = 1,
}

impl SyncMode {
    pub fn from_u32(v: u32) -> Option<Self> {
        [SyncMode::Lockstep, SyncMode::Free]
            .into_iter()
            .find(|m| *m as u32 == v)
    }
    pub fn as_str(self) -> &'static str {
        match self {
            SyncMode::Lockstep => "lockstep",
            SyncMode::Free => "free",
        }
    }
}

impl Pace {
    pub fn from_u32(v: u32) -> Option<Self> {
        [Pace::Realtime, Pace::Asap]
            .into_iter()
            .find(|m| *m as u32 == v)
    }
    pub fn as_str(self) -> &'static str {
        match self {
            Pace::Realtime => "realtime",
            Pace::Asap => "asap",
        }
    }
}

impl Trigger {
    pub fn from_u32(v: u32) -> Option<Self> {
        [Trigger::Timer, Trigger::State]
            .into_iter()
            .find(|m| *m as u32 == v)
    }
    pub fn as_str(self) -> &'static str {
        match self {
            Trigger::Timer => "timer",
            Trigger::State => "state",
        }
    }
}

/// Daemon states (ros2_control-like lifecycle).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum DaemonState {
    /// No controller loaded.
    Unconfigured = 0,
    /// A controller is loaded; no run.
    Idle = 1,
    Running = 2,
    /// A run was stopped by a safety check; `Stop` or `Load` clears it.
    Fault = 3,
}

impl DaemonState {
    pub fn from_u32(v: u32) -> Option<Self> {
        [
            DaemonState::Unconfigured,
            DaemonState::Idle,
            DaemonState::Running,
            DaemonState::Fault,
        ]
        .into_iter()
        .find(|m| *m as u32 == v)
    }
    pub fn as_str(self) -> &'static str {
        match self {
            DaemonState::Unconfigured => "unconfigured",
            DaemonState::Idle => "idle",
            DaemonState::Running => "running",
            DaemonState::Fault => "fault",
        }
    }
}

/// Command kinds for the daemon.
pub mod daemon_cmd {
    pub const STATUS: u32 = 0;
    /// Load `controller` with `gains` and options; resets timing statistics.
    pub const LOAD: u32 = 1;
    /// Reset the controller to rest and start answering states of `run_id`.
    pub const START: u32 = 2;
    pub const STOP: u32 = 3;
    pub const SHUTDOWN: u32 = 4;
}

/// Command kinds for the plant.
pub mod plant_cmd {
    pub const STATUS: u32 = 0;
    /// Set up a scenario (initial state, disturbance, m3, ticks, coupling) for `run_id`.
    pub const SETUP: u32 = 1;
    pub const START: u32 = 2;
    pub const STOP: u32 = 3;
    pub const SHUTDOWN: u32 = 4;
}

/// Fractional-operator realisation on the wire.
pub mod method {
    pub const OUSTALOUP: u32 = 0;
    pub const GRUNWALD_LETNIKOV: u32 = 1;
}

#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("fofpid.DaemonRequest.v1")]
pub struct DaemonRequest {
    pub protocol: u32,
    pub kind: u32,
    pub run_id: u64,
    /// Controller code (index in the documented controller list).
    pub controller: u32,
    pub method: u32,
    pub gl_memory: u32,
    pub feedforward: u32,
    /// Per joint, the parameters in the structure's Table III order.
    pub gains: [[f64; MAX_PARAMS]; 3],
    /// `SyncMode` of the run.
    pub sync: u32,
    pub _reserved: u32,
}

impl Default for DaemonRequest {
    fn default() -> Self {
        DaemonRequest {
            protocol: PROTOCOL_VERSION,
            kind: daemon_cmd::STATUS,
            run_id: 0,
            controller: 0,
            method: method::OUSTALOUP,
            gl_memory: 0,
            feedforward: 0,
            gains: [[0.0; MAX_PARAMS]; 3],
            sync: SyncMode::Lockstep as u32,
            _reserved: 0,
        }
    }
}

/// p50, p99, p99.9, max and count of one timing figure, in ns.
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("fofpid.TimingSummary.v1")]
pub struct TimingSummary {
    pub p50_ns: u64,
    pub p99_ns: u64,
    pub p999_ns: u64,
    pub max_ns: u64,
    pub count: u64,
}

/// Index of each figure in `DaemonReply::timing`.
pub mod timing {
    pub const WAKE_LATENCY: usize = 0;
    pub const COMPUTE: usize = 1;
    pub const STATE_AGE: usize = 2;
    pub const ROUND_TRIP: usize = 3;
    pub const NAMES: [&str; 4] = ["wake-up latency", "compute", "state age", "round trip"];
}

#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("fofpid.DaemonReply.v1")]
pub struct DaemonReply {
    pub protocol: u32,
    /// 1 when the command was carried out.
    pub ok: u32,
    pub state: u32,
    /// Loaded controller code, `u32::MAX` when none.
    pub controller: u32,
    pub run_id: u64,
    /// Cycles since start of the process.
    pub cycles: u64,
    pub overruns: u64,
    /// Trigger the daemon runs with (`Trigger`).
    pub trigger: u32,
    /// 1 when real-time scheduling is in force.
    pub realtime: u32,
    pub timing: [TimingSummary; 4],
    pub message: [u8; MESSAGE_LEN],
}

impl Default for DaemonReply {
    fn default() -> Self {
        DaemonReply {
            protocol: PROTOCOL_VERSION,
            ok: 0,
            state: 0,
            controller: u32::MAX,
            run_id: 0,
            cycles: 0,
            overruns: 0,
            trigger: 0,
            realtime: 0,
            timing: [TimingSummary::default(); 4],
            message: [0; MESSAGE_LEN],
        }
    }
}

#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("fofpid.PlantRequest.v1")]
pub struct PlantRequest {
    pub protocol: u32,
    pub kind: u32,
    pub run_id: u64,
    /// Scenario code, for reports.
    pub scenario: u32,
    pub sync: u32,
    pub pace: u32,
    pub _reserved: u32,
    pub q0: [f64; 3],
    pub dq0: [f64; 3],
    /// Plant mass of link 3, kg.
    pub m3: f64,
    /// Disturbance `amplitude · sin(omega t)` on every joint (amplitude 0: none).
    pub disturbance_amplitude: f64,
    pub disturbance_omega: f64,
    /// Torque-applying ticks; the state after the last is published with `STATE_FINAL`.
    pub ticks: u64,
}

impl Default for PlantRequest {
    fn default() -> Self {
        PlantRequest {
            protocol: PROTOCOL_VERSION,
            kind: plant_cmd::STATUS,
            run_id: 0,
            scenario: 0,
            sync: 0,
            pace: 0,
            _reserved: 0,
            q0: [0.0; 3],
            dq0: [0.0; 3],
            m3: 0.1,
            disturbance_amplitude: 0.0,
            disturbance_omega: 0.0,
            ticks: 0,
        }
    }
}

/// Plant states.
pub mod plant_state {
    pub const IDLE: u32 = 0;
    pub const READY: u32 = 1;
    pub const RUNNING: u32 = 2;
    pub const DONE: u32 = 3;
    pub fn name(v: u32) -> &'static str {
        match v {
            IDLE => "idle",
            READY => "ready",
            RUNNING => "running",
            DONE => "done",
            _ => "unknown",
        }
    }
}

#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("fofpid.PlantReply.v1")]
pub struct PlantReply {
    pub protocol: u32,
    pub ok: u32,
    pub state: u32,
    pub _reserved: u32,
    pub run_id: u64,
    /// Current tick of the run.
    pub tick: u64,
    /// Free coupling: periods integrated with a torque that answered an older state.
    pub late: u64,
    /// Free coupling: periods with no torque received at all yet.
    pub missing: u64,
    pub message: [u8; MESSAGE_LEN],
}

impl Default for PlantReply {
    fn default() -> Self {
        PlantReply {
            protocol: PROTOCOL_VERSION,
            ok: 0,
            state: 0,
            _reserved: 0,
            run_id: 0,
            tick: 0,
            late: 0,
            missing: 0,
            message: [0; MESSAGE_LEN],
        }
    }
}

/// Writes `text` into a fixed message field, cut at a character boundary.
pub fn set_message(field: &mut [u8; MESSAGE_LEN], text: &str) {
    *field = [0; MESSAGE_LEN];
    let mut end = text.len().min(MESSAGE_LEN);
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    field[..end].copy_from_slice(&text.as_bytes()[..end]);
}

/// Reads a fixed message field.
pub fn message(field: &[u8; MESSAGE_LEN]) -> String {
    let end = field.iter().position(|b| *b == 0).unwrap_or(MESSAGE_LEN);
    String::from_utf8_lossy(&field[..end]).into_owned()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn message_round_trip_and_truncation() {
        let mut f = [0u8; MESSAGE_LEN];
        set_message(&mut f, "hello");
        assert_eq!(message(&f), "hello");
        let long = "é".repeat(200);
        set_message(&mut f, &long);
        let m = message(&f);
        assert!(m.len() <= MESSAGE_LEN && m.chars().all(|c| c == 'é'));
    }

    #[test]
    fn enums_round_trip() {
        for m in [SyncMode::Lockstep, SyncMode::Free] {
            assert_eq!(SyncMode::from_u32(m as u32), Some(m));
        }
        assert_eq!(Trigger::from_u32(7), None);
        assert_eq!(DaemonState::from_u32(3), Some(DaemonState::Fault));
    }
}
