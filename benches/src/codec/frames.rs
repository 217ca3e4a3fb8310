//! Encode + decode time per frame, the median over runs of a batch: shared by this crate's
//! `codec` bench and armd's benchmark suite (which includes this file by path).

use armd_serial_proto::{encode, Decoder, Message, Sensor, Torque, MAX_WIRE};
use std::hint::black_box;
use std::time::Instant;

/// Frames per run.
pub const BATCH: u32 = 20_000;

/// A sensor frame as the device sends it each period.
pub fn sensor(seq: u16) -> Message {
    Message::Sensor(Sensor {
        seq,
        ack: seq,
        counts: [i32::from(seq), 524_288 - i32::from(seq), -262_144],
        status: 0x08,
        rx_errors: 0,
        t_us: u32::from(seq) * 1000,
    })
}

/// A torque frame as the daemon sends it each period.
pub fn torque(seq: u16) -> Message {
    Message::Torque(Torque {
        seq,
        tau: [seq as i16, -1234, 5678],
        flags: 1,
    })
}

/// Bytes of `msg` on the wire (COBS-framed, with its delimiter).
pub fn wire_len(msg: &Message) -> usize {
    let mut buf = [0u8; MAX_WIRE];
    encode(msg, &mut buf).expect("frame fits MAX_WIRE")
}

/// ns per frame to encode `make(seq)` and decode it byte by byte: median of `runs` runs
/// of [`BATCH`] frames.
pub fn ns_per_frame(make: impl Fn(u16) -> Message, runs: usize) -> f64 {
    let mut dec = Decoder::new();
    let mut buf = [0u8; MAX_WIRE];
    let mut times: Vec<f64> = (0..runs.max(1))
        .map(|_| {
            let start = Instant::now();
            for i in 0..BATCH {
                let n = encode(&make(i as u16), &mut buf).unwrap();
                for &b in black_box(&buf[..n]) {
                    if let Some(r) = dec.push(b) {
                        black_box(r.unwrap());
                    }
                }
            }
            start.elapsed().as_nanos() as f64 / f64::from(BATCH)
        })
        .collect();
    times.sort_by(f64::total_cmp);
    times[times.len() / 2]
}
