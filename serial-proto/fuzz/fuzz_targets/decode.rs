//! Any byte stream: the decoder never panics, every frame it yields re-encodes to bytes
//! that decode to the same frame, and its counters add up.
//! Run: `cd serial-proto && cargo +nightly fuzz run decode`.

#![no_main]

use armd_serial_proto::{encode, Decoder, MAX_WIRE};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let mut dec = Decoder::new();
    let mut ok = 0u32;
    for &b in data {
        if let Some(Ok(m)) = dec.push(b) {
            ok += 1;
            let mut buf = [0u8; MAX_WIRE];
            let n = encode(&m, &mut buf).expect("MAX_WIRE holds any frame");
            let mut again = Decoder::new();
            let back: Vec<_> = buf[..n].iter().filter_map(|&b| again.push(b)).collect();
            assert_eq!(back, vec![Ok(m)]);
        }
    }
    assert_eq!(ok, dec.counters().frames);
});
