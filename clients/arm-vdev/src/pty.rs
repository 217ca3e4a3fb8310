//! The pseudo-terminal: the device holds the master side, the host opens the slave path.

use std::ffi::CStr;
use std::io;
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd, RawFd};

pub struct Pty {
    pub master: OwnedFd,
    /// Kept open so that the slave path stays valid while armd closes and reopens it.
    _slave: OwnedFd,
    pub path: String,
}

fn check(r: libc::c_int) -> io::Result<libc::c_int> {
    if r < 0 {
        Err(io::Error::last_os_error())
    } else {
        Ok(r)
    }
}

impl Pty {
    pub fn open() -> io::Result<Pty> {
        let (mut m, mut s): (RawFd, RawFd) = (-1, -1);
        // SAFETY: out-pointers to two ints; name, termios and winsize may be null.
        check(unsafe {
            libc::openpty(
                &mut m,
                &mut s,
                std::ptr::null_mut(),
                std::ptr::null(),
                std::ptr::null(),
            )
        })?;
        // SAFETY: openpty returned two fresh descriptors that we now own.
        let (master, slave) = unsafe { (OwnedFd::from_raw_fd(m), OwnedFd::from_raw_fd(s)) };
        // Raw mode at once, before armd opens it: with the default line discipline the
        // slave would echo our frames back to us and mangle bytes (CR/LF, ^C, …).
        // SAFETY: a zeroed termios filled by tcgetattr on a valid descriptor.
        unsafe {
            let mut t: libc::termios = std::mem::zeroed();
            check(libc::tcgetattr(slave.as_raw_fd(), &mut t))?;
            libc::cfmakeraw(&mut t);
            check(libc::tcsetattr(slave.as_raw_fd(), libc::TCSANOW, &t))?;
            let flags = check(libc::fcntl(master.as_raw_fd(), libc::F_GETFL))?;
            check(libc::fcntl(
                master.as_raw_fd(),
                libc::F_SETFL,
                flags | libc::O_NONBLOCK,
            ))?;
        }
        let mut name = [0 as libc::c_char; 128];
        // SAFETY: the buffer is valid for its length.
        let r = unsafe { libc::ttyname_r(slave.as_raw_fd(), name.as_mut_ptr(), name.len()) };
        if r != 0 {
            return Err(io::Error::from_raw_os_error(r));
        }
        // SAFETY: ttyname_r wrote a NUL-terminated string into `name`.
        let path = unsafe { CStr::from_ptr(name.as_ptr()) }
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
        let mut pfd = libc::pollfd {
            fd: self.master.as_raw_fd(),
            events: libc::POLLIN,
            revents: 0,
        };
        let ts = libc::timespec {
            tv_sec: (timeout_ns / 1_000_000_000) as libc::time_t,
            tv_nsec: (timeout_ns % 1_000_000_000) as libc::c_long,
        };
        // SAFETY: one valid pollfd and a valid timespec; no signal mask.
        let n = unsafe { libc::ppoll(&mut pfd, 1, &ts, std::ptr::null()) };
        let readable = n > 0 && pfd.revents & libc::POLLIN != 0;
        if n > 0 && !readable {
            // No host has the slave open (POLLHUP, at once): nothing can arrive before the
            // timeout, and returning now would spin at the device's real-time priority,
            // taking a CPU from the host it waits for.
            std::thread::sleep(std::time::Duration::from_nanos(timeout_ns));
        }
        readable
    }

    /// Non-blocking read; 0 when nothing is waiting (or no host has the slave open).
    pub fn read(&self, buf: &mut [u8]) -> usize {
        // SAFETY: `buf` is valid for writes of its length.
        let n = unsafe { libc::read(self.master.as_raw_fd(), buf.as_mut_ptr().cast(), buf.len()) };
        n.max(0) as usize
    }

    /// Non-blocking write; returns how many bytes fit (fewer than all: the host is not
    /// reading).
    pub fn write(&self, buf: &[u8]) -> usize {
        // SAFETY: `buf` is valid for reads of its length.
        let n = unsafe { libc::write(self.master.as_raw_fd(), buf.as_ptr().cast(), buf.len()) };
        n.max(0) as usize
    }
}
