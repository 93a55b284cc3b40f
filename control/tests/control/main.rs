//! The control laws' tests, through the library's public interface: one test binary (the
//! library compiled once, not again as a test harness).

mod fuzzy;
mod gains;
mod linearisation;
mod metrics;
mod operators;
mod oustaloup;
mod structures;
mod switching;
