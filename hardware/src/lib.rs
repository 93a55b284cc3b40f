//! What a real arm adds to the ideal plant, as plain structs with `new`, `reset` and `step`
//! (no clock, no I/O), so that plant-sim, the offline simulator and the tuner run the same
//! bits: [`sensor`] (encoder quantisation, velocity by differencing or a noisy tachometer,
//! seeded Gaussian noise, a delay of k samples) and [`actuator`] (torque and rate limits, a
//! first-order motor lag, viscous and Coulomb friction).
//!
//! Every model is off by default, and a model that is off returns its input unchanged, to the
//! bit: with everything off the plant is the ideal one of the specification.

pub mod actuator;
pub mod noise;
pub mod sensor;

pub use actuator::{Actuator, ActuatorConfig, Friction};
pub use noise::Gaussian;
pub use sensor::{Sensor, SensorConfig, Velocity};
