//! The daemon's own process plumbing around the loop (the loop's real-time setup and clock
//! are `armd-rt`, shared with the virtual device):
//!
//! 1. [`signals::install`]: SIGTERM/SIGINT set a [`ShutdownFlag`] instead of killing the
//!    process, so the loop can stop the arm in order.
//! 2. [`Notifier::from_env`], and [`Notifier::ready`] once the loop and services run.
//!    [`Notifier`] is *not* real-time safe: ping the watchdog from a non-real-time thread
//!    that checks the loop's progress.
//! 3. [`SystemHost`]: what the core's cycle asks of the process (the clock, peers' liveness).
//!
//! [`ShutdownFlag::requested`] is one atomic load per cycle.

mod host;
pub mod notify;
pub mod signals;

pub use host::SystemHost;
pub use notify::Notifier;
pub use signals::ShutdownFlag;
