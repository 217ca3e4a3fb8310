//! What armd's benchmarks share: the serial codec's timed frames (the `codec` bench and the
//! suite's codec section), the hand-written COBS the codec used before the `cobs` crate,
//! kept only to measure the crate against it, and how the suite writes `BENCHMARKS.md`
//! around the sections other benches made ([`document`]).
//!
//! The benchmarks are this workspace member's bench targets: `suite` (every figure of
//! BENCHMARKS.md), `remote` (armd over Zenoh), `codec`, `steps` (criterion, for
//! regressions) and `motion` (the jerk-limited generator). No other crate depends on this one.

#![deny(missing_docs)]

pub mod document;

/// The serial codec's frames and their timing.
pub mod codec {
    pub mod frames;
    pub mod handwritten;
}
