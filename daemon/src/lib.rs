//! `armd`: the control daemon of a CRS-style arm: the process around `armd-core` (real-time
//! setup, the iceoryx2 services the core's cycle runs over, the serial link, the
//! application).
//!
//! The math (model, control, trajectories, supervisor, simulated plant, identification)
//! is `armd-core`, and the loop's real-time setup and clock `armd-rt`; the daemon's code
//! names them so (no re-exports: one name for each thing).

#![deny(missing_docs)]

pub mod app;
pub mod plant;
pub mod rt;
pub mod services;
