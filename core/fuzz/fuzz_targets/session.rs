//! See `armd_fuzz::run_session` for the input format and the harness for the checks.
//! Run: `cd core/fuzz && cargo +nightly fuzz run session`.

#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| armd_fuzz::run_session(data));
