//! `fofpidd`, the controller daemon: the process around the control core. Its 1 kHz cycle is
//! wait → read → update → write:
//!
//! - [`trigger`]: the wait, as policy (timer deadlines, bounded spinning for states);
//! - [`cycle`]: the pure update, controller and feedback linearisation with timing, on a clock
//!   passed in;
//! - [`service`]: the ports, the lifecycle (unconfigured → idle → running → idle, or fault) and
//!   the command server;
//! - [`rt`]: real-time set-up (SCHED_FIFO, mlockall, affinity).
//!
//! To put a real arm behind it, nothing here changes: the arm's driver publishes
//! `NS/joint_state` and subscribes to `NS/torque` as `plant-sim` does (see `shm-schema`).

pub mod cycle;
pub mod rt;
pub mod service;
pub mod trigger;

/// What can stop the daemon.
#[derive(Debug, thiserror::Error)]
pub enum DaemonError {
    #[error(transparent)]
    Transport(#[from] shm_schema::TransportError),
}
