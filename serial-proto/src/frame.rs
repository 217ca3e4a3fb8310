//! Frames on the wire: `COBS(payload ‖ CRC-32(payload) as u32 LE) ‖ 0x00`.
//!
//! The CRC is CRC-32/ISO-HDLC (the zlib/Ethernet CRC: reflected polynomial 0x04C11DB7,
//! init and final XOR 0xFFFFFFFF; `crc32(b"123456789") = 0xCBF43926`), computed over the
//! payload before stuffing. COBS is the `cobs` crate's, used without allocating: it stuffs
//! into the caller's buffer and unstuffs in place.

use crate::msg::{len, Message};

/// The frame check: available in every language's standard library (zlib, `binascii`).
const CRC: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);
const CRC_LEN: usize = 4;

/// Largest payload + CRC.
pub const MAX_RAW: usize = len::MAX + CRC_LEN;
/// Largest stuffed frame, delimiter excluded: longer input before a 0x00 is garbage.
pub const MAX_ENCODED: usize = cobs::max_encoding_length(MAX_RAW);
/// Largest frame on the wire, delimiter included: a buffer this long holds any frame.
pub const MAX_WIRE: usize = MAX_ENCODED + 1;
/// Longest frame, delimiter excluded, that a receiver takes: frames of every version,
/// present and future, fit (a payload of up to 59 bytes), so that a newer device's longer
/// Hello or Info still decodes and names its version. Longer input before a 0x00 is
/// garbage (a framing error).
pub const MAX_RECEIVE: usize = 64;
const _: () = assert!(MAX_ENCODED <= MAX_RECEIVE && MAX_RECEIVE <= 254);

/// Encodes `msg` as one wire frame (delimiter included) into `out`. Returns its length, or
/// `None` if `out` is shorter than the frame (never for `out.len() >= MAX_WIRE`).
pub fn encode(msg: &Message, out: &mut [u8]) -> Option<usize> {
    let mut raw = [0u8; MAX_RAW];
    let mut payload = [0u8; len::MAX];
    let n = msg.write(&mut payload);
    raw[..n].copy_from_slice(&payload[..n]);
    raw[n..n + CRC_LEN].copy_from_slice(&CRC.checksum(&payload[..n]).to_le_bytes());
    stuff(&raw[..n + CRC_LEN], out)
}

/// Encodes a raw `payload` (type byte first; any length up to [`MAX_RECEIVE`] − 5 bytes)
/// as one wire frame into `out`: a payload this crate has no message for, such as a newer
/// version's longer Info (the virtual device uses it). Returns the frame's length, or
/// `None` if the payload is too long or `out` too short.
pub fn encode_payload(payload: &[u8], out: &mut [u8]) -> Option<usize> {
    let mut raw = [0u8; MAX_RECEIVE];
    let n = payload.len();
    if n + CRC_LEN > MAX_RECEIVE - 1 {
        return None;
    }
    raw[..n].copy_from_slice(payload);
    raw[n..n + CRC_LEN].copy_from_slice(&CRC.checksum(payload).to_le_bytes());
    stuff(&raw[..n + CRC_LEN], out)
}

/// COBS-encodes `raw` into `out` and appends the delimiter. Returns the frame's length, or
/// `None` if `out` is too short. `try_encode` never panics, and when the last block's code
/// byte falls outside `out` it skips that byte instead of failing; the length it returns is
/// then past the end of `out`, so the delimiter's `get_mut` refuses it.
fn stuff(raw: &[u8], out: &mut [u8]) -> Option<usize> {
    let stuffed = cobs::try_encode(raw, out).ok()?;
    *out.get_mut(stuffed)? = 0;
    Some(stuffed + 1)
}

/// Why a frame was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameError {
    /// More than [`MAX_RECEIVE`] bytes without a delimiter (counted as a framing error).
    Oversized,
    /// Not valid COBS (framing error).
    Cobs,
    /// Shorter than a type byte and a CRC (framing error).
    Short,
    /// The CRC does not match.
    Crc,
    /// The CRC matches but the type is unknown or the length wrong for it.
    Malformed,
}

/// What a [`Decoder`] has seen since it was created. All counters wrap.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DecodeCounters {
    /// Frames accepted.
    pub frames: u32,
    /// Frames whose CRC-32 did not match.
    pub crc_errors: u32,
    /// Oversized, invalid COBS or too short.
    pub framing_errors: u32,
    /// Frames whose CRC matched but whose type is unknown or length wrong for it.
    pub malformed: u32,
}

impl DecodeCounters {
    /// Frames rejected for any reason.
    pub fn rejected(&self) -> u32 {
        self.crc_errors
            .wrapping_add(self.framing_errors)
            .wrapping_add(self.malformed)
    }
}

/// A streaming decoder: feed it bytes as they arrive, it yields each valid frame once its
/// delimiter arrives. After garbage it resynchronises at the next 0x00. Empty frames
/// (consecutive 0x00, which a sender may use to flush the receiver) are skipped silently.
#[derive(Debug, Clone)]
pub struct Decoder {
    buf: [u8; MAX_RECEIVE],
    len: usize,
    overflow: bool,
    counters: DecodeCounters,
}

impl Default for Decoder {
    fn default() -> Self {
        Self::new()
    }
}

impl Decoder {
    /// A decoder waiting for the first frame, its counters at zero.
    pub const fn new() -> Self {
        Self {
            buf: [0; MAX_RECEIVE],
            len: 0,
            overflow: false,
            counters: DecodeCounters {
                frames: 0,
                crc_errors: 0,
                framing_errors: 0,
                malformed: 0,
            },
        }
    }

    /// The counters so far.
    pub fn counters(&self) -> DecodeCounters {
        self.counters
    }

    /// Drops a partly received frame (e.g. after reopening the port); keeps the counters.
    pub fn reset(&mut self) {
        self.len = 0;
        self.overflow = false;
    }

    /// Feeds one byte. `None` until a delimiter ends a non-empty frame; then the frame or
    /// why it was rejected (also counted).
    pub fn push(&mut self, byte: u8) -> Option<Result<Message, FrameError>> {
        if byte != 0 {
            match self.buf.get_mut(self.len) {
                Some(slot) => {
                    *slot = byte;
                    self.len += 1;
                }
                None => self.overflow = true,
            }
            return None;
        }
        let (len, overflow) = (self.len, self.overflow);
        self.reset();
        if overflow {
            return Some(self.reject(FrameError::Oversized));
        }
        if len == 0 {
            return None;
        }
        match self.check(len) {
            Ok(m) => {
                self.counters.frames = self.counters.frames.wrapping_add(1);
                Some(Ok(m))
            }
            Err(e) => Some(self.reject(e)),
        }
    }

    /// Feeds a slice, calling `on_frame` for each valid frame (rejections are only counted).
    pub fn feed(&mut self, bytes: &[u8], mut on_frame: impl FnMut(Message)) {
        for &b in bytes {
            if let Some(Ok(m)) = self.push(b) {
                on_frame(m);
            }
        }
    }

    fn check(&mut self, len: usize) -> Result<Message, FrameError> {
        let frame = &mut self.buf[..len];
        // `frame` holds no 0x00 (push() keeps none) and is not empty, so the crate's only
        // refusal is a block that runs past the end: invalid COBS.
        let n = cobs::decode_in_place(frame).map_err(|_| FrameError::Cobs)?;
        if n < 1 + CRC_LEN {
            return Err(FrameError::Short);
        }
        let (payload, crc) = frame[..n].split_at(n - CRC_LEN);
        let sent = u32::from_le_bytes([crc[0], crc[1], crc[2], crc[3]]);
        if CRC.checksum(payload) != sent {
            return Err(FrameError::Crc);
        }
        Message::parse(payload).ok_or(FrameError::Malformed)
    }

    fn reject(&mut self, e: FrameError) -> Result<Message, FrameError> {
        let c = &mut self.counters;
        let counter = match e {
            FrameError::Oversized | FrameError::Cobs | FrameError::Short => &mut c.framing_errors,
            FrameError::Crc => &mut c.crc_errors,
            FrameError::Malformed => &mut c.malformed,
        };
        *counter = counter.wrapping_add(1);
        Err(e)
    }
}
