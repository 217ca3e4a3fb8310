//! `armd`: the control daemon of a CRS-style arm: the process around `armd-core` (real-time
//! setup, the iceoryx2 services the core's cycle runs over, the serial link, the
//! application).
//!
//! The math (model, control, trajectories, supervisor, simulated plant, identification)
//! is `armd-core`, re-exported here under its own module names so that the daemon's code
//! reads `crate::model::…` either way.

pub use armd_core::{control, cycle, ident, metrics, model, sim, supervisor, timing, traj};
pub use armd_core::{Cartesian, Joints};

pub mod app;
pub mod plant;
pub mod rt;
pub mod services;
