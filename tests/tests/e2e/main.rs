//! The end-to-end tests, one module per subject, in one test binary: the real binaries run as
//! separate processes over iceoryx2 (no mock transport). One binary instead of one per file
//! links the helpers once, and lets the tests that need the machine to themselves
//! (`e2e_tests::exclusive`: real-time systems, heavy loads) take turns while the rest — the
//! chaos soak's 40 s among them — run beside them on the harness's other thread; the light
//! real-time ones (`e2e_tests::start_sharing`: runs at real-time pace whose assertions are not
//! about time) share the lock, two at once.
//! `fuzz_inputs` stays a binary of its own: it replaces the global allocator.
//!
//! libtest starts the tests in the order of their names, so the modules' names are a
//! schedule. `chaos` starts early and takes a harness thread for its 40 s while the locked
//! tests run one after another on the other. `service` (the services under a real systemd)
//! first builds its Debian root — once per build directory, about 20 s of dpkg — at idle
//! priority and without the lock; sorted among the last modules, it starts when the chaos soak
//! is over, so the root builds on one thread while the locked tests go on (`switching`'s,
//! `tune`'s) on the other. Sorted before `chaos`, the root build took the free thread while
//! the soak held the other, and no locked test ran for those 20 s.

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
mod service;
mod sweep;
mod switching;
mod tune;
mod units;
