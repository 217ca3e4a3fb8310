//! Connecting: Hello → Info (version, encoders), then one disabled torque frame → the first
//! sensor frame (the initial pose). Blocking, with a deadline: it runs before the loop
//! starts and on the helper thread when reconnecting, never in the control cycle.

use super::port::{Port, PortError};
use armd_config::SerialConfig;
use armd_serial_proto::msg::kind;
use armd_serial_proto::{
    encode, Decoder, Hello, Info, Message, Sensor, Torque, Version, MAX_WIRE, PROTOCOL_VERSION,
};
use std::time::{Duration, Instant};

/// Why a connection could not be made.
#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    /// The port cannot be opened.
    #[error("{0}")]
    Open(#[source] PortError),
    /// The device sent no valid answer in time.
    #[error(
        "serial device on {port}: no {what} within {ms} ms (is the device on and at {baud} baud?)"
    )]
    NoAnswer {
        /// The port.
        port: String,
        /// The frame awaited.
        what: &'static str,
        /// How long armd waited, ms.
        ms: f64,
        /// The baud rate.
        baud: u32,
    },
    /// The device speaks another protocol version.
    #[error(
        "serial device on {port} speaks protocol version {}, armd speaks version {}: update \
         the firmware or armd so that they match{}",
        Version(*.device),
        Version(*.host),
        version_hint(*.device, *.host)
    )]
    Version {
        /// The port.
        port: String,
        /// The device's version.
        device: u16,
        /// armd's version.
        host: u16,
    },
    /// The device's encoders differ from the configuration.
    #[error("serial device on {port}: joint {joint} has {device} encoder counts per revolution, the configuration says {config} (serial.encoder_counts_per_rev)")]
    Encoder {
        /// The port.
        port: String,
        /// The joint, 1-based.
        joint: usize,
        /// The device's counts per revolution.
        device: u32,
        /// The configuration's.
        config: u32,
    },
    /// The device expects another loop rate.
    #[error(
        "serial device on {port} expects torque frames at {device} Hz (its Info rate_hz), \
         armd's loop runs at {host} Hz (loop.rate_hz): they must be equal"
    )]
    Rate {
        /// The port.
        port: String,
        /// The device's rate, Hz.
        device: u16,
        /// armd's, Hz.
        host: u32,
    },
    /// The device's watchdog is shorter than the host's timing allows.
    #[error(
        "serial device on {port} has a command watchdog of {device} ms (its Info \
         watchdog_ms), shorter than the minimum of {min} ms ({MIN_WATCHDOG_PERIODS} control \
         periods): it would trip on the host's ordinary timing"
    )]
    WatchdogShort {
        /// The port.
        port: String,
        /// The device's watchdog, ms.
        device: u16,
        /// The shortest allowed, ms.
        min: u32,
    },
    /// The device's watchdog is longer than the configuration allows.
    #[error(
        "serial device on {port} has a command watchdog of {device} ms (its Info \
         watchdog_ms), longer than the maximum of {max} ms (serial.device_watchdog_max_ms): \
         it would keep applying the last torque that long after armd stopped"
    )]
    WatchdogLong {
        /// The port.
        port: String,
        /// The device's watchdog, ms.
        device: u16,
        /// The longest allowed, ms.
        max: u32,
    },
    /// The device answered only with frames this protocol does not have.
    #[error(
        "serial device on {port} answered with {frames} malformed frame(s) but no valid {what} \
         within {ms} ms: frames with a good CRC whose type or length protocol {} does not \
         have (an Info payload is {} bytes, a sensor frame's {}); the firmware does not \
         implement this protocol version as docs/serial-protocol.md describes it",
        Version(PROTOCOL_VERSION),
        armd_serial_proto::msg::len::INFO,
        armd_serial_proto::msg::len::SENSOR
    )]
    Malformed {
        /// The port.
        port: String,
        /// The frame awaited.
        what: &'static str,
        /// Malformed frames received.
        frames: u32,
        /// How long armd waited, ms.
        ms: f64,
    },
    /// The port failed during the handshake.
    #[error("serial device on {port}: {reason}")]
    Io {
        /// The port.
        port: String,
        /// What failed.
        reason: String,
    },
}

impl LinkError {
    /// A refusal of the device itself, which retrying cannot fix: at start-up armd exits
    /// with code 2 (the systemd unit does not restart it).
    pub fn is_refusal(&self) -> bool {
        matches!(
            self,
            LinkError::Version { .. }
                | LinkError::Encoder { .. }
                | LinkError::Rate { .. }
                | LinkError::WatchdogShort { .. }
                | LinkError::WatchdogLong { .. }
                | LinkError::Malformed { .. }
        )
    }
}

/// The device's command watchdog must be at least this many control periods long.
pub const MIN_WATCHDOG_PERIODS: u32 = 5;

/// The shortest device watchdog accepted at `rate_hz`, ms (rounded up).
pub fn min_watchdog_ms(rate_hz: u32) -> u32 {
    (MIN_WATCHDOG_PERIODS * 1000).div_ceil(rate_hz.max(1))
}

/// A connected device: the port, what it said, and its first reading.
pub struct Link {
    pub port: Port,
    pub info: Info,
    pub first: Sensor,
}

/// Hello is repeated this often until the Info arrives (a device may still be booting).
const HELLO_EVERY: Duration = Duration::from_millis(100);

/// Opens `cfg.port` and runs the handshake within `cfg.handshake_timeout_ms`, for a loop at
/// `rate_hz`.
pub fn connect(cfg: &SerialConfig, rate_hz: u32) -> Result<Link, LinkError> {
    let port = Port::open(&cfg.port, cfg.baud).map_err(LinkError::Open)?;
    resume(port, cfg, rate_hz).map_err(|(e, _)| e)
}

/// Runs the handshake on a port that is already open (after a link timeout the port stays
/// open); on failure the port comes back with the reason.
pub fn resume(mut port: Port, cfg: &SerialConfig, rate_hz: u32) -> Result<Link, (LinkError, Port)> {
    let deadline = Instant::now() + Duration::from_secs_f64(cfg.handshake_timeout_ms / 1e3);
    let info = match hello(&mut port, cfg, rate_hz, deadline) {
        Ok(i) => i,
        Err(e) => return Err((e, port)),
    };
    match first_sensor(&mut port, cfg, deadline) {
        Ok(first) => Ok(Link { port, info, first }),
        Err(e) => Err((e, port)),
    }
}

fn send(port: &mut Port, cfg: &SerialConfig, msg: &Message) -> Result<(), LinkError> {
    // A leading 0x00 ends whatever partial frame the device holds.
    let mut buf = [0u8; MAX_WIRE + 1];
    let n = encode(msg, &mut buf[1..]).expect("MAX_WIRE holds any frame") + 1;
    match port.write(&buf[..n]) {
        Ok(k) if k == n => Ok(()),
        Ok(_) => Err(LinkError::Io {
            port: cfg.port.clone(),
            reason: "output buffer full during the handshake".into(),
        }),
        Err(e) => Err(LinkError::Io {
            port: cfg.port.clone(),
            reason: e.to_string(),
        }),
    }
}

/// Receives until `want` returns something or the deadline passes.
fn receive<T>(
    port: &mut Port,
    cfg: &SerialConfig,
    dec: &mut Decoder,
    until: Instant,
    mut want: impl FnMut(Message) -> Option<Result<T, LinkError>>,
) -> Option<Result<T, LinkError>> {
    let mut buf = [0u8; 256];
    while Instant::now() < until {
        let left = until.saturating_duration_since(Instant::now());
        port.wait_readable(left.as_millis().clamp(1, 50) as i32);
        let n = match port.read(&mut buf) {
            Ok(n) => n,
            Err(e) => {
                return Some(Err(LinkError::Io {
                    port: cfg.port.clone(),
                    reason: e.to_string(),
                }))
            }
        };
        for &b in &buf[..n] {
            if let Some(Ok(m)) = dec.push(b) {
                if let Some(r) = want(m) {
                    return Some(r);
                }
            }
        }
    }
    None
}

fn hello(
    port: &mut Port,
    cfg: &SerialConfig,
    rate_hz: u32,
    deadline: Instant,
) -> Result<Info, LinkError> {
    // The nonce tells this session's Info from a stale one still in a buffer.
    let nonce = (armd_rt::now_ns() as u32) ^ std::process::id().rotate_left(16);
    let mut dec = Decoder::new();
    while Instant::now() < deadline {
        let hello = Message::Hello(Hello {
            protocol_version: PROTOCOL_VERSION,
            nonce,
        });
        send(port, cfg, &hello)?;
        let until = deadline.min(Instant::now() + HELLO_EVERY);
        let got = receive(port, cfg, &mut dec, until, |m| match m {
            Message::Info(i) if i.nonce == nonce => Some(check_info(cfg, rate_hz, i)),
            Message::Foreign {
                kind: kind::INFO,
                protocol_version,
                nonce: n,
            } if n == nonce => Some(Err(version_error(cfg, protocol_version))),
            _ => None,
        });
        if let Some(r) = got {
            return r;
        }
    }
    Err(no_answer(cfg, &dec, "Info in answer to Hello"))
}

/// The handshake timed out waiting for `what`: malformed frames of the device's arrived
/// (it answered, wrongly), or nothing did.
fn no_answer(cfg: &SerialConfig, dec: &Decoder, what: &'static str) -> LinkError {
    let frames = dec.counters().malformed;
    if frames > 0 {
        return LinkError::Malformed {
            port: cfg.port.clone(),
            what,
            frames,
            ms: cfg.handshake_timeout_ms,
        };
    }
    LinkError::NoAnswer {
        port: cfg.port.clone(),
        what,
        ms: cfg.handshake_timeout_ms,
        baud: cfg.baud,
    }
}

/// Why an older minor version of the same major is refused too: there is no fallback.
fn version_hint(device: u16, host: u16) -> &'static str {
    let (d, h) = (Version(device), Version(host));
    if d.major() == h.major() && d.minor() < h.minor() {
        // 1.0 → 1.1 is the only such step so far.
        " (1.1 sensor frames carry the device's sample time, which armd needs to tell a \
         late frame from motion; 1.0 firmware has none)"
    } else {
        ""
    }
}

fn version_error(cfg: &SerialConfig, device: u16) -> LinkError {
    LinkError::Version {
        port: cfg.port.clone(),
        device,
        host: PROTOCOL_VERSION,
    }
}

/// The device's Info against what armd needs: the same protocol version, the configured
/// encoder resolution, the loop's rate, and a command watchdog of at least
/// [`MIN_WATCHDOG_PERIODS`] periods and at most `serial.device_watchdog_max_ms`.
pub fn check_info(cfg: &SerialConfig, rate_hz: u32, i: Info) -> Result<Info, LinkError> {
    if i.protocol_version != PROTOCOL_VERSION {
        return Err(version_error(cfg, i.protocol_version));
    }
    if u32::from(i.rate_hz) != rate_hz {
        return Err(LinkError::Rate {
            port: cfg.port.clone(),
            device: i.rate_hz,
            host: rate_hz,
        });
    }
    let min = min_watchdog_ms(rate_hz);
    if u32::from(i.watchdog_ms) < min {
        return Err(LinkError::WatchdogShort {
            port: cfg.port.clone(),
            device: i.watchdog_ms,
            min,
        });
    }
    if u32::from(i.watchdog_ms) > cfg.device_watchdog_max_ms {
        return Err(LinkError::WatchdogLong {
            port: cfg.port.clone(),
            device: i.watchdog_ms,
            max: cfg.device_watchdog_max_ms,
        });
    }
    for (joint, (&device, &config)) in i
        .counts_per_rev
        .iter()
        .zip(&cfg.encoder_counts_per_rev)
        .enumerate()
    {
        if device != config {
            return Err(LinkError::Encoder {
                port: cfg.port.clone(),
                joint: joint + 1,
                device,
                config,
            });
        }
    }
    Ok(i)
}

/// Torque frame 0 (zero, disabled) and its answer: the pose the loop starts from.
fn first_sensor(
    port: &mut Port,
    cfg: &SerialConfig,
    deadline: Instant,
) -> Result<Sensor, LinkError> {
    let zero = Message::Torque(Torque {
        seq: 0,
        tau: [0; 3],
        flags: 0,
    });
    let mut dec = Decoder::new();
    while Instant::now() < deadline {
        send(port, cfg, &zero)?;
        let until = deadline.min(Instant::now() + HELLO_EVERY);
        let got = receive(port, cfg, &mut dec, until, |m| match m {
            Message::Sensor(s) if s.ack == 0 => Some(Ok(s)),
            _ => None,
        });
        if let Some(r) = got {
            return r;
        }
    }
    Err(no_answer(cfg, &dec, "sensor frame after the handshake"))
}
