//! Encode + decode time per frame, median of runs: `cargo bench -p armd-serial-proto`.
//! The same figures are rows of armd's suite (`cargo bench -p armd --bench suite`).
//!
//! Each run encodes and decodes a batch of sensor and torque frames (the two messages of a
//! control period); the figure is the median over runs, per frame.

#[path = "codec/frames.rs"]
mod frames;

const RUNS: usize = 31;

fn main() {
    let sensor = frames::ns_per_frame(frames::sensor, RUNS);
    let torque = frames::ns_per_frame(frames::torque, RUNS);
    let (ls, lt) = (
        frames::wire_len(&frames::sensor(0)),
        frames::wire_len(&frames::torque(0)),
    );
    println!(
        "serial codec, encode + decode, median of {RUNS} runs of {} frames:",
        frames::BATCH
    );
    println!("  sensor frame ({ls} B on the wire): {sensor:7.1} ns/frame");
    println!("  torque frame ({lt} B on the wire): {torque:7.1} ns/frame");
}
