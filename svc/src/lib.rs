//! What the two long-running processes (`fofpidd`, `plant-sim`) share as services:
//!
//! - [`rt`]: SCHED_FIFO, `mlockall`, CPU affinity, each refusal reported;
//! - [`log`]: tracing to stderr with timestamps, colour only on a terminal, or JSON lines;
//! - [`notify`]: the systemd notification protocol (READY, STATUS, STOPPING, and WATCHDOG only
//!   while a heartbeat moves);
//! - [`signals`]: SIGTERM/SIGINT set a flag, a second one exits at once;
//! - [`instance`]: one instance per namespace, dead iceoryx2 nodes cleaned on start;
//! - [`config`]: errors that name the file, the key and what is allowed;
//! - [`params`]: each setting defined once (key, type, default, range, help) for the flag,
//!   the file and `--check-config`;
//! - [`calibration`]: what `fofpidctl calibrate` measured this machine to need, checked
//!   against the deadlines at start.

pub mod calibration;
pub mod config;
pub mod instance;
pub mod log;
pub mod notify;
pub mod params;
pub mod rt;
pub mod signals;

pub use config::ConfigError;
