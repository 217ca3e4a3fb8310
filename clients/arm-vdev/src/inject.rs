//! The wire between host and device, with injected faults: each frame (in either
//! direction) is lost with probability `drop` or has one byte XORed with a random non-zero
//! value with probability `corrupt` (the byte may be the delimiter, which merges two frames).
//!
//! Incoming bytes are cut into frames at each 0x00 before injection, so the device knows
//! which frames it corrupted; `corrupt_accepted` counts decoded frames that contained a
//! flipped byte (the CRC should make it 0, always).

use crate::pty::Pty;
use armd_serial_proto::{encode, Decoder, Message, MAX_WIRE};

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
}

pub struct Injector {
    rng: fastrand::Rng,
    corrupt: f64,
    drop: f64,
    dec: Decoder,
    seg: [u8; 64],
    seg_len: usize,
    /// A flipped byte went into the decoder since its last delimiter.
    tainted: bool,
    counts: Counts,
}

impl Injector {
    pub fn new(seed: u64, corrupt: f64, drop: f64) -> Self {
        Self {
            rng: fastrand::Rng::with_seed(seed),
            corrupt,
            drop,
            dec: Decoder::new(),
            seg: [0; 64],
            seg_len: 0,
            tainted: false,
            counts: Counts::default(),
        }
    }

    pub fn counts(&self) -> Counts {
        let d = self.dec.counters();
        Counts {
            rx_rejected: u64::from(d.rejected()),
            rx_crc_errors: u64::from(d.crc_errors),
            ..self.counts
        }
    }

    fn chance(&mut self, p: f64) -> bool {
        p > 0.0 && self.rng.f64() < p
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

    /// Sends one frame to the host, perhaps lost or corrupted on the way.
    pub fn send(&mut self, pty: &Pty, m: &Message) {
        let mut buf = [0u8; MAX_WIRE];
        let Some(n) = encode(m, &mut buf) else { return };
        if self.chance(self.drop) {
            self.counts.tx_dropped += 1;
            return;
        }
        if self.chance(self.corrupt) {
            let i = self.rng.usize(..n);
            buf[i] ^= self.rng.u8(1..=255);
            self.counts.tx_corrupted += 1;
        }
        if pty.write(&buf[..n]) {
            self.counts.sent += 1;
        } else {
            self.counts.tx_full += 1;
        }
    }
}
