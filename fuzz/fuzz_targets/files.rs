//! `cargo +nightly fuzz run files`: see e2e_tests::fuzzing::files.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| e2e_tests::fuzzing::files(data));
