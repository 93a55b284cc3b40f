//! What a real arm adds to the ideal plant, as plain structs with `new`, `reset` and `step`
//! (no clock, no I/O), so that plant-sim, the offline simulator and the tuner run the same
//! bits: [`sensor`] (encoder quantisation, velocity by differencing or a noisy tachometer,
//! seeded Gaussian noise, a delay of k samples) and [`actuator`] (torque and rate limits, a
//! first-order motor lag, viscous and Coulomb friction); [`plant`] reads them, with the arm,
//! from a plant description file; [`stand_in`] puts them around the arm: the plant side
//! that plant-sim runs and the offline engine runs between the controller's steps.
//!
//! Every model is off by default, and a model that is off returns its input unchanged, to the
//! bit: with everything off the plant is the ideal one of the specification.

pub mod actuator;
pub mod fault;
pub mod noise;
pub mod plant;
pub mod sensor;
pub mod stand_in;

pub use actuator::{Actuator, ActuatorConfig, Friction};
pub use fault::{Fault, FaultKind, Faults};
pub use noise::Gaussian;
pub use plant::{PlantDesc, PlantFileError};
pub use sensor::{Sensor, SensorConfig, Velocity};
pub use stand_in::HardwarePlant;
