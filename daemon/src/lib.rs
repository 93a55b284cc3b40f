//! Control core of the fractional-order fuzzy PID controllers for the three-link arm: the
//! Mamdani fuzzy PD, Oustaloup and Grünwald–Letnikov fractional operators, the eight
//! controller structures, feedback linearisation, gain sets, metrics and the offline closed
//! loop. Pure code: no IPC, no clock, no logging, so the same code runs in the daemon's 1 kHz
//! cycle, the offline simulator and the tuner.

pub mod closed_loop;
pub mod controller;
pub mod cycle;
pub mod fuzzy;
pub mod gains;
pub mod linearisation;
pub mod metrics;
pub mod operators;
pub mod oustaloup;
pub mod rt;
pub mod service;
pub mod structures;
pub mod timing;

pub use controller::{ControlOptions, Controller};
pub use gains::{GainError, GainSet};
pub use structures::ControllerId;
