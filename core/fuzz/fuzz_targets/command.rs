//! See `armd_fuzz::run_command` for the input format and the harness for the checks.
//! Run: `cd core/fuzz && cargo +nightly fuzz run command`.

#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| armd_fuzz::run_command(data));
