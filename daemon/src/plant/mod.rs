//! The serial link to the real arm, a `armd_core::plant::Plant` like the core's simulated
//! plant (I/O, so it lives here, not in the core).

pub mod serial;

pub use serial::SerialPlant;
