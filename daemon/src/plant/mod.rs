//! What the control loop drives: the core's [`Plant`] trait and simulated plant, and the
//! serial link to the real arm (I/O, so it lives here, not in the core).

pub mod serial;

pub use armd_core::plant::*;
pub use serial::SerialPlant;
