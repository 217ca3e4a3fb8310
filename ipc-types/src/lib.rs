//! Payloads and service names shared by `armd` and its clients.
//!
//! This crate sits at the bottom of the workspace and depends on no other workspace crate,
//! so that a client can be built against it alone. Layouts are documented field by field in
//! this crate's README.

mod codes;

pub use codes::*;

/// Version of the IPC protocol; a client refuses to talk to a daemon with another one.
pub const PROTOCOL_VERSION: u32 = 1;

/// Default prefix of every armd service name.
pub const DEFAULT_SERVICE_PREFIX: &str = "arm/";

/// Number of joints of the arm: base yaw θ1 and the planar links θ2, θ3.
pub const JOINTS: usize = 3;
