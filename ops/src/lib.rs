//! Operations against a running system, over iceoryx2: everything `fofpidctl` does that talks
//! to `fofpidd` and `plant-sim`.
//!
//! - [`connection`] (commands with a one-second answer limit), [`collect`] (the pure
//!   collector that turns telemetry and states into a run's result), [`ipc`] (a scenario run:
//!   set-up, the polling loop around the collector), [`launch`] (starting `plant-sim` and
//!   `fofpidd` as child processes, for `demo`, the benchmark, `report --via ipc` and tests);
//! - [`suite`] (demo and suites of runs), [`soak`] (long runs that watch the resources),
//!   [`chaos`] (a soak with a seeded schedule of faults, every verdict checked),
//!   [`calibrate`] (the deadlines this machine needs);
//! - [`monitor`] (what a running system publishes, folded for [`top`] and [`exporter`]);
//!   [`foxglove`] (the live system in the Foxglove app) and [`scene`] (the arm in 3D);
//! - [`recording`] (MCAP recordings and their offline replay);
//! - [`bench`] (latency against the machine's floors, a module per phase).
//!
//! The offline research tools are `fofpid-research`; this crate uses its files, tables and
//! plotting helpers.

pub mod bench;
pub mod calibrate;
pub mod chaos;
pub mod collect;
pub mod connection;
pub mod exporter;
pub mod foxglove;
pub mod ipc;
pub mod launch;
pub mod monitor;
pub mod recording;
pub mod scene;
pub mod soak;
pub mod suite;
pub mod switch;
pub mod top;

use std::path::PathBuf;

/// Everything that can go wrong in an operation; the binary reports it.
#[derive(Debug, thiserror::Error)]
pub enum OpsError {
    #[error(transparent)]
    Research(#[from] research::ResearchError),
    #[error(transparent)]
    Transport(#[from] shm_schema::TransportError),
    #[error(transparent)]
    Wire(#[from] shm_schema::WireError),
    #[error(transparent)]
    Control(#[from] control::ControlError),
    #[error("{who} is not running in namespace `{namespace}` (nothing serves `{service}`); start it first, e.g. `{who} --namespace {namespace}`, or use `fofpidctl demo`")]
    NotRunning {
        who: &'static str,
        namespace: String,
        service: String,
    },
    #[error("{who} in namespace `{namespace}` did not answer within {timeout_s} s")]
    NoAnswer {
        who: &'static str,
        namespace: String,
        timeout_s: u64,
    },
    #[error("{who} refused {what}: {message}")]
    Refused {
        who: &'static str,
        what: &'static str,
        message: String,
    },
    #[error(
        "{who} speaks protocol v{version}, this fofpidctl v{}: run matching versions",
        shm_schema::PROTOCOL_VERSION
    )]
    Protocol { who: &'static str, version: u32 },
    // The cause is part of the message and not also a `source()`: the binaries print an
    // error's whole chain, which then said it twice.
    #[error("{action} {}: {cause}", path.display())]
    Io {
        action: &'static str,
        path: PathBuf,
        cause: std::io::Error,
    },
    #[error("cannot start {what}: {message}")]
    Launch { what: String, message: String },
    #[error("{tool}: {message}")]
    Tool { tool: &'static str, message: String },
    #[error("drawing {}: {message}", path.display())]
    Figure { path: PathBuf, message: String },
    #[error("{what}: {message}")]
    Invalid { what: String, message: String },
    #[error("interrupted: {0}")]
    Interrupted(String),
}

impl OpsError {
    pub fn io(action: &'static str, path: impl Into<PathBuf>, cause: std::io::Error) -> Self {
        OpsError::Io {
            action,
            path: path.into(),
            cause,
        }
    }

    pub fn invalid(what: impl Into<String>, message: impl Into<String>) -> Self {
        OpsError::Invalid {
            what: what.into(),
            message: message.into(),
        }
    }
}

pub type Result<T, E = OpsError> = std::result::Result<T, E>;
