//! Shared-memory payloads and service names of the fofpid system: the wire, and only the wire.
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
//! a service ([`TransportError::IncompatiblePeer`]); every command and reply also carries
//! [`PROTOCOL_VERSION`]. Enumerations travel as `u32` with one encoding, [`WireEnum`];
//! scenarios and options are converted to and from their wire form in [`wire`], and nowhere
//! else; controllers and gains in the controller's own fixed-size form (see [`wire`]).

use core::fmt;
use core::str::FromStr;

use iceoryx2::prelude::*;

pub mod services;
pub mod wire;
pub use services::*;

/// Version of every payload below. Bump it with any change of layout or meaning.
/// v2: fault causes, safe actions, leases and fault records. v5: torque commands numbered,
/// the daemon's overruns counted for its life. v8: the plant's reply names the plant file its
/// runs are on.
pub const PROTOCOL_VERSION: u32 = 8;
/// Default namespace prefix of the service names.
pub const DEFAULT_NAMESPACE: &str = "fofpid";
/// Parameter slots per joint in a gain vector (the largest structures have 8).
pub const MAX_PARAMS: usize = 8;
/// Length of the fixed text field in replies.
pub const MESSAGE_LEN: usize = 240;

/// An enumeration as it travels: a `u32` code, decoded with a check.
pub trait WireEnum: Sized + Copy + 'static {
    /// What the value is, for messages (`sync`, `controller`, …).
    const WHAT: &'static str;
    fn all() -> &'static [Self];
    fn to_wire(self) -> u32;
    fn label(self) -> &'static str;

    fn from_wire(code: u32) -> Option<Self> {
        Self::all().iter().copied().find(|v| v.to_wire() == code)
    }

    /// Decodes `code`, or says which codes are valid.
    fn decode(code: u32) -> Result<Self, WireError> {
        Self::from_wire(code).ok_or_else(|| WireError::UnknownCode {
            what: Self::WHAT,
            code,
            valid: Self::all()
                .iter()
                .map(|v| format!("{} {}", v.to_wire(), v.label()))
                .collect::<Vec<_>>()
                .join(", "),
        })
    }
}

/// A payload field that does not decode.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WireError {
    #[error("{what} code {code} unknown; valid: {valid}")]
    UnknownCode {
        what: &'static str,
        code: u32,
        valid: String,
    },
    #[error("`{name}` unknown; valid: {valid}")]
    UnknownName { name: String, valid: String },
    #[error("{field} = {value} is not allowed; allowed: {allowed}")]
    Field {
        field: &'static str,
        value: String,
        allowed: String,
    },
}

/// Defines a `#[repr(u32)]` enum with its wire codes and command-line names.
macro_rules! wire_enum {
    ($(#[$meta:meta])* pub enum $name:ident as $what:literal {
        $($(#[$vmeta:meta])* $variant:ident = $code:literal => $text:literal),+ $(,)?
    }) => {
        $(#[$meta])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
        #[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
        #[repr(u32)]
        pub enum $name {
            $($(#[$vmeta])* $variant = $code),+
        }

        impl $name {
            pub const ALL: &'static [$name] = &[$($name::$variant),+];
            pub fn as_str(self) -> &'static str {
                match self {
                    $($name::$variant => $text),+
                }
            }
        }

        impl WireEnum for $name {
            const WHAT: &'static str = $what;
            fn all() -> &'static [Self] {
                $name::ALL
            }
            fn to_wire(self) -> u32 {
                self as u32
            }
            fn label(self) -> &'static str {
                self.as_str()
            }
        }

        impl fmt::Display for $name {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(self.as_str())
            }
        }

        impl FromStr for $name {
            type Err = WireError;
            fn from_str(s: &str) -> Result<Self, Self::Err> {
                $name::ALL
                    .iter()
                    .copied()
                    .find(|v| v.as_str() == s)
                    .ok_or_else(|| WireError::UnknownName {
                        name: s.to_string(),
                        valid: $name::ALL.iter().map(|v| v.as_str()).collect::<Vec<_>>().join(", "),
                    })
            }
        }
    };
}

wire_enum! {
    /// How the plant and the daemon are coupled.
    pub enum SyncMode as "sync" {
        /// State k is published, the plant waits for the torque answering k, then integrates
        /// (deterministic; equals the offline simulation bit for bit).
        Lockstep = 0 => "lockstep",
        /// The plant runs on its own 1 kHz clock and holds the last torque, like real drives.
        Free = 1 => "free",
    }
}

wire_enum! {
    /// How the plant paces itself in lockstep.
    pub enum Pace as "pace" {
        /// One period per millisecond of wall time.
        Realtime = 0 => "realtime",
        /// As fast as the two processes go.
        Asap = 1 => "asap",
    }
}

wire_enum! {
    /// What starts a daemon cycle in free coupling (lockstep cycles are driven by each state).
    pub enum Trigger as "trigger" {
        /// Absolute 1 ms deadlines on CLOCK_MONOTONIC.
        Timer = 0 => "timer",
        /// Each new joint state.
        State = 1 => "state",
    }
}

wire_enum! {
    /// Daemon states (ros2_control-like lifecycle).
    pub enum DaemonState as "daemon state" {
        /// No controller loaded.
        Unconfigured = 0 => "unconfigured",
        /// A controller is loaded; no run.
        Idle = 1 => "idle",
        Running = 2 => "running",
        /// A run was stopped by a safety check; `stop` or `load` clears it.
        Fault = 3 => "fault",
    }
}

wire_enum! {
    /// Plant states.
    pub enum PlantState as "plant state" {
        Idle = 0 => "idle",
        /// Set up for a run, waiting for `start`.
        Ready = 1 => "ready",
        Running = 2 => "running",
        Done = 3 => "done",
    }
}

wire_enum! {
    /// Commands for the daemon.
    pub enum DaemonCommand as "daemon command" {
        Status = 0 => "status",
        /// Load `controller` with `gains` and options; resets timing statistics.
        Load = 1 => "load",
        /// Reset the controller to rest and start answering states of `run_id`.
        Start = 2 => "start",
        Stop = 3 => "stop",
        Shutdown = 4 => "shutdown",
        /// Stall the cycle for `arg` ms (fault injection; needs `--allow-inject`).
        Inject = 5 => "inject",
        /// During a run: `controller` with `gains` (and the load's options) takes over at the
        /// state of run time `at_t` (NaN: the next state) by `transfer`.
        Switch = 6 => "switch",
        /// During a run: the running controller's gains changed where `gains` is not NaN,
        /// checked like a file, applied as a bumpless switch at `at_t`.
        Set = 7 => "set",
    }
}

wire_enum! {
    /// What a daemon `inject` does (test deployments only, `--allow-inject`).
    pub enum DaemonFault as "daemon fault" {
        /// The cycle thread stalls for `arg` ms.
        Stall = 0 => "stall",
        /// The controller's next output is NaN on joint 1 (exercises the fallback).
        NanOutput = 1 => "nan-output",
    }
}

wire_enum! {
    /// How a switched-in controller takes over (control's `switching::Transfer`).
    pub enum TransferKind as "transfer" {
        Bumpless = 0 => "bumpless",
        Plain = 1 => "plain",
        Ramp = 2 => "ramp",
    }
}

wire_enum! {
    /// Commands for the plant.
    pub enum PlantCommand as "plant command" {
        Status = 0 => "status",
        /// Set up a scenario (initial state, disturbance, m3, ticks, coupling) for `run_id`.
        Setup = 1 => "setup",
        Start = 2 => "start",
        Stop = 3 => "stop",
        Shutdown = 4 => "shutdown",
        /// A fault on cue in the run in progress (`fault_*` fields).
        Inject = 5 => "inject",
    }
}

wire_enum! {
    /// Realisation of the fractional operators.
    pub enum Method as "method" {
        /// Oustaloup, N = 5 over [1e-3, 1e3] rad/s (SPEC §6).
        Oustaloup = 0 => "oustaloup",
        /// Grünwald–Letnikov, eq. (19), with a memory of `gl_memory` samples.
        GrunwaldLetnikov = 1 => "gl",
    }
}

wire_enum! {
    /// Why a run ended early, a fault was raised or a safe action engaged.
    pub enum Cause as "cause" {
        None = 0 => "none",
        /// The daemon saw no fresh joint state for its deadline (plant dead, stalled or
        /// frozen).
        StateTimeout = 1 => "state-timeout",
        /// The first joint state of a run did not come in time.
        FirstStateTimeout = 2 => "first-state-timeout",
        /// A joint state was not finite or beyond ±10 rad.
        BadState = 3 => "bad-state",
        /// The controller's output was not finite.
        BadOutput = 4 => "bad-output",
        /// Stopped by a `stop` command.
        Stopped = 5 => "stopped",
        /// Stopped by SIGTERM or SIGINT.
        Signal = 6 => "signal",
        /// The client that started the run stopped renewing it (it died or hung).
        ClientGone = 7 => "client-gone",
        /// The plant aborted the run.
        PlantAborted = 8 => "plant-aborted",
        /// The plant received no torque for its deadline (daemon dead or stalled).
        TorqueTimeout = 9 => "torque-timeout",
        /// The daemon sent its safe torque (it is in fault or stopping).
        DaemonSafe = 10 => "daemon-safe",
        /// A `load`, `start` or `shutdown` ended the run.
        Superseded = 11 => "superseded",
        /// The controller's output stayed at the torque limit beyond the configured time
        /// (the fallback took over).
        Saturated = 12 => "saturated",
    }
}

impl Cause {
    /// One line for people.
    pub fn describe(self) -> &'static str {
        match self {
            Cause::None => "no fault",
            Cause::StateTimeout => "no fresh joint state within the deadline",
            Cause::FirstStateTimeout => "the first joint state of the run did not come in time",
            Cause::BadState => "a joint state was not finite or beyond ±10 rad",
            Cause::BadOutput => "the controller's output was not finite",
            Cause::Stopped => "stopped by command",
            Cause::Signal => "stopped by a signal (SIGTERM/SIGINT)",
            Cause::ClientGone => "the client that started the run stopped renewing it",
            Cause::PlantAborted => "the plant aborted the run",
            Cause::TorqueTimeout => "no torque within the plant's deadline",
            Cause::DaemonSafe => "the daemon commanded its safe torque",
            Cause::Superseded => "ended by a new command (load, start or shutdown)",
            Cause::Saturated => "the controller's output stayed at the torque limit",
        }
    }
}

wire_enum! {
    /// What the plant does when commands stop coming.
    pub enum SafeAction as "safe action" {
        /// Engage the (simulated) holding brakes: every joint held where it is.
        Brake = 1 => "brake",
        /// Apply zero torque (the arm moves under gravity and the disturbance).
        ZeroTorque = 2 => "zero-torque",
    }
}

/// Joint state, published by the plant at every tick `seq`.
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("fofpid.JointState.v2")]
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
    /// With `STATE_SAFE` or `STATE_ABORTED`: why ([`Cause`]).
    pub cause: u32,
}

/// The last state of a run: measured for the metrics, no torque is applied after it.
pub const STATE_FINAL: u32 = 1;
/// The plant's safe action is engaged (brakes or zero torque); `cause` says why.
pub const STATE_SAFE: u32 = 2;
/// The plant aborted the run; this is its last state. `cause` says why.
pub const STATE_ABORTED: u32 = 4;
/// The state is what the plant's sensor models measured (a plant file turned some on), not
/// the true state.
pub const STATE_MEASURED: u32 = 8;
/// A fault (scheduled or injected) acts on this tick.
pub const STATE_FAULT_ACTIVE: u32 = 16;

/// Torque command, published by the daemon in answer to one joint state.
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("fofpid.TorqueCommand.v3")]
pub struct TorqueCommand {
    pub run_id: u64,
    /// The daemon's cycle that sent it (its `Telemetry::seq`): consecutive within a run, so
    /// a gap is a lost command. In free coupling `answers_seq` may repeat or jump; this not.
    pub seq: u64,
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
    /// With `STATUS_SAFE`: why ([`Cause`]).
    pub cause: u32,
}

/// The daemon's safe command (zero torque): it is in fault or stopping; `cause` says why. A
/// plant engages its safe action on it.
pub const STATUS_SAFE: u32 = 1;

/// One sample per daemon cycle.
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("fofpid.Telemetry.v3")]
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
    /// CLOCK_MONOTONIC ns at publish (a recording's log time).
    pub publish_ns: u64,
    /// `TELEMETRY_*` flags.
    pub flags: u32,
    /// With `TELEMETRY_FAULT` or `TELEMETRY_ABORTED`: why ([`Cause`]).
    pub cause: u32,
}

/// The cycle answered the run's final state.
pub const TELEMETRY_FINAL: u32 = 1;
/// The state was rejected (non-finite or out of range); the torque sent was zero.
pub const TELEMETRY_BAD_STATE: u32 = 2;
/// The cycle re-used a state it had already answered (free coupling).
pub const TELEMETRY_STALE: u32 = 4;
/// The daemon entered `fault` here and commanded its safe torque; the run is over.
pub const TELEMETRY_FAULT: u32 = 8;
/// The cycle switched controller (or gains) at this sample; see [`SwitchRecord`].
pub const TELEMETRY_SWITCH: u32 = 32;
/// The configured fallback controller took over at this sample (the run goes on with it).
pub const TELEMETRY_FALLBACK: u32 = 64;
/// The run ended here without a fault of the daemon's (stop, signal, client gone, plant
/// abort); the run is over.
pub const TELEMETRY_ABORTED: u32 = 16;

/// Whether a telemetry sample of these `flags` and `cause` closes the run without a cycle of
/// its own: an abort, or a fault from outside the control law (a peer's deadline, the client
/// gone, a stop). A rejected state or output (`BadState`, `BadOutput`) is a cycle that ran.
pub fn closes_run(flags: u32, cause: u32) -> bool {
    flags & TELEMETRY_ABORTED != 0
        || (flags & TELEMETRY_FAULT != 0
            && !matches!(
                Cause::from_wire(cause),
                Some(Cause::BadState | Cause::BadOutput)
            ))
}

#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("fofpid.DaemonRequest.v5")]
pub struct DaemonRequest {
    pub protocol: u32,
    /// [`DaemonCommand`].
    pub kind: u32,
    pub run_id: u64,
    /// Controller code (control's `ControllerId::code`).
    pub controller: u32,
    /// [`Method`].
    pub method: u32,
    pub gl_memory: u32,
    pub feedforward: u32,
    /// Per joint, the parameters in the structure's Table III order (control's `Gains::table`).
    pub gains: [[f64; MAX_PARAMS]; 3],
    /// Per joint, the derivative filter's cut-off in rad/s (control's `Gains::filters`); 0:
    /// no filter.
    pub filters: [f64; 3],
    /// Per joint, the friction compensation's `[viscous N·m·s/rad, Coulomb N·m]`
    /// (control's `Gains::friction`); 0: that term absent.
    pub friction: [[f64; 2]; 3],
    /// [`SyncMode`] of the run.
    pub sync: u32,
    pub _reserved: u32,
    /// `inject`: how long the cycle stalls, ms (test builds of a deployment only: the daemon
    /// refuses it unless started with `--allow-inject`).
    pub arg: u64,
    /// `switch`, `set`: the run time (s) of the state the new controller takes over at; NaN:
    /// the next state.
    pub at_t: f64,
    /// `switch`, `set`: [`TransferKind`].
    pub transfer: u32,
    /// With [`TransferKind::Ramp`]: over how many periods.
    pub ramp_periods: u32,
    /// `inject`: [`DaemonFault`].
    pub fault: u32,
    /// `start`: the scenario the client set up at the plant (its `WireEnum` code) and its
    /// ticks, so that the run's start event says what ran (for recordings and `replay`).
    pub scenario: u32,
    pub ticks: u64,
}

impl DaemonRequest {
    /// A request of `kind` with everything else at its default.
    pub fn command(kind: DaemonCommand) -> Self {
        DaemonRequest {
            kind: kind.to_wire(),
            ..Default::default()
        }
    }

    pub fn kind(&self) -> Result<DaemonCommand, WireError> {
        DaemonCommand::decode(self.kind)
    }

    pub fn sync(&self) -> Result<SyncMode, WireError> {
        SyncMode::decode(self.sync)
    }
}

impl Default for DaemonRequest {
    fn default() -> Self {
        DaemonRequest {
            protocol: PROTOCOL_VERSION,
            kind: DaemonCommand::Status as u32,
            run_id: 0,
            controller: 0,
            method: Method::Oustaloup as u32,
            gl_memory: 0,
            feedforward: 0,
            gains: [[0.0; MAX_PARAMS]; 3],
            filters: [0.0; 3],
            friction: [[0.0; 2]; 3],
            sync: SyncMode::Lockstep as u32,
            _reserved: 0,
            arg: 0,
            at_t: f64::NAN,
            transfer: TransferKind::Bumpless as u32,
            ramp_periods: 0,
            fault: DaemonFault::Stall as u32,
            scenario: u32::MAX,
            ticks: 0,
        }
    }
}

/// p50, p99, p99.9, max and count of one timing figure, in ns.
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("fofpid.TimingSummary.v2")]
pub struct TimingSummary {
    pub p50_ns: u64,
    pub p99_ns: u64,
    pub p999_ns: u64,
    pub max_ns: u64,
    pub count: u64,
}

/// Index of each timing figure in `DaemonReply::timing`.
pub mod figure {
    pub const WAKE_LATENCY: usize = 0;
    pub const COMPUTE: usize = 1;
    pub const STATE_AGE: usize = 2;
    pub const ROUND_TRIP: usize = 3;
    pub const NAMES: [&str; 4] = ["wake-up latency", "compute", "state age", "round trip"];
}

#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("fofpid.DaemonReply.v6")]
pub struct DaemonReply {
    pub protocol: u32,
    /// 1 when the command was carried out.
    pub ok: u32,
    /// [`DaemonState`].
    pub state: u32,
    /// Loaded controller code, `u32::MAX` when none.
    pub controller: u32,
    pub run_id: u64,
    /// Cycles since start of the process.
    pub cycles: u64,
    /// Ticks skipped because a cycle was late, in the current (or last) run.
    pub overruns: u64,
    /// Ticks skipped because a cycle was late, since the start of the process.
    pub overruns_total: u64,
    /// Trigger the daemon runs with ([`Trigger`]).
    pub trigger: u32,
    /// 1 when real-time scheduling is in force.
    pub realtime: u32,
    pub timing: [TimingSummary; 4],
    /// The last fault (or early end) of a run, [`Cause::None`] if none since the last load.
    pub fault: FaultRecord,
    /// The cycle thread's loop count: it moves while the cycle makes progress.
    pub heartbeat: u64,
    /// The daemon's process id.
    pub pid: u32,
    /// 1 while the fallback controller runs in place of the loaded one (until the next load).
    pub fallback_active: u32,
    /// CLOCK_MONOTONIC ns when the daemon entered `state` (as its supervisor saw it, ±1 ms).
    pub state_since_ns: u64,
    pub message: [u8; MESSAGE_LEN],
    /// The real-time set-up in force (the cycle thread's), read back after set-up.
    pub rt: RtState,
    /// The last controller switch (or gain change) of the current or last run.
    pub switch: SwitchRecord,
    /// [`SyncMode`] of the current or last run; `u32::MAX` before the first.
    pub sync: u32,
    pub _reserved2: u32,
}

wire_enum! {
    /// What a [`RunEvent`] tells.
    pub enum RunEventKind as "run event" {
        /// A run started with this controller, gains and options.
        Start = 0 => "start",
        /// From `tick` on, this controller (or these gains) ran.
        Switch = 1 => "switch",
    }
}

/// What fofpidd runs, published by its supervisor on `NS/daemon/run_events` when a run starts
/// and at every switch or gain change it carried out, with the exact gains: a recording that
/// has them can be replayed with its whole history.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("fofpid.RunEvent.v2")]
pub struct RunEvent {
    pub run_id: u64,
    /// [`RunEventKind`].
    pub kind: u32,
    /// Controller code, and its gains in the controller's table form (as in a `load`).
    pub controller: u32,
    pub gains: [[f64; MAX_PARAMS]; 3],
    /// rad/s per joint, 0 for none.
    pub filters: [f64; 3],
    /// Per joint the friction compensation `[viscous, Coulomb]`, 0 for an absent term.
    pub friction: [[f64; 2]; 3],
    /// [`Method`], its memory, feed-forward (0/1).
    pub method: u32,
    pub gl_memory: u32,
    pub feedforward: u32,
    /// Start: [`SyncMode`]; switch: [`TransferKind`].
    pub mode: u32,
    /// Switch: the ramp's periods.
    pub ramp_periods: u32,
    /// Start: the scenario's `WireEnum` code as the client gave it (`u32::MAX`: not given).
    pub scenario: u32,
    /// Start: the run's ticks; switch: the tick of the state it took over at.
    pub tick: u64,
    /// Switch: the telemetry sample it took over at.
    pub seq: u64,
    pub publish_ns: u64,
}

impl Default for RunEvent {
    fn default() -> Self {
        RunEvent {
            run_id: 0,
            kind: 0,
            controller: u32::MAX,
            gains: [[0.0; MAX_PARAMS]; 3],
            filters: [0.0; 3],
            friction: [[0.0; 2]; 3],
            method: 0,
            gl_memory: 0,
            feedforward: 0,
            mode: 0,
            ramp_periods: 0,
            scenario: u32::MAX,
            tick: 0,
            seq: 0,
            publish_ns: 0,
        }
    }
}

/// A switch of controller (or of gains) during a run, as the cycle carried it out.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("fofpid.SwitchRecord.v1")]
pub struct SwitchRecord {
    /// Switches carried out in the run (0: none; the rest of the record is then empty).
    pub count: u32,
    /// 1 while a switch is staged and not yet due.
    pub pending: u32,
    /// Controller codes, outgoing and incoming.
    pub from: u32,
    pub to: u32,
    /// [`TransferKind`], and the ramp's periods.
    pub transfer: u32,
    pub ramp_periods: u32,
    /// Bit `j` set: joint `j + 1`'s output could not be matched (no integral gain).
    pub unmatched: u32,
    /// 1 for a `set` (same controller, new gains).
    pub gains_only: u32,
    /// The telemetry sample of the switch period (flagged `TELEMETRY_SWITCH`) and its run time.
    pub seq: u64,
    pub t: f64,
    /// CLOCK_MONOTONIC ns: the command's arrival at fofpidd, and the swap.
    pub requested_ns: u64,
    pub applied_ns: u64,
    /// The switch period's compute time, ns.
    pub compute_ns: u64,
}

/// When and why a run ended early, as the side that noticed measured it.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("fofpid.FaultRecord.v3")]
pub struct FaultRecord {
    /// [`Cause`].
    pub cause: u32,
    /// The joint (1-3) the cause was seen on; 0 when it is not a joint's.
    pub joint: u32,
    pub run_id: u64,
    /// The run's last state when it was noticed (both services number an event by the
    /// state it came after; a bad state or output: that state).
    pub seq: u64,
    /// CLOCK_MONOTONIC ns when it was noticed.
    pub at_ns: u64,
    /// Publish time of the last fresh joint state (plant: receipt of the last fresh torque).
    pub last_ok_ns: u64,
    /// Time spent waiting for the late message, as the noticing side counted it: its own
    /// stalls (descheduling, VM pauses) do not count, so this is what the deadline is on.
    pub waited_ns: u64,
    /// With `joint`: the value seen (the bad angle or rate, the bad or saturated output).
    pub value: f64,
    /// 1 when the configured fallback controller took over because of this (the run went on).
    pub fallback: u32,
    pub _reserved: u32,
}

impl FaultRecord {
    pub fn cause(&self) -> Cause {
        Cause::from_wire(self.cause).unwrap_or(Cause::None)
    }

    /// The joint and value, as `: joint 2 = NaN`, when the record has them.
    pub fn detail(&self) -> String {
        if self.joint == 0 {
            String::new()
        } else {
            format!(" (joint {}: {})", self.joint, self.value)
        }
    }
}

impl DaemonReply {
    pub fn state(&self) -> Result<DaemonState, WireError> {
        DaemonState::decode(self.state)
    }
    pub fn trigger(&self) -> Result<Trigger, WireError> {
        Trigger::decode(self.trigger)
    }
    pub fn message(&self) -> String {
        message(&self.message)
    }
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
            overruns_total: 0,
            trigger: 0,
            realtime: 0,
            timing: [TimingSummary::default(); 4],
            fault: FaultRecord::default(),
            heartbeat: 0,
            pid: 0,
            fallback_active: 0,
            state_since_ns: 0,
            message: [0; MESSAGE_LEN],
            rt: RtState::default(),
            switch: SwitchRecord::default(),
            sync: u32::MAX,
            _reserved2: 0,
        }
    }
}

#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("fofpid.PlantRequest.v3")]
pub struct PlantRequest {
    pub protocol: u32,
    /// [`PlantCommand`].
    pub kind: u32,
    pub run_id: u64,
    /// Scenario code ([`WireEnum`] of `ScenarioId`), for reports.
    pub scenario: u32,
    /// [`SyncMode`].
    pub sync: u32,
    /// [`Pace`].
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
    /// `inject`: the fault's code (`hardware::FaultKind::code`), joint (0-2), start (run
    /// time, s; negative: now), duration (s; infinite: to the end of the run) and value.
    pub fault_kind: u32,
    pub fault_joint: u32,
    pub fault_at_s: f64,
    pub fault_for_s: f64,
    pub fault_value: f64,
    /// `setup`: an absolute path of a plant file on this machine for this run (NUL-padded
    /// UTF-8); empty: the plant's own (its --plant, or the ideal plant).
    pub plant_path: [u8; PLANT_PATH_LEN],
}

/// Longest plant-file path a setup can carry, bytes.
pub const PLANT_PATH_LEN: usize = 256;

impl PlantRequest {
    /// A request of `kind` with everything else at its default.
    pub fn command(kind: PlantCommand) -> Self {
        PlantRequest {
            kind: kind.to_wire(),
            ..Default::default()
        }
    }

    pub fn kind(&self) -> Result<PlantCommand, WireError> {
        PlantCommand::decode(self.kind)
    }
}

impl Default for PlantRequest {
    fn default() -> Self {
        PlantRequest {
            protocol: PROTOCOL_VERSION,
            kind: PlantCommand::Status as u32,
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
            fault_kind: 0,
            fault_joint: 0,
            fault_at_s: -1.0,
            fault_for_s: f64::INFINITY,
            fault_value: 0.0,
            plant_path: [0; PLANT_PATH_LEN],
        }
    }
}

#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("fofpid.PlantReply.v4")]
pub struct PlantReply {
    pub protocol: u32,
    pub ok: u32,
    /// [`PlantState`].
    pub state: u32,
    pub _reserved: u32,
    pub run_id: u64,
    /// Current tick of the run.
    pub tick: u64,
    /// Free coupling: periods integrated with a torque that answered an older state.
    pub late: u64,
    /// Free coupling: periods with no torque received at all yet.
    pub missing: u64,
    /// The safe action engaged now ([`SafeAction`]), 0 when none.
    pub safe: u32,
    /// The plant's process id.
    pub pid: u32,
    /// The last time the safe action engaged or a run was aborted.
    pub fault: FaultRecord,
    pub message: [u8; MESSAGE_LEN],
    /// The real-time set-up in force (the plant loop's thread), read back after set-up.
    pub rt: RtState,
    /// The plant file the run set up now is on (the setup's, else plant-sim's own
    /// `--plant`), or with no run set up plant-sim's own: an absolute path, NUL-padded UTF-8;
    /// empty: the ideal arm of the SPEC.
    pub plant_path: [u8; PLANT_PATH_LEN],
}

impl PlantReply {
    pub fn state(&self) -> Result<PlantState, WireError> {
        PlantState::decode(self.state)
    }
    pub fn message(&self) -> String {
        message(&self.message)
    }
    /// [`PlantReply::plant_path`]: `None` for the ideal arm.
    pub fn plant_file(&self) -> Option<String> {
        let text = message(&self.plant_path);
        (!text.is_empty()).then_some(text)
    }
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
            safe: 0,
            pid: 0,
            fault: FaultRecord::default(),
            message: [0; MESSAGE_LEN],
            rt: RtState::default(),
            plant_path: [0; PLANT_PATH_LEN],
        }
    }
}

/// Length of [`RtState`]'s text of what was refused.
pub const RT_PROBLEMS_LEN: usize = 768;

/// What real-time set-up is in force in a service, as it read it back from the kernel after
/// set-up (never what was asked for alone): the thread that runs its loop, memory locking,
/// affinity, the CPU-latency request, and the limits that decided them.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("fofpid.RtState.v1")]
pub struct RtState {
    /// 1 once the service has read its set-up back.
    pub known: u32,
    /// The loop thread's `SCHED_*` policy, Linux's numbers (0 other, 1 fifo, 2 rr, 3 batch,
    /// 5 idle, 6 deadline).
    pub policy: i32,
    /// Its real-time priority (0 outside FIFO/RR).
    pub priority: i32,
    /// The priority the configuration asked for (0: none).
    pub requested_priority: i32,
    /// 1 when `mlockall` was asked for.
    pub lock_requested: u32,
    /// 1 when `mlockall(MCL_CURRENT | MCL_FUTURE)` is in force.
    pub memory_locked: u32,
    /// Locked memory (`VmLck`), KiB.
    pub locked_kib: u64,
    /// The CPUs the loop thread may run on, bit `i` for CPU `i` (the first 64).
    pub affinity: u64,
    /// `/dev/cpu_dma_latency` held at this many µs; -1 when not held.
    pub dma_latency_us: i32,
    /// 1 when everything asked for is in force.
    pub complete: u32,
    /// `RLIMIT_RTPRIO`, `u64::MAX` unlimited.
    pub rlimit_rtprio: u64,
    /// `RLIMIT_MEMLOCK`, bytes, `u64::MAX` unlimited.
    pub rlimit_memlock: u64,
    /// Bit 0: CAP_SYS_NICE, bit 1: CAP_IPC_LOCK (effective).
    pub caps: u32,
    /// Threads of the process.
    pub threads: u32,
    /// One line: what is in force.
    pub summary: [u8; MESSAGE_LEN],
    /// What was asked for and is not in force, each with the limit that refused it, one per
    /// line; empty when complete.
    pub problems: [u8; RT_PROBLEMS_LEN],
}

impl Default for RtState {
    fn default() -> Self {
        RtState {
            known: 0,
            policy: 0,
            priority: 0,
            requested_priority: 0,
            lock_requested: 0,
            memory_locked: 0,
            locked_kib: 0,
            affinity: 0,
            dma_latency_us: -1,
            complete: 0,
            rlimit_rtprio: 0,
            rlimit_memlock: 0,
            caps: 0,
            threads: 0,
            summary: [0; MESSAGE_LEN],
            problems: [0; RT_PROBLEMS_LEN],
        }
    }
}

impl RtState {
    /// Whether the loop thread runs SCHED_FIFO or SCHED_RR.
    pub fn realtime(&self) -> bool {
        self.known != 0 && matches!(self.policy, 1 | 2)
    }
    pub fn summary(&self) -> String {
        message(&self.summary)
    }
    /// What was refused, one item each.
    pub fn problems(&self) -> Vec<String> {
        message(&self.problems)
            .lines()
            .filter(|l| !l.is_empty())
            .map(str::to_string)
            .collect()
    }
    /// `SCHED_FIFO`, `SCHED_OTHER`, …
    pub fn policy_name(&self) -> &'static str {
        match self.policy {
            0 => "SCHED_OTHER",
            1 => "SCHED_FIFO",
            2 => "SCHED_RR",
            3 => "SCHED_BATCH",
            5 => "SCHED_IDLE",
            6 => "SCHED_DEADLINE",
            _ => "unknown",
        }
    }
    /// The CPUs of [`RtState::affinity`].
    pub fn cpus(&self) -> Vec<usize> {
        (0..64).filter(|c| self.affinity & (1 << c) != 0).collect()
    }
}

/// Writes `text` into a fixed message field, cut at a character boundary.
pub fn set_message<const N: usize>(field: &mut [u8; N], text: &str) {
    *field = [0; N];
    let mut end = text.len().min(N);
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    field[..end].copy_from_slice(&text.as_bytes()[..end]);
}

/// Reads a fixed message field.
pub fn message<const N: usize>(field: &[u8; N]) -> String {
    let end = field.iter().position(|b| *b == 0).unwrap_or(N);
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
    fn enums_round_trip_and_refuse_unknown_codes() {
        for m in SyncMode::ALL {
            assert_eq!(SyncMode::decode(m.to_wire()), Ok(*m));
            assert_eq!(m.as_str().parse::<SyncMode>(), Ok(*m));
        }
        assert_eq!(Trigger::from_wire(7), None);
        let e = Trigger::decode(7).unwrap_err().to_string();
        assert!(
            e.contains("trigger code 7") && e.contains("0 timer, 1 state"),
            "{e}"
        );
        assert_eq!(DaemonState::decode(3), Ok(DaemonState::Fault));
        assert!("fast"
            .parse::<Pace>()
            .unwrap_err()
            .to_string()
            .contains("realtime, asap"));
        assert_eq!(Method::GrunwaldLetnikov.as_str(), "gl");
    }
}
