//! The serial device as a non-blocking file descriptor.
//!
//! `serialport` opens and configures it (raw 8N1 at the baud rate, exclusive). Reads and
//! writes then go straight to `read(2)`/`write(2)` on the non-blocking descriptor:
//! `serialport`'s own `Read` polls and builds an `io::Error` (a heap allocation) for every
//! empty read, which the control cycle must not do.

use serialport::SerialPort;
use std::os::fd::AsRawFd;

/// An errno from the device: it is gone or broken (EIO when unplugged, hung up).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PortGone(pub i32);

impl std::fmt::Display for PortGone {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.0 == 0 {
            f.write_str("end of file (hung up)")
        } else {
            write!(f, "{}", std::io::Error::from_raw_os_error(self.0))
        }
    }
}

pub struct Port {
    tty: serialport::TTYPort,
}

fn errno() -> i32 {
    std::io::Error::last_os_error().raw_os_error().unwrap_or(0)
}

impl Port {
    /// Opens `path` at `baud`, exclusively, and makes reads and writes non-blocking.
    pub fn open(path: &str, baud: u32) -> Result<Port, String> {
        let tty = serialport::new(path, baud)
            .open_native()
            .map_err(|e| format!("cannot open {path}: {e}"))?;
        let fd = tty.as_raw_fd();
        // SAFETY: fcntl on a descriptor we own; no memory is passed.
        let ok = unsafe {
            let flags = libc::fcntl(fd, libc::F_GETFL);
            flags >= 0 && libc::fcntl(fd, libc::F_SETFL, flags | libc::O_NONBLOCK) == 0
        };
        if !ok {
            return Err(format!(
                "cannot make {path} non-blocking: {}",
                std::io::Error::last_os_error()
            ));
        }
        let port = Port { tty };
        // Stale bytes from before we opened it belong to nobody.
        let _ = port.tty.clear(serialport::ClearBuffer::Input);
        Ok(port)
    }

    /// Real-time: reads what is waiting, up to `buf.len()`; `Ok(0)` when nothing is.
    pub fn read(&mut self, buf: &mut [u8]) -> Result<usize, PortGone> {
        // SAFETY: `buf` is valid for writes of `buf.len()` bytes.
        let n = unsafe { libc::read(self.tty.as_raw_fd(), buf.as_mut_ptr().cast(), buf.len()) };
        match n {
            // A raw-mode tty returns 0 only at hang-up (no data gives EAGAIN).
            0 => Err(PortGone(0)),
            n if n > 0 => Ok(n as usize),
            _ => match errno() {
                libc::EAGAIN | libc::EINTR => Ok(0),
                e => Err(PortGone(e)),
            },
        }
    }

    /// Real-time: writes what fits into the output buffer now; `Ok(0)` when it is full.
    pub fn write(&mut self, buf: &[u8]) -> Result<usize, PortGone> {
        // SAFETY: `buf` is valid for reads of `buf.len()` bytes.
        let n = unsafe { libc::write(self.tty.as_raw_fd(), buf.as_ptr().cast(), buf.len()) };
        if n >= 0 {
            return Ok(n as usize);
        }
        match errno() {
            libc::EAGAIN | libc::EINTR => Ok(0),
            e => Err(PortGone(e)),
        }
    }

    /// Waits up to `timeout_ms` for input (setup and reconnection only, never in the cycle).
    pub fn wait_readable(&self, timeout_ms: i32) {
        let mut pfd = libc::pollfd {
            fd: self.tty.as_raw_fd(),
            events: libc::POLLIN,
            revents: 0,
        };
        // SAFETY: one valid pollfd.
        unsafe { libc::poll(&mut pfd, 1, timeout_ms) };
    }

    /// Drops queued output, so that closing never waits for a device that stopped reading.
    pub fn discard_output(&mut self) {
        let _ = self.tty.clear(serialport::ClearBuffer::Output);
    }
}
