//! The offline research tools, as a library with no IPC in its dependency tree (so it can be
//! bound to other languages): every run is the offline engine's (`fofpid-engine`).
//!
//! - [`tune`] with [`mvpa`] (the Most Valuable Player Algorithm over the ITSE, SPEC §10);
//! - [`sweep`] (robustness maps over payload, masses, disturbance, initial offset; shards);
//! - [`report`] with [`paper`] (the paper's Tables III–VIII and conclusions) and
//!   [`figures`] (the figures, with the plotting helpers the benchmark shares);
//! - [`inspect`] (the fuzzy map's surface, Oustaloup's frequency response);
//! - [`results`] (metrics tables, JSON, trajectory CSV), [`files`] (atomic writes) and
//!   [`progress`] (a bar on a terminal, log lines elsewhere).

pub mod figures;
pub mod files;
pub mod inspect;
pub mod mvpa;
pub mod paper;
pub mod progress;
pub mod report;
pub mod results;
pub mod sim_to_real;
pub mod sweep;
pub mod tune;

use std::path::PathBuf;

/// Everything that can go wrong in the research tools.
#[derive(Debug, thiserror::Error)]
pub enum ResearchError {
    #[error(transparent)]
    Control(#[from] control::ControlError),
    #[error(transparent)]
    Plant(#[from] hardware::PlantFileError),
    // The cause is part of the message and not also a `source()`: the binaries print an
    // error's whole chain, which then said it twice.
    #[error("{action} {}: {cause}", path.display())]
    Io {
        action: &'static str,
        path: PathBuf,
        cause: std::io::Error,
    },
    #[error("drawing {}: {message}", path.display())]
    Figure { path: PathBuf, message: String },
    #[error("{what}: {message}")]
    Invalid { what: String, message: String },
    #[error("interrupted: {0}")]
    Interrupted(String),
    /// A run made elsewhere (over IPC, for `report --via ipc`) failed.
    #[error("{0}")]
    Run(String),
}

impl ResearchError {
    pub fn io(action: &'static str, path: impl Into<PathBuf>, cause: std::io::Error) -> Self {
        ResearchError::Io {
            action,
            path: path.into(),
            cause,
        }
    }

    pub fn invalid(what: impl Into<String>, message: impl Into<String>) -> Self {
        ResearchError::Invalid {
            what: what.into(),
            message: message.into(),
        }
    }
}

pub type Result<T, E = ResearchError> = std::result::Result<T, E>;
