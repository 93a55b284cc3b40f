//! `plant-sim`, the hardware stand-in: the arm model ([`arm`]) behind iceoryx2, as a real arm's
//! driver would sit behind the same services. It publishes the joint state every period and
//! applies the torque the daemon sends back, in `lockstep` (wait for the torque answering
//! each state) or `free` coupling (own 1 kHz clock, hold the last torque), and takes its safe
//! action when torques stop coming ([`service`]). [`config`] reads and checks its TOML file.

pub mod config;
pub mod service;

/// What can stop the plant process.
#[derive(Debug, thiserror::Error)]
pub enum PlantError {
    #[error(transparent)]
    Transport(#[from] shm_schema::TransportError),
    #[error("plant-sim is already running in namespace `{namespace}`{}; stop it first (or use another --namespace)", pid.map(|p| format!(", pid {p}")).unwrap_or_default())]
    AlreadyRunning { namespace: String, pid: Option<u32> },
    #[error(transparent)]
    Config(#[from] svc::ConfigError),
    #[error("{0}")]
    Thread(String),
    #[error("plant `{path}`: its absolute path is {len} bytes, longer than the {} that plant-sim's replies carry (`status` and each run name the plant file); use a shorter path", shm_schema::PLANT_PATH_LEN)]
    PlantPathTooLong { path: String, len: usize },
}
