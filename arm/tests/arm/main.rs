//! The arm model's tests, through the library's public interface: one test binary (the
//! library compiled once, not again as a test harness).

mod dynamics;
mod integrator;
mod kinematics;
mod lanes;
mod math;
mod periods;
mod reference;
mod scenario;
