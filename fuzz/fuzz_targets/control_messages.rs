//! `cargo +nightly fuzz run control_messages`: see e2e_tests::fuzzing::control_messages.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| e2e_tests::fuzzing::control_messages(data));
