//! The machine as the cycle sees it ([`armd_core::cycle::Host`]): `CLOCK_MONOTONIC`, the
//! thread's CPU clock, and the process table.

use armd_core::cycle::Host;
use armd_rt::{now_ns, thread_cpu_ns};
use nix::errno::Errno;
use nix::sys::signal::kill;
use nix::unistd::Pid;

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
        matches!(
            kill(Pid::from_raw(pid as libc::pid_t), None),
            Ok(()) | Err(Errno::EPERM)
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn peer_alive_sees_live_processes_and_not_reaped_ones() {
        let host = SystemHost;
        assert!(host.peer_alive(std::process::id()));
        // Init exists; as another user the probe gets EPERM, which still means alive.
        assert!(host.peer_alive(1));
        let mut child = std::process::Command::new("true")
            .spawn()
            .expect("spawn true");
        let pid = child.id();
        child.wait().expect("wait");
        assert!(!host.peer_alive(pid), "reaped pid {pid}");
    }
}
