//! The wire between host and device, with injected faults: while faults are active, each
//! frame (in either direction) is lost with probability `drop` or has one byte XORed with
//! a random non-zero value with probability `corrupt` (the byte may be the delimiter, which
//! merges two frames), and bursts of random bytes go out between frames.
//!
//! Incoming bytes are cut into frames at each 0x00 before injection, so the device knows
//! which frames it corrupted; `corrupt_accepted` counts decoded frames that contained a
//! flipped byte (the CRC should make it 0, always).
//!
//! Outgoing bytes, as written, also go through [`Wire`], a model of the host's decoder: it
//! counts what a host that reads every byte must count (valid frames, CRC and framing
//! errors, sensor sequence gaps), so tests can hold the daemon's counters to it exactly.

use crate::pty::Pty;
use armd_serial_proto::msg::len;
use armd_serial_proto::{encode, encode_payload, seq_distance, Decoder, Message, MAX_RECEIVE};

#[derive(Debug, Default, Clone, Copy)]
pub struct Counts {
    pub rx_rejected: u64,
    pub rx_crc_errors: u64,
    pub rx_corrupted: u64,
    pub rx_dropped: u64,
    pub corrupt_accepted: u64,
    pub sent: u64,
    pub tx_corrupted: u64,
    pub tx_dropped: u64,
    pub tx_full: u64,
    pub garbage_bursts: u64,
    pub garbage_bytes: u64,
    /// Holds (`--late-ms`) ended, and the frames they held back.
    pub late_holds: u64,
    pub late_frames: u64,
}

/// What the host's serial plant must count, given the bytes written: from the answer to
/// the handshake's torque frame 0 (where the host's plant decoder takes over) until the next
/// Info (a new handshake), summed over sessions.
#[derive(Debug, Default, Clone, Copy)]
pub struct WireCounts {
    pub frames: u64,
    pub crc_errors: u64,
    /// Framing errors and malformed frames, as `Diagnostics.link.framing_errors`.
    pub framing_errors: u64,
    pub seq_gaps: u64,
}

/// The host's decoder, modelled on the written bytes.
struct Wire {
    dec: Decoder,
    /// Counting: the host's plant holds the link (between the first sensor frame of a
    /// session and the next Info).
    synced: bool,
    last_seq: u16,
    seq_gaps: u64,
    /// The decoder's counters when counting last stopped, and what counted before.
    mark: armd_serial_proto::DecodeCounters,
    before: WireCounts,
}

impl Wire {
    fn new() -> Self {
        Self {
            dec: Decoder::new(),
            synced: false,
            last_seq: 0,
            seq_gaps: 0,
            mark: Default::default(),
            before: WireCounts::default(),
        }
    }

    fn counts(&self) -> WireCounts {
        let mut c = self.before;
        if self.synced {
            let d = self.dec.counters();
            c.frames += u64::from(d.frames.wrapping_sub(self.mark.frames));
            c.crc_errors += u64::from(d.crc_errors.wrapping_sub(self.mark.crc_errors));
            c.framing_errors += u64::from(d.framing_errors.wrapping_sub(self.mark.framing_errors))
                + u64::from(d.malformed.wrapping_sub(self.mark.malformed));
        }
        c.seq_gaps = self.seq_gaps;
        c
    }

    /// Before a frame goes out: an Info starts a handshake (the host stops counting).
    fn before_send(&mut self, m: &Message) {
        if matches!(m, Message::Info(_)) && self.synced {
            self.before = self.counts();
            self.synced = false;
        }
    }

    /// After a frame went out whole: the answer to torque frame 0 ends the handshake, and
    /// the host's plant reads from the next byte on, with a fresh decoder.
    fn after_send(&mut self, m: &Message) {
        if let Message::Sensor(s) = m {
            if s.ack == 0 {
                self.before = self.counts();
                self.dec.reset();
                self.mark = self.dec.counters();
                self.synced = true;
                self.last_seq = s.seq;
            }
        }
    }

    fn written(&mut self, bytes: &[u8]) {
        for &b in bytes {
            let r = self.dec.push(b);
            if !self.synced {
                continue;
            }
            if let Some(Ok(Message::Sensor(s))) = r {
                let d = seq_distance(self.last_seq, s.seq);
                if d != 0 && d < 0x8000 {
                    self.seq_gaps += u64::from(d - 1);
                    self.last_seq = s.seq;
                }
            }
        }
    }
}

pub struct Injector {
    rng: fastrand::Rng,
    corrupt: f64,
    drop: f64,
    /// Faults apply only while active (the `--faults-*` window).
    pub active: bool,
    dec: Decoder,
    seg: [u8; 64],
    seg_len: usize,
    /// A flipped byte went into the decoder since its last delimiter.
    tainted: bool,
    counts: Counts,
    wire: Wire,
    /// Frames held back during a hold (`Some`), sent at its end.
    held: Option<Vec<Message>>,
    /// When the last sensor frame went out whole (CLOCK_MONOTONIC, ns).
    last_sensor_ns: u64,
    /// Info goes out with this many payload bytes (`--info-len`): the fields of this
    /// version, then bytes appended as a newer version would.
    pub info_len: usize,
}

impl Injector {
    pub fn new(seed: u64, corrupt: f64, drop: f64) -> Self {
        Self {
            rng: fastrand::Rng::with_seed(seed),
            corrupt,
            drop,
            active: true,
            dec: Decoder::new(),
            seg: [0; 64],
            seg_len: 0,
            tainted: false,
            counts: Counts::default(),
            wire: Wire::new(),
            held: None,
            last_sensor_ns: 0,
            info_len: len::INFO,
        }
    }

    /// When the last sensor frame went out whole, ns: the host's link watchdog counts its
    /// cycles from the one that read it.
    pub fn last_sensor_ns(&self) -> u64 {
        self.last_sensor_ns
    }

    pub fn holding(&self) -> bool {
        self.held.is_some()
    }

    /// From now on frames to send are held back (answers still computed on time, with
    /// their sample times) until [`Injector::release`].
    pub fn hold(&mut self) {
        self.held.get_or_insert_with(Vec::new);
    }

    /// Sends every held frame at once, in order (each still subject to drop and corrupt);
    /// returns how many.
    pub fn release(&mut self, pty: &Pty) -> u64 {
        let held = self.held.take().unwrap_or_default();
        for m in &held {
            self.send(pty, m);
        }
        self.counts.late_holds += 1;
        self.counts.late_frames += held.len() as u64;
        held.len() as u64
    }

    pub fn counts(&self) -> Counts {
        let d = self.dec.counters();
        Counts {
            rx_rejected: u64::from(d.rejected()),
            rx_crc_errors: u64::from(d.crc_errors),
            ..self.counts
        }
    }

    pub fn wire(&self) -> WireCounts {
        self.wire.counts()
    }

    fn chance(&mut self, p: f64) -> bool {
        self.active && p > 0.0 && self.rng.f64() < p
    }

    /// One byte from the host. `handle` gets each valid frame (and the device's count of
    /// rejected frames); its answers are returned.
    pub fn receive(
        &mut self,
        b: u8,
        mut handle: impl FnMut(Message, u16) -> Option<Message>,
    ) -> Vec<Message> {
        let mut out = Vec::new();
        if self.seg_len < self.seg.len() {
            self.seg[self.seg_len] = b;
            self.seg_len += 1;
        }
        let full = self.seg_len == self.seg.len();
        if b != 0 && !full {
            return out;
        }
        let n = std::mem::take(&mut self.seg_len);
        let mut seg = self.seg;
        let mut flipped = None;
        if b == 0 && n > 1 {
            if self.chance(self.drop) {
                // Lost on the wire: only the delimiter arrives.
                self.counts.rx_dropped += 1;
                seg[0] = 0;
                self.feed(&seg[..1], None, &mut out, &mut handle);
                return out;
            }
            if self.chance(self.corrupt) {
                let i = self.rng.usize(..n);
                seg[i] ^= self.rng.u8(1..=255);
                flipped = Some(i);
                self.counts.rx_corrupted += 1;
            }
        }
        self.feed(&seg[..n], flipped, &mut out, &mut handle);
        out
    }

    fn feed(
        &mut self,
        bytes: &[u8],
        flipped: Option<usize>,
        out: &mut Vec<Message>,
        handle: &mut impl FnMut(Message, u16) -> Option<Message>,
    ) {
        for (i, &b) in bytes.iter().enumerate() {
            if flipped == Some(i) {
                self.tainted = true;
            }
            let r = self.dec.push(b);
            if b == 0 {
                let tainted = std::mem::replace(&mut self.tainted, false);
                if let Some(Ok(m)) = r {
                    if tainted {
                        self.counts.corrupt_accepted += 1;
                    }
                    let rejected = self.dec.counters().rejected() as u16;
                    out.extend(handle(m, rejected));
                }
            }
        }
    }

    /// Sends one frame to the host, perhaps lost or corrupted on the way, or holds it back.
    pub fn send(&mut self, pty: &Pty, m: &Message) {
        if let Some(held) = &mut self.held {
            held.push(*m);
            return;
        }
        let mut buf = [0u8; MAX_RECEIVE + 1];
        let encoded = match m {
            Message::Info(_) if self.info_len > len::INFO => {
                let mut base = [0u8; len::MAX];
                let k = m.write(&mut base);
                let mut payload = [0x5Au8; MAX_RECEIVE];
                payload[..k].copy_from_slice(&base[..k]);
                encode_payload(&payload[..self.info_len.min(MAX_RECEIVE)], &mut buf)
            }
            _ => encode(m, &mut buf),
        };
        let Some(n) = encoded else { return };
        self.wire.before_send(m);
        if self.chance(self.drop) {
            self.counts.tx_dropped += 1;
            return;
        }
        if self.chance(self.corrupt) {
            let i = self.rng.usize(..n);
            buf[i] ^= self.rng.u8(1..=255);
            self.counts.tx_corrupted += 1;
        }
        let k = pty.write(&buf[..n]);
        self.wire.written(&buf[..k]);
        if k == n {
            self.counts.sent += 1;
            self.wire.after_send(m);
            if matches!(m, Message::Sensor(_)) {
                self.last_sensor_ns = armd_rt::now_ns();
            }
        } else {
            self.counts.tx_full += 1;
        }
    }

    /// Writes `n` random bytes (0x00 among them, unless `nonzero`) between frames.
    pub fn garbage(&mut self, pty: &Pty, n: usize, nonzero: bool) {
        let mut buf = [0u8; 4096];
        let n = n.min(buf.len());
        for b in &mut buf[..n] {
            *b = if nonzero {
                self.rng.u8(1..=255)
            } else {
                self.rng.u8(..)
            };
        }
        let k = pty.write(&buf[..n]);
        self.wire.written(&buf[..k]);
        self.counts.garbage_bytes += k as u64;
    }

    /// A burst of 1–64 random bytes (between frames, so the next frame may be lost).
    pub fn garbage_burst(&mut self, pty: &Pty) {
        let n = self.rng.usize(1..=64);
        self.garbage(pty, n, false);
        self.counts.garbage_bursts += 1;
    }
}
