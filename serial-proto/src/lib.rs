//! The armd serial link protocol: what the host (armd) and the motor board exchange.
//!
//! The wire format is specified in `docs/serial-protocol.md`; this crate is its reference
//! implementation and the test vectors there are checked against it (`tests/vectors.rs`).
//!
//! - [`msg`]: the four messages and their fixed little-endian layouts.
//! - [`frame`]: one message → CRC-32 → COBS → 0x00 ([`encode`]), and the streaming
//!   [`Decoder`] that resynchronises after garbage and counts what it rejects. COBS
//!   (Consistent Overhead Byte Stuffing, so that 0x00 only ever ends a frame) is the `cobs`
//!   crate's, without its `alloc` and `std` features.
//!
//! `no_std` and allocation-free, so that firmware can use it too: every function writes
//! into a caller's buffer, and no input makes any of them panic (fuzzed and property-tested).

#![no_std]
#![deny(missing_docs)]

pub mod frame;
pub mod msg;

pub use frame::{
    encode, encode_payload, DecodeCounters, Decoder, FrameError, MAX_ENCODED, MAX_RECEIVE, MAX_WIRE,
};
pub use msg::{
    status, torque_flags, version, Hello, Info, Message, Sensor, Torque, Version, PROTOCOL_MAJOR,
    PROTOCOL_MINOR, PROTOCOL_VERSION,
};

/// Sequence distance `next − prev` modulo 2¹⁶: 1 for the next frame, 0 for a repeat, ≥ 0x8000
/// for one older than `prev` (both directions number their frames with a wrapping u16).
pub fn seq_distance(prev: u16, next: u16) -> u16 {
    next.wrapping_sub(prev)
}
