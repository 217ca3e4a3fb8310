//! Payloads and service names shared by `armd` and its clients.
//!
//! This crate sits at the bottom of the workspace and depends on no other workspace crate,
//! so that a client can be built against it alone. Layouts are documented field by field in
//! this crate's README.

#![deny(missing_docs)]

pub mod clock;
mod codes;
mod gains;
mod payloads;
mod torn;

pub use codes::*;
pub use gains::Gains;
pub use payloads::*;
pub use torn::remove_torn_shared_memory;

/// Service names, each under the configured prefix (default `arm/`).
pub mod service {
    /// Pub/sub of [`crate::State`], every cycle.
    pub const STATE: &str = "state";
    /// Pub/sub of [`crate::Setpoint`] from the client in control.
    pub const SETPOINT: &str = "setpoint";
    /// Pub/sub of [`crate::TrajectoryPoint`] from the client in control, buffered in the loop.
    pub const TRAJECTORY: &str = "trajectory";
    /// Request-response [`crate::Command`] → [`crate::Reply`].
    pub const COMMAND: &str = "command";
    /// Pub/sub of [`crate::Event`], plus an event service of the same name that is notified
    /// with the event kind as event id.
    pub const EVENTS: &str = "events";
    /// Pub/sub of [`crate::Diagnostics`].
    pub const DIAGNOSTICS: &str = "diagnostics";
    /// Pub/sub of [`crate::Limits`], published once at start with history 1.
    pub const LIMITS: &str = "limits";
    /// Event service created (never opened) by the daemon, so a second daemon on the same
    /// prefix is refused.
    pub const INSTANCE: &str = "daemon-instance";

    /// The full name of service `suffix` under `prefix`.
    pub fn name(prefix: &str, suffix: &str) -> String {
        format!("{prefix}{suffix}")
    }
}

/// Version of the IPC protocol; a client refuses to talk to a daemon with another one.
pub const PROTOCOL_VERSION: u32 = 5;

/// Default prefix of every armd service name.
pub const DEFAULT_SERVICE_PREFIX: &str = "arm/";

/// Number of joints of the arm: base yaw θ1 and the planar links θ2, θ3.
pub const JOINTS: usize = 3;
