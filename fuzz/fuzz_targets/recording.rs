//! `cargo +nightly fuzz run recording`: see e2e_tests::fuzzing::recording.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| e2e_tests::fuzzing::recording(data));
