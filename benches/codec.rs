//! Encode + decode time per frame, median of runs: `cargo bench -p armd-benches --bench codec`.
//! The same figures are rows of armd's suite (`cargo bench -p armd-benches --bench suite`).
//!
//! Each run encodes and decodes a batch of sensor and torque frames (the two messages of a
//! control period); the figure is the median over runs, per frame. Then COBS alone on the
//! sensor frame's bytes: the `cobs` crate that the codec uses against the hand-written COBS
//! it used before (`codec/handwritten.rs`), in alternated runs of the same run of the bench.

use armd_benches::codec::{frames, handwritten};

use armd_serial_proto::{encode, MAX_WIRE};
use std::hint::black_box;
use std::time::Instant;

const RUNS: usize = 31;
/// Runs of COBS alone, each hand-written and crate: a run is short (about 1 ms).
const COBS_RUNS: usize = 101;
/// Distinct sensor frames that COBS alone cycles through (a few kB: they stay in cache, as
/// the one frame being coded does in the codec).
const RAWS: usize = 256;

/// A sensor frame's bytes before stuffing (payload and CRC), as the codec hands them to COBS.
fn sensor_raw(seq: u16) -> Vec<u8> {
    let mut wire = [0u8; MAX_WIRE];
    let n = encode(&frames::sensor(seq), &mut wire).expect("frame fits MAX_WIRE");
    let k = cobs::decode_in_place(&mut wire[..n - 1]).expect("the codec's own frame");
    wire[..k].to_vec()
}

/// ns per sensor frame to stuff its raw bytes into a buffer and unstuff them in place, as
/// the codec does, with `code`: one run of [`frames::BATCH`] frames.
fn cobs_run(raws: &[Vec<u8>], code: fn(&[u8], &mut [u8; MAX_WIRE]) -> usize) -> f64 {
    let mut buf = [0u8; MAX_WIRE];
    let start = Instant::now();
    for i in 0..frames::BATCH as usize {
        black_box(code(black_box(&raws[i % raws.len()]), &mut buf));
    }
    start.elapsed().as_nanos() as f64 / f64::from(frames::BATCH)
}

fn handwritten(raw: &[u8], buf: &mut [u8; MAX_WIRE]) -> usize {
    let n = handwritten::encode(raw, buf).unwrap();
    handwritten::decode_in_place(&mut black_box(&mut *buf)[..n]).unwrap()
}

fn crate_cobs(raw: &[u8], buf: &mut [u8; MAX_WIRE]) -> usize {
    let n = cobs::try_encode(raw, buf).unwrap();
    cobs::decode_in_place(&mut black_box(&mut *buf)[..n]).unwrap()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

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

    let raws: Vec<Vec<u8>> = (0..RAWS as u16).map(|s| sensor_raw(s * 97)).collect();
    for r in &raws {
        let mut a = [0u8; MAX_WIRE];
        let mut b = [0u8; MAX_WIRE];
        let na = handwritten::encode(r, &mut a).unwrap();
        let nb = cobs::try_encode(r, &mut b).unwrap();
        assert_eq!(a[..na], b[..nb], "both stuff a frame to the same bytes");
    }
    let (mut hand, mut krate) = (Vec::new(), Vec::new());
    for run in 0..COBS_RUNS {
        // Alternated, and each first in every other run, so that drift hits both alike.
        if run % 2 == 0 {
            hand.push(cobs_run(&raws, handwritten));
            krate.push(cobs_run(&raws, crate_cobs));
        } else {
            krate.push(cobs_run(&raws, crate_cobs));
            hand.push(cobs_run(&raws, handwritten));
        }
    }
    let (hand, krate) = (median(hand), median(krate));
    println!(
        "COBS alone, sensor frame ({} B stuffed + unstuffed), median of {COBS_RUNS} alternated runs:",
        raws[0].len()
    );
    println!("  hand-written (before):     {hand:7.1} ns/frame");
    println!(
        "  cobs crate (the codec's):  {krate:7.1} ns/frame ({:.2}× hand-written)",
        krate / hand
    );
}
