//! armd over Zenoh. `arm-zenoh` serves one daemon under `armd/<robot>/…`; the clients
//! (`armctl --remote`, `arm-traj --remote`) reach it through [`Remote`], which implements
//! the same [`armd_client::Link`] as the shared-memory `Connection`, so a command prints the
//! same whichever way it went. docs/remote.md is the contract; this crate is its one
//! implementation in Rust.
//!
//! Payloads are the shared-memory structs' own bytes (ipc-types/README.md documents every
//! byte), so the bridge copies and never converts, and a client in another language decodes
//! with the same table.

#![deny(missing_docs)]

mod client;
pub mod keys;
pub mod session;
pub mod wire;

pub use client::{connect_link, Remote};
pub use keys::Keys;
pub use session::{RemoteArgs, SessionError};
