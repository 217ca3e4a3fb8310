//! Encode + decode time per frame, median of runs: `cargo bench -p armd-serial-proto`.
//!
//! Each run encodes and decodes a batch of sensor and torque frames (the two messages of a
//! control period); the figure is the median over runs, per frame.

use armd_serial_proto::{encode, Decoder, Message, Sensor, Torque, MAX_WIRE};
use std::hint::black_box;
use std::time::Instant;

const BATCH: u32 = 20_000;
const RUNS: usize = 31;

fn run(make: impl Fn(u16) -> Message) -> f64 {
    let mut dec = Decoder::new();
    let mut buf = [0u8; MAX_WIRE];
    let mut times: Vec<f64> = (0..RUNS)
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
    times[RUNS / 2]
}

fn main() {
    let sensor = run(|seq| {
        Message::Sensor(Sensor {
            seq,
            ack: seq,
            counts: [i32::from(seq), 524_288 - i32::from(seq), -262_144],
            status: 0x08,
            rx_errors: 0,
        })
    });
    let torque = run(|seq| {
        Message::Torque(Torque {
            seq,
            tau: [seq as i16, -1234, 5678],
            flags: 1,
        })
    });
    println!("serial codec, encode + decode, median of {RUNS} runs of {BATCH} frames:");
    println!("  sensor frame (26 B on the wire): {sensor:7.1} ns/frame");
    println!("  torque frame (16 B on the wire): {torque:7.1} ns/frame");
}
