//! `fofpidctl`: the client. Offline simulation, inspection commands, and (over iceoryx2) scenario
//! runs against the daemon and the plant.

pub mod bench;
pub mod cli;
pub mod demo;
pub mod figures;
pub mod inspect;
pub mod ipc;
pub mod mvpa;
pub mod paper;
pub mod report;
pub mod results;
pub mod tune;
