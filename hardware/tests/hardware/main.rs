//! The hardware models' tests, through the library's public interface: one test binary (the
//! library compiled once, not again as a test harness).

mod actuator;
mod fault;
mod noise;
mod plant;
mod sensor;
