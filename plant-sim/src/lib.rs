//! `plant-sim`, the hardware stand-in: the arm model ([`arm`]) behind iceoryx2, as a real arm's
//! driver would sit behind the same services. It publishes the joint state every period and
//! applies the torque the daemon sends back, in `lockstep` (wait for the torque answering
//! each state) or `free` coupling (own 1 kHz clock, hold the last torque).

pub mod service;

/// What can stop the plant process.
#[derive(Debug, thiserror::Error)]
pub enum PlantError {
    #[error(transparent)]
    Transport(#[from] shm_schema::TransportError),
}
