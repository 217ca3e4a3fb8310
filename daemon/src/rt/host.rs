//! The machine as the cycle sees it ([`armd_core::cycle::Host`]): `CLOCK_MONOTONIC`, the
//! thread's CPU clock, and the process table.

use super::clock::{now_ns, thread_cpu_ns};
use armd_core::cycle::Host;

/// The real clocks and processes.
#[derive(Debug, Clone, Copy, Default)]
pub struct SystemHost;

impl Host for SystemHost {
    fn now_ns(&self) -> u64 {
        now_ns()
    }

    fn thread_cpu_ns(&self) -> u64 {
        thread_cpu_ns()
    }

    /// Whether process `pid` exists: signal 0 probes without delivering anything; EPERM
    /// means it exists under another user.
    fn peer_alive(&self, pid: u32) -> bool {
        // SAFETY: kill with signal 0 performs only the existence and permission check.
        let r = unsafe { libc::kill(pid as libc::pid_t, 0) };
        r == 0 || std::io::Error::last_os_error().raw_os_error() == Some(libc::EPERM)
    }
}
