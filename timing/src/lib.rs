//! Time and its measurement, shared by the daemon, the plant and the client:
//!
//! - [`clock`]: CLOCK_MONOTONIC, the time base of every timestamp on the wire; absolute-deadline
//!   sleeps; and the [`Clock`] seam through which cycle code reads time, so tests can drive
//!   it with a [`FakeClock`].
//! - [`histogram`]: preallocated HDR histograms of timing figures in ns, recorded without
//!   allocation, and their [`Summary`].
//! - [`poll`]: bounded spinning while waiting for a periodic message.
//! - [`deadline`]: the deadline on a peer's messages, shared by the daemon and the plant.
//! - [`export`]: `.hgrm` percentile files and HdrHistogram V2 encodings, to plot and merge.

pub mod clock;
pub mod deadline;
pub mod export;
pub mod histogram;
pub mod poll;

pub use clock::{monotonic_ns, sleep_until_ns, Clock, FakeClock, Monotonic};
pub use deadline::{Expired, PeerDeadline};
pub use histogram::{Summary, TimingHistogram};
