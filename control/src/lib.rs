//! The pure control core of the fractional-order fuzzy PID controllers for the three-link
//! arm: the Mamdani fuzzy PD ([`fuzzy`]), Oustaloup and Grünwald–Letnikov fractional operators
//! ([`oustaloup`], [`operators`]), the eight controller structures ([`structures`]), feedback
//! linearisation ([`linearisation`]), typed gain sets ([`gains`]) and metrics ([`metrics`]).
//! The offline closed loop that runs them against the arm is the `fofpid-engine` crate.
//!
//! No IPC, no clock reads, no logging: it depends on the arm model and nalgebra (plus serde and
//! toml for gain files) and nothing else, so the same code runs in the daemon's 1 kHz cycle,
//! the offline simulator and the tuner. `tests/tests/architecture.rs` fails if that changes.

pub mod controller;
pub mod fuzzy;
pub mod gains;
pub mod linearisation;
pub mod metrics;
pub mod operators;
pub mod oustaloup;
pub mod structures;
pub mod switching;

pub use controller::{ControlOptions, Controller};
pub use gains::{GainSet, Gains};
pub use operators::FractionalMethod;
pub use structures::ControllerId;

/// Everything that can go wrong in this crate: reading and checking gain sets, and naming
/// controllers.
#[derive(Debug, Clone, thiserror::Error, PartialEq)]
pub enum ControlError {
    #[error(
        "unknown controller `{given}`; valid controllers: {}",
        structures::valid_controllers()
    )]
    UnknownController { given: String },
    #[error("controller code {code} unknown; valid: {}", ControllerId::codes())]
    UnknownCode { code: u32 },
    #[error("{file}: cannot read: {message}")]
    Io { file: String, message: String },
    #[error("{file}: {message}")]
    Syntax { file: String, message: String },
    #[error(
        "{file}: unknown controller `{given}`; valid controllers: {}",
        structures::valid_controllers()
    )]
    UnknownControllerIn { file: String, given: String },
    #[error("{file}: `controller` is `{found}`, but `{expected}` was asked for")]
    WrongController {
        file: String,
        expected: ControllerId,
        found: ControllerId,
    },
    #[error("{file}: missing table [{joint}]; {controller} needs [L1], [L2] and [L3], each with {}", controller.param_names().join(", "))]
    MissingJoint {
        file: String,
        joint: &'static str,
        controller: ControllerId,
    },
    #[error("{file}: [{joint}] {}; {controller} takes exactly {}", message.trim_end(), controller.param_names().join(", "))]
    Joint {
        file: String,
        joint: &'static str,
        controller: ControllerId,
        message: String,
    },
    #[error("{file}: [{joint}] `{field}` = {value} is out of range; allowed: {allowed}")]
    OutOfRange {
        file: String,
        joint: &'static str,
        field: &'static str,
        value: f64,
        allowed: &'static str,
    },
    #[error("no built-in gain set `{set}` for {controller}; built-in sets: {available}; or give a path to a TOML file")]
    NoBuiltin {
        set: String,
        controller: ControllerId,
        available: String,
    },
    #[error("{controller} needs {expected} parameters (3 joints), got {got}")]
    ParamCount {
        controller: ControllerId,
        expected: usize,
        got: usize,
    },
}

impl ControlError {
    /// An out-of-range parameter of a gain set from `origin`.
    pub fn range(origin: &str, e: gains::RangeError) -> Self {
        ControlError::OutOfRange {
            file: origin.to_string(),
            joint: e.joint,
            field: e.field,
            value: e.value,
            allowed: e.allowed,
        }
    }
}
