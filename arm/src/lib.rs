//! The three-link planar rigid arm of the paper (section II, SPEC §1–3): its dynamics, the RK4
//! integrator with the torque held over each control period, forward kinematics, the reference
//! trajectory and the five test scenarios; and the time constants of the whole system, each
//! defined once here.
//!
//! Pure code: no IPC, no clock, no logging. The same [`Plant`] runs inside the `plant-sim`
//! process, the offline closed loop and the tuner, and the same [`Dynamics`] is the
//! controller's nominal model, which is what makes an IPC lockstep run bit-identical to an
//! offline one.

pub mod dynamics;
pub mod integrator;
pub mod kinematics;
pub mod lanes;
pub mod math;
pub mod reference;
pub mod scenario;
pub mod schedule;

pub use dynamics::{ArmParams, Dynamics};
pub use integrator::{Plant, PlantState};
pub use lanes::{F64x4, F64x8, Mask, Real, M4, M8};
pub use scenario::{Disturbance, Scenario, ScenarioId, UnknownScenario};

/// Control period in ns (SPEC: `Ts = 1 ms`): the 1 kHz cycle of every process.
pub const PERIOD_NS: u64 = 1_000_000;
/// Control period `Ts` in s. Division of two exact integers is correctly rounded, so this is
/// bit for bit the literal `1e-3`.
pub const TS: f64 = PERIOD_NS as f64 / 1e9;
/// RK4 sub-steps per control period (SPEC §1: `h = Ts/10`).
pub const SUBSTEPS: usize = 10;
/// Number of torque-applying ticks in a 10 s scenario (`k = 0..9999`).
pub const TICKS: usize = 10_000;
/// Actuator limit, N·m (SPEC §1); the controller clamps its command to the same value.
pub const TORQUE_LIMIT: f64 = 200.0;
/// A joint angle beyond this (rad) counts as divergence (SPEC §9), and a joint state beyond it
/// is rejected by the controller daemon.
pub const MAX_ANGLE: f64 = 10.0;
