//! `cargo +nightly fuzz run sweep_shards`: see e2e_tests::fuzzing::sweep_shards.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| e2e_tests::fuzzing::sweep_shards(data));
