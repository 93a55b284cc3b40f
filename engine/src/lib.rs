//! The offline closed loop of SPEC §4, written once for every offline path (simulate, the
//! tuner's scoring, report, sweep, replay) and for either plant side: the ideal arm of the
//! specification, or the hardware stand-in's plant with its sensors, drives, friction and
//! scheduled faults ([`Rig`]). Per tick `k`: the plant side is measured, the controller
//! computes `τ_k` from `e_k = q_k − θr(t_k)`, the plant side integrates `[t_k, t_{k+1}]`; ticks
//! `0..K−1` apply torques, the state at `K` is measured for the metrics only.
//!
//! - [`run`]: the loop ([`simulate`], [`score`]); it calls the same step functions as the
//!   real system: `Controller::step` (fofpidd's cycle) and `HardwarePlant::step` (plant-sim),
//!   so a lockstep run over IPC reproduces an offline one bit for bit.
//! - [`batch`]: many runs at once in SIMD lanes ([`run_batch`]), each lane bit for bit the
//!   scalar run, on the path this CPU runs best ([`BatchPath`]).
//! - [`kernels`]: the stages the loop calls — controller step and plant step — compiled once
//!   per instruction set and lane width, chosen once per batch.
//!
//! Only the offline tools link this crate; fofpidd and plant-sim call the step functions
//! directly.

pub mod batch;
pub mod kernels;
pub mod run;

pub use batch::{run_batch, run_batch_with, BatchPath, Job, MAX_BATCHES};
pub use run::{
    score, sensor_floor, sensor_floor_ticks, simulate, simulate_switched, ControlSide, PlantSide,
    Rig, RunOutcome, Sample, Score, Switch,
};
