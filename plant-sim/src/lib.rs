//! The three-link planar rigid arm of the paper (section II, SPEC §1–3): its dynamics, the RK4
//! integrator with the torque held over each control period, forward kinematics, the reference
//! trajectory and the five test scenarios.
//!
//! Pure code: no IPC, no clock, no logging. The same `Plant` runs inside the `plant-sim` process,
//! the offline closed-loop simulator and the tuner, which is what makes an IPC lockstep run
//! bit-identical to an offline one.

pub mod dynamics;
pub mod integrator;
pub mod kinematics;
pub mod reference;
pub mod scenario;
pub mod service;

pub use dynamics::{ArmParams, Dynamics};
pub use integrator::{Plant, PlantState};
pub use scenario::{Disturbance, Scenario, ScenarioId};

/// Control period `Ts` (SPEC: 1 ms).
pub const TS: f64 = 1e-3;
/// RK4 sub-steps per control period (SPEC §1: `h = Ts/10`).
pub const SUBSTEPS: usize = 10;
/// Number of torque-applying ticks in a 10 s scenario (`k = 0..9999`).
pub const TICKS: usize = 10_000;
/// Actuator limit, N·m (SPEC §1).
pub const TORQUE_LIMIT: f64 = 200.0;
