//! The serial device as a non-blocking file descriptor.
//!
//! `serialport` opens and configures it (raw 8N1 at the baud rate, exclusive). Reads and
//! writes then go straight to `read(2)`/`write(2)` on the non-blocking descriptor:
//! `serialport`'s own `Read` polls and builds an `io::Error` (a heap allocation) for every
//! empty read, which the control cycle must not do.

use serialport::SerialPort;
use std::os::fd::AsRawFd;
use std::sync::atomic::{AtomicBool, Ordering};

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

/// Why the device could not be opened and made non-blocking.
#[derive(Debug, thiserror::Error)]
pub enum PortError {
    #[error("cannot open {path}: {source}")]
    Open {
        path: String,
        #[source]
        source: serialport::Error,
    },
    #[error("cannot make {path} non-blocking: {source}")]
    NonBlocking {
        path: String,
        #[source]
        source: std::io::Error,
    },
}

pub struct Port {
    tty: serialport::TTYPort,
}

fn errno() -> i32 {
    std::io::Error::last_os_error().raw_os_error().unwrap_or(0)
}

impl Port {
    /// Opens `path` at `baud`, exclusively, and makes reads and writes non-blocking.
    pub fn open(path: &str, baud: u32) -> Result<Port, PortError> {
        let tty = serialport::new(path, baud)
            .open_native()
            .map_err(|source| PortError::Open {
                path: path.to_string(),
                source,
            })?;
        let fd = tty.as_raw_fd();
        // SAFETY: fcntl on a descriptor we own; no memory is passed.
        let ok = unsafe {
            let flags = libc::fcntl(fd, libc::F_GETFL);
            flags >= 0 && libc::fcntl(fd, libc::F_SETFL, flags | libc::O_NONBLOCK) == 0
        };
        if !ok {
            return Err(PortError::NonBlocking {
                path: path.to_string(),
                source: std::io::Error::last_os_error(),
            });
        }
        if let Err(e) = set_low_latency(fd) {
            // Once per process: a reconnection reopens the same port.
            if !LOW_LATENCY_WARNED.swap(true, Ordering::Relaxed) {
                tracing::warn!("{}", low_latency_warning(path, &e));
            }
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

static LOW_LATENCY_WARNED: AtomicBool = AtomicBool::new(false);

/// `struct serial_struct` of `<linux/serial.h>`, for TIOCGSERIAL/TIOCSSERIAL.
#[repr(C)]
struct SerialStruct {
    kind: libc::c_int,
    line: libc::c_int,
    port: libc::c_uint,
    irq: libc::c_int,
    flags: libc::c_int,
    xmit_fifo_size: libc::c_int,
    custom_divisor: libc::c_int,
    baud_base: libc::c_int,
    close_delay: libc::c_ushort,
    io_type: libc::c_char,
    reserved_char: [libc::c_char; 1],
    hub6: libc::c_int,
    closing_wait: libc::c_ushort,
    closing_wait2: libc::c_ushort,
    iomem_base: *mut libc::c_uchar,
    iomem_reg_shift: libc::c_ushort,
    port_high: libc::c_uint,
    iomap_base: libc::c_ulong,
}

/// `ASYNC_LOW_LATENCY` (`<linux/tty_flags.h>`, bit 13): the driver hands received bytes on
/// at once; for an FTDI adapter the kernel sets its latency timer to 1 ms (default 16 ms).
pub const ASYNC_LOW_LATENCY: libc::c_int = 1 << 13;

/// Sets ASYNC_LOW_LATENCY on the serial port `fd` (TIOCGSERIAL, then TIOCSSERIAL if it is
/// not set yet). A pseudo-terminal refuses it (ENOTTY); so may a driver without the flag.
pub fn set_low_latency(fd: libc::c_int) -> Result<(), std::io::Error> {
    // SAFETY: serial_struct is plain data (an all-zero pointer field is null).
    let mut ss: SerialStruct = unsafe { std::mem::zeroed() };
    // SAFETY: TIOCGSERIAL fills a `struct serial_struct`, which `ss` is.
    if unsafe { libc::ioctl(fd, libc::TIOCGSERIAL, &mut ss as *mut SerialStruct) } != 0 {
        return Err(std::io::Error::last_os_error());
    }
    if ss.flags & ASYNC_LOW_LATENCY != 0 {
        return Ok(());
    }
    ss.flags |= ASYNC_LOW_LATENCY;
    // SAFETY: TIOCSSERIAL reads a `struct serial_struct`, which `ss` is.
    if unsafe { libc::ioctl(fd, libc::TIOCSSERIAL, &ss as *const SerialStruct) } != 0 {
        return Err(std::io::Error::last_os_error());
    }
    Ok(())
}

/// The warning when the port refuses low latency, with the fix.
pub fn low_latency_warning(path: &str, e: &std::io::Error) -> String {
    format!(
        "serial port {path}: cannot set it to low latency ({e}); expected on a \
         pseudo-terminal (arm-vdev), but a USB-serial adapter then passes the device's answers \
         on in bursts of its latency timer (FTDI: 16 ms) and the link watchdog trips. Fix: \
         `setserial {path} low_latency`, or install systemd/99-armd-serial.rules (FTDI latency \
         timer 1 ms, /dev/armd-arm) in /etc/udev/rules.d/"
    )
}

#[cfg(test)]
mod open_tests {
    use super::{Port, PortError};

    #[test]
    fn a_missing_device_is_named_and_keeps_serialports_error() {
        let e = Port::open("/dev/armd-no-such-tty", 115_200).err().unwrap();
        assert!(matches!(e, PortError::Open { .. }), "{e:?}");
        assert!(
            e.to_string()
                .starts_with("cannot open /dev/armd-no-such-tty: "),
            "{e}"
        );
        let source =
            std::error::Error::source(&e).and_then(|s| s.downcast_ref::<serialport::Error>());
        assert!(source.is_some(), "{e:?}");
    }
}
