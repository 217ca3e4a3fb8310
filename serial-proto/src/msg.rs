//! The messages and their fixed little-endian layouts (byte 0 is the message type; the
//! CRC and COBS are added by [`crate::frame`]). Offsets are listed in
//! `docs/serial-protocol.md`.

/// The major version this crate speaks: a change that breaks what the other side already
/// parses (framing, the handshake header, a field's meaning) increments it.
pub const PROTOCOL_MAJOR: u8 = 1;
/// The minor version: a change that only extends a message at its end (1.1: the sensor
/// frame's `t_us`) increments it. Both sides still require the same major *and* minor.
pub const PROTOCOL_MINOR: u8 = 1;
/// The version field of Hello and Info: byte 1 of the payload is the major version, byte 2
/// the minor (a little-endian u16 `major | minor << 8`). The single number of version 1
/// was sent as `01 00`, which reads as 1.0 here.
pub const PROTOCOL_VERSION: u16 = version(PROTOCOL_MAJOR, PROTOCOL_MINOR);

/// The version field for `major.minor`.
pub const fn version(major: u8, minor: u8) -> u16 {
    u16::from_le_bytes([major, minor])
}

/// A version field, shown as `major.minor` (`Version(0x0101)` is "1.1").
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Version(pub u16);

impl Version {
    /// The major version: a change of layout.
    pub fn major(self) -> u8 {
        self.0.to_le_bytes()[0]
    }

    /// The minor version: fields added at the end.
    pub fn minor(self) -> u8 {
        self.0.to_le_bytes()[1]
    }
}

impl core::fmt::Display for Version {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "{}.{}", self.major(), self.minor())
    }
}

/// Message type codes: host → device have the high bit clear, device → host set.
pub mod kind {
    /// [`Hello`](super::Hello).
    pub const HELLO: u8 = 0x01;
    /// [`Torque`](super::Torque).
    pub const TORQUE: u8 = 0x02;
    /// [`Info`](super::Info).
    pub const INFO: u8 = 0x81;
    /// [`Sensor`](super::Sensor).
    pub const SENSOR: u8 = 0x82;
}

/// Payload lengths (type byte included, CRC excluded).
pub mod len {
    /// [`Hello`](super::Hello).
    pub const HELLO: usize = 7;
    /// [`Torque`](super::Torque).
    pub const TORQUE: usize = 10;
    /// [`Info`](super::Info).
    pub const INFO: usize = 29;
    /// [`Sensor`](super::Sensor); 20 in version 1.0, which had no `t_us`.
    pub const SENSOR: usize = 24;
    /// Type, version and nonce: the part of Hello and Info that every version keeps.
    pub const HANDSHAKE_HEADER: usize = 7;
    /// The longest payload.
    pub const MAX: usize = INFO;
}

/// Bits of [`Sensor::status`].
pub mod status {
    /// The amplifier reports a fault (over-current, over-temperature, …).
    pub const AMP_FAULT: u8 = 1 << 0;
    /// The hardware e-stop input is active.
    pub const ESTOP: u8 = 1 << 1;
    /// The device's command watchdog tripped: torque frames stopped for longer than
    /// `Info::watchdog_ms`. Latched until a torque frame without `ENABLE` (or a Hello).
    pub const WATCHDOG: u8 = 1 << 2;
    /// The amplifiers are enabled and apply the commanded torque.
    pub const ENABLED: u8 = 1 << 3;
    /// Any bit that means the device is not applying what the host commands.
    pub const FAULTS: u8 = AMP_FAULT | ESTOP | WATCHDOG;
}

/// Bits of [`Torque::flags`].
pub mod torque_flags {
    /// Enable the amplifiers; without it the device outputs zero torque.
    pub const ENABLE: u8 = 1 << 0;
}

/// Host → device: start (or restart) a session.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Hello {
    /// The host's protocol version ([`version`]).
    pub protocol_version: u16,
    /// Echoed in [`Info::nonce`], so a stale Info from an earlier session is not taken.
    pub nonce: u32,
}

/// Device → host: the answer to a Hello.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Info {
    /// The device's protocol version ([`version`]).
    pub protocol_version: u16,
    /// The nonce of the Hello this answers.
    pub nonce: u32,
    /// The board's identifier.
    pub device_id: u32,
    /// The firmware's version ([`Version`]'s layout).
    pub firmware_version: u16,
    /// Encoder counts per joint revolution (at the joint, gearing included).
    pub counts_per_rev: [u32; 3],
    /// Control rate the device expects torque frames at, Hz.
    pub rate_hz: u16,
    /// The device zeroes torque when no valid torque frame came for this long, ms.
    pub watchdog_ms: u16,
}

/// Host → device, once per control period.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Torque {
    /// Sequence number, wrapping; echoed in [`Sensor::ack`].
    pub seq: u16,
    /// Joint torques in DAC counts (the N·m per count is the host's configuration).
    pub tau: [i16; 3],
    /// [`torque_flags`] bits.
    pub flags: u8,
}

/// Device → host: the answer to each torque frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Sensor {
    /// The device's own sequence number, wrapping.
    pub seq: u16,
    /// `seq` of the torque frame this answers (the one just applied).
    pub ack: u16,
    /// Joint positions in encoder counts.
    pub counts: [i32; 3],
    /// [`status`] bits.
    pub status: u8,
    /// Frames the device rejected (framing, CRC, malformed), wrapping.
    pub rx_errors: u16,
    /// The device's free-running microsecond counter (wrapping) at the instant `counts`
    /// were sampled: the host takes the time between two measurements from it
    /// (`t_us.wrapping_sub(prev)`), so a frame that arrives late is not read as motion.
    pub t_us: u32,
}

/// One decoded message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Message {
    /// [`Hello`].
    Hello(Hello),
    /// [`Info`].
    Info(Info),
    /// [`Torque`].
    Torque(Torque),
    /// [`Sensor`].
    Sensor(Sensor),
    /// A Hello or Info of another protocol version (a layout this crate does not know):
    /// only the header every version keeps, so that the version can be reported.
    Foreign {
        /// [`kind::HELLO`] or [`kind::INFO`].
        kind: u8,
        /// The version it says it speaks.
        protocol_version: u16,
        /// Its nonce.
        nonce: u32,
    },
}

fn u16_at(b: &[u8], i: usize) -> u16 {
    u16::from_le_bytes([b[i], b[i + 1]])
}

fn u32_at(b: &[u8], i: usize) -> u32 {
    u32::from_le_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]])
}

impl Message {
    /// Writes the payload (type byte first, no CRC) into `out`, which must hold
    /// [`len::MAX`] bytes; returns its length.
    pub fn write(&self, out: &mut [u8; len::MAX]) -> usize {
        let mut w = Writer { out, at: 0 };
        match *self {
            Message::Hello(h) => {
                w.u8(kind::HELLO);
                w.u16(h.protocol_version);
                w.u32(h.nonce);
            }
            Message::Info(i) => {
                w.u8(kind::INFO);
                w.u16(i.protocol_version);
                w.u32(i.nonce);
                w.u32(i.device_id);
                w.u16(i.firmware_version);
                i.counts_per_rev.iter().for_each(|&c| w.u32(c));
                w.u16(i.rate_hz);
                w.u16(i.watchdog_ms);
            }
            Message::Torque(t) => {
                w.u8(kind::TORQUE);
                w.u16(t.seq);
                t.tau.iter().for_each(|&v| w.u16(v as u16));
                w.u8(t.flags);
            }
            Message::Sensor(s) => {
                w.u8(kind::SENSOR);
                w.u16(s.seq);
                w.u16(s.ack);
                s.counts.iter().for_each(|&c| w.u32(c as u32));
                w.u8(s.status);
                w.u16(s.rx_errors);
                w.u32(s.t_us);
            }
            Message::Foreign {
                kind,
                protocol_version,
                nonce,
            } => {
                w.u8(kind);
                w.u16(protocol_version);
                w.u32(nonce);
            }
        }
        w.at
    }

    /// Parses a payload whose CRC was already checked. `None`: unknown type, or a length
    /// that does not match the type.
    pub(crate) fn parse(b: &[u8]) -> Option<Message> {
        let (&k, _) = b.split_first()?;
        let m = match (k, b.len()) {
            (kind::HELLO, len::HELLO) => Message::Hello(Hello {
                protocol_version: u16_at(b, 1),
                nonce: u32_at(b, 3),
            }),
            (kind::INFO, len::INFO) => Message::Info(Info {
                protocol_version: u16_at(b, 1),
                nonce: u32_at(b, 3),
                device_id: u32_at(b, 7),
                firmware_version: u16_at(b, 11),
                counts_per_rev: [u32_at(b, 13), u32_at(b, 17), u32_at(b, 21)],
                rate_hz: u16_at(b, 25),
                watchdog_ms: u16_at(b, 27),
            }),
            (kind::TORQUE, len::TORQUE) => Message::Torque(Torque {
                seq: u16_at(b, 1),
                tau: [
                    u16_at(b, 3) as i16,
                    u16_at(b, 5) as i16,
                    u16_at(b, 7) as i16,
                ],
                flags: b[9],
            }),
            (kind::SENSOR, len::SENSOR) => Message::Sensor(Sensor {
                seq: u16_at(b, 1),
                ack: u16_at(b, 3),
                counts: [
                    u32_at(b, 5) as i32,
                    u32_at(b, 9) as i32,
                    u32_at(b, 13) as i32,
                ],
                status: b[17],
                rx_errors: u16_at(b, 18),
                t_us: u32_at(b, 20),
            }),
            // A handshake frame of a layout we do not know: report its version, which is
            // the one field every version keeps in place. Our own version with a wrong
            // length is simply malformed.
            (kind::HELLO | kind::INFO, n)
                if n >= len::HANDSHAKE_HEADER && u16_at(b, 1) != PROTOCOL_VERSION =>
            {
                Message::Foreign {
                    kind: k,
                    protocol_version: u16_at(b, 1),
                    nonce: u32_at(b, 3),
                }
            }
            _ => return None,
        };
        Some(m)
    }
}

/// Little-endian writer into a buffer sized for the largest message.
struct Writer<'a> {
    out: &'a mut [u8; len::MAX],
    at: usize,
}

impl Writer<'_> {
    fn put(&mut self, bytes: &[u8]) {
        self.out[self.at..self.at + bytes.len()].copy_from_slice(bytes);
        self.at += bytes.len();
    }
    fn u8(&mut self, v: u8) {
        self.put(&[v]);
    }
    fn u16(&mut self, v: u16) {
        self.put(&v.to_le_bytes());
    }
    fn u32(&mut self, v: u32) {
        self.put(&v.to_le_bytes());
    }
}
