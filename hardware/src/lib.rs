//! What a real arm adds to the ideal plant, as plain structs with `new`, `reset` and `step`
//! (no clock, no I/O), so that plant-sim, the offline simulator and the tuner run the same
//! bits: [`sensor`] (encoder quantisation, velocity by differencing or a noisy tachometer,
//! seeded Gaussian noise, a delay of k samples) and [`actuator`] (torque and rate limits, a
//! first-order motor lag, viscous and Coulomb friction); [`plant`] reads them, with the arm,
//! from a plant description file; [`closed_loop`] runs a scenario against them offline.
//!
//! Every model is off by default, and a model that is off returns its input unchanged, to the
//! bit: with everything off the plant is the ideal one of the specification.

pub mod actuator;
pub mod closed_loop;
pub mod fault;
pub mod noise;
pub mod plant;
pub mod sensor;

pub use actuator::{Actuator, ActuatorConfig, Friction};
pub use closed_loop::HardwarePlant;
pub use fault::{Fault, FaultKind, Faults};
pub use noise::Gaussian;
pub use plant::{PlantDesc, PlantFileError};
pub use sensor::{Sensor, SensorConfig, Velocity};
