//! The end-to-end tests, one module per subject, in one test binary: the real binaries run as
//! separate processes over iceoryx2 (no mock transport). One binary instead of one per file
//! links the helpers once, and lets the tests that need the machine to themselves
//! (`e2e_tests::exclusive`: real-time systems, heavy loads) take turns while the rest — the
//! chaos soak's two minutes among them — run beside them on the harness's other thread.
//! `fuzz_inputs` stays a binary of its own: it replaces the global allocator.

mod access;
mod architecture;
mod bench;
mod chaos;
mod cli_offline;
mod faults;
mod foxglove;
mod hil;
mod ipc;
mod notify;
mod observe;
mod recording;
mod report;
mod safety;
mod sweep;
mod switching;
mod systemd;
mod tune;
mod units;
