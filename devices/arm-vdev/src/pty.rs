//! The pseudo-terminal: the device holds the master side, the host opens the slave path.

use std::io;
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::time::Duration;

use nix::fcntl::{fcntl, FcntlArg, OFlag};
use nix::poll::{ppoll, PollFd, PollFlags};
use nix::sys::termios::{cfmakeraw, tcgetattr, tcsetattr, SetArg};
use nix::sys::time::TimeSpec;

pub struct Pty {
    pub master: OwnedFd,
    /// Kept open so that the slave path stays valid while armd closes and reopens it.
    _slave: OwnedFd,
    pub path: String,
}

impl Pty {
    pub fn open() -> io::Result<Pty> {
        let pty = nix::pty::openpty(None, None)?;
        // SAFETY: openpty returned two fresh descriptors that we now own.
        let (master, slave) = unsafe {
            (
                OwnedFd::from_raw_fd(pty.master),
                OwnedFd::from_raw_fd(pty.slave),
            )
        };
        // Raw mode at once, before armd opens it: with the default line discipline the
        // slave would echo our frames back to us and mangle bytes (CR/LF, ^C, …).
        let mut t = tcgetattr(slave.as_raw_fd())?;
        cfmakeraw(&mut t);
        tcsetattr(slave.as_raw_fd(), SetArg::TCSANOW, &t)?;
        // Truncating drops only access-mode bits nix has no name for; F_SETFL ignores them.
        let flags = OFlag::from_bits_truncate(fcntl(master.as_raw_fd(), FcntlArg::F_GETFL)?);
        fcntl(
            master.as_raw_fd(),
            FcntlArg::F_SETFL(flags | OFlag::O_NONBLOCK),
        )?;
        let path = nix::unistd::ttyname(slave.as_raw_fd())?
            .to_string_lossy()
            .into_owned();
        Ok(Pty {
            master,
            _slave: slave,
            path,
        })
    }

    /// Waits up to `timeout_ns` for input on the master; true if some is waiting.
    pub fn wait(&self, timeout_ns: u64) -> bool {
        let mut fds = [PollFd::new(self.master.as_raw_fd(), PollFlags::POLLIN)];
        let timeout = TimeSpec::from_duration(Duration::from_nanos(timeout_ns));
        // No signal mask; an error (EINTR) is a wait that found nothing.
        let n = ppoll(&mut fds, Some(timeout), None).unwrap_or(-1);
        let readable = n > 0
            && fds[0]
                .revents()
                .is_some_and(|r| r.contains(PollFlags::POLLIN));
        if n > 0 && !readable {
            // No host has the slave open (POLLHUP, at once): nothing can arrive before the
            // timeout, and returning now would spin at the device's real-time priority,
            // taking a CPU from the host it waits for.
            std::thread::sleep(Duration::from_nanos(timeout_ns));
        }
        readable
    }

    /// Non-blocking read; 0 when nothing is waiting (or no host has the slave open).
    pub fn read(&self, buf: &mut [u8]) -> usize {
        nix::unistd::read(self.master.as_raw_fd(), buf).unwrap_or(0)
    }

    /// Non-blocking write; returns how many bytes fit (fewer than all: the host is not
    /// reading).
    pub fn write(&self, buf: &[u8]) -> usize {
        nix::unistd::write(self.master.as_raw_fd(), buf).unwrap_or(0)
    }
}
