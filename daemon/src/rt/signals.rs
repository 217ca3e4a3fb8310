//! SIGTERM/SIGINT handling that a real-time loop can poll.
//!
//! The handlers (registered through `signal-hook`) do one thing, async-signal-safe: store
//! `true` into a shared [`AtomicBool`]. The loop checks [`ShutdownFlag::requested`] once per
//! cycle (one atomic load) and runs its orderly shutdown: hold, torque off, `STOPPING=1`,
//! close the services. Nothing is done inside the handler itself, because a handler may
//! interrupt the control thread at any instruction, where taking a lock or allocating could
//! deadlock or stall it.
//!
//! A signal that lands on the control thread while it sleeps in `clock_nanosleep` makes the
//! sleep return `EINTR`; [`sleep_until_ns`](super::clock::sleep_until_ns) sleeps again to the
//! same absolute deadline, so the cycle is not shortened.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// The termination signals [`install`] handles.
pub const SHUTDOWN_SIGNALS: [libc::c_int; 2] = [libc::SIGTERM, libc::SIGINT];

/// Set once SIGTERM or SIGINT has arrived (or [`request`](ShutdownFlag::request) was called).
/// Cheap to clone: every clone shares one flag.
#[derive(Debug, Clone, Default)]
pub struct ShutdownFlag(Arc<AtomicBool>);

impl ShutdownFlag {
    /// A flag connected to no signal; [`install`] returns one that is.
    pub fn new() -> Self {
        Self::default()
    }

    /// Whether shutdown has been requested. Real-time safe: one atomic load, no system call.
    ///
    /// `Acquire` pairs with the handler's `SeqCst` store, so whatever the requester wrote
    /// before requesting is visible once this returns `true`.
    #[inline]
    pub fn requested(&self) -> bool {
        self.0.load(Ordering::Acquire)
    }

    /// Requests shutdown from code (an IPC command, a fatal fault, a test), exactly as a
    /// signal would. Real-time safe.
    pub fn request(&self) {
        self.0.store(true, Ordering::Release);
    }
}

/// Installs SIGTERM and SIGINT handlers that set the returned flag, replacing the default
/// action (terminate). Call once at startup, before spawning the control thread; calling it
/// again registers additional handlers that set another flag (both work). The handlers stay
/// for the life of the process.
///
/// Not real-time safe (setup only). Errors come from `sigaction`.
pub fn install() -> Result<ShutdownFlag, std::io::Error> {
    let flag = ShutdownFlag::new();
    for signal in SHUTDOWN_SIGNALS {
        signal_hook::flag::register(signal, Arc::clone(&flag.0))?;
    }
    Ok(flag)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sigterm_sets_the_flag() {
        let flag = install().unwrap();
        let clone = flag.clone();
        assert!(!flag.requested());
        // SAFETY: raise has no memory-safety preconditions. In a threaded process it signals
        // the calling thread, so the handler has run by the time it returns.
        assert_eq!(unsafe { libc::raise(libc::SIGTERM) }, 0);
        assert!(flag.requested());
        assert!(clone.requested());
    }

    #[test]
    fn request_without_signal() {
        let flag = ShutdownFlag::new();
        assert!(!flag.requested());
        flag.clone().request();
        assert!(flag.requested());
    }
}
