//! The research library's tests, through its public interface: one test binary (one link of
//! the library and the engine below it, instead of one per module).

mod files;
mod mvpa;
mod paper;
mod report;
mod sweep;
mod tune;
