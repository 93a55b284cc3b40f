//! `cargo +nightly fuzz run payloads`: see e2e_tests::fuzzing::payloads.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| e2e_tests::fuzzing::payloads(data));
