//! The device side of the protocol around the simulated arm, independent of I/O.
//!
//! Timing: the device keeps its own clock. Each valid torque frame advances the arm by one
//! period with that torque and is answered with the pose at the end of it — the same phase
//! as the in-process plant, so the loop behaves alike on both. Periods without a torque
//! frame (drops, a stalled or dead host) are integrated on the device's clock with the held
//! torque, so the arm keeps real time; the arm is never more than two periods behind the
//! clock nor ahead of it.

use armd::plant::{Plant, SimPlant};
use armd::Joints;
use armd_serial_proto::{status, torque_flags, Info, Message, Sensor, Torque, PROTOCOL_VERSION};
use std::f64::consts::TAU;

/// What the device announces and how it converts units.
#[derive(Debug, Clone)]
pub struct Spec {
    pub version: u16,
    pub device_id: u32,
    pub counts_per_rev: [u32; 3],
    pub offset_rad: [f64; 3],
    pub nm_per_count: [f64; 3],
    pub rate_hz: u16,
    pub watchdog_ms: u16,
}

pub const FIRMWARE_VERSION: u16 = 0x0001;

/// Counters, printed at exit.
#[derive(Debug, Default, Clone, Copy)]
pub struct Counts {
    pub torque_frames: u64,
    pub torque_ignored: u64,
    pub hellos: u64,
    pub watchdog_trips: u64,
}

pub struct Device {
    spec: Spec,
    plant: SimPlant,
    period_ns: u64,
    t0_ns: u64,
    /// Periods integrated since `t0_ns`.
    ticks: u64,
    running: bool,
    seq: u16,
    tau: [i16; 3],
    enabled: bool,
    tripped: bool,
    last_torque_ns: u64,
    pub counts: Counts,
}

impl Device {
    pub fn new(spec: Spec, plant: SimPlant, now_ns: u64) -> Self {
        Self {
            period_ns: 1_000_000_000 / u64::from(spec.rate_hz.max(1)),
            spec,
            plant,
            t0_ns: now_ns,
            ticks: 0,
            running: false,
            seq: 0,
            tau: [0; 3],
            enabled: false,
            tripped: false,
            last_torque_ns: now_ns,
            counts: Counts::default(),
        }
    }

    /// When the next period starts, for the caller's sleep.
    /// The next period boundary after `now_ns`: when the device's clock next has work. (The
    /// plant's own tick lags one period behind the wall clock by design, so waiting for that
    /// would not wait at all and spin a CPU.)
    pub fn next_boundary_ns(&self, now_ns: u64) -> u64 {
        self.t0_ns + (self.wall_ticks(now_ns) + 1) * self.period_ns
    }

    fn applied(&self) -> Joints {
        if self.enabled && !self.tripped {
            Joints::from_fn(|i, _| f64::from(self.tau[i]) * self.spec.nm_per_count[i])
        } else {
            Joints::zeros()
        }
    }

    fn wall_ticks(&self, now_ns: u64) -> u64 {
        now_ns.saturating_sub(self.t0_ns) / self.period_ns
    }

    /// Integrates the periods the clock is ahead by more than two, and runs the watchdog.
    /// Returns true if the watchdog tripped just now.
    pub fn on_clock(&mut self, now_ns: u64) -> bool {
        let wall = self.wall_ticks(now_ns);
        while self.ticks + 2 <= wall {
            let tau = self.applied();
            let _ = self.plant.write(&tau);
            self.ticks += 1;
        }
        let silent_ns = now_ns.saturating_sub(self.last_torque_ns);
        // Only an enabled device has anything to protect: a host that idles (disabled) may
        // pause without tripping it.
        if self.enabled && !self.tripped && silent_ns > u64::from(self.spec.watchdog_ms) * 1_000_000
        {
            self.tripped = true;
            self.counts.watchdog_trips += 1;
            return true;
        }
        false
    }

    /// Handles one valid frame; returns the answer, if any.
    pub fn on_frame(&mut self, m: Message, now_ns: u64, rx_errors: u16) -> Option<Message> {
        match m {
            Message::Hello(h) => Some(self.hello(h.protocol_version, h.nonce)),
            Message::Foreign {
                kind: armd_serial_proto::msg::kind::HELLO,
                protocol_version,
                nonce,
            } => Some(self.hello(protocol_version, nonce)),
            Message::Torque(t) if self.running => Some(self.torque(t, now_ns, rx_errors)),
            Message::Torque(_) => {
                self.counts.torque_ignored += 1;
                None
            }
            _ => None,
        }
    }

    fn hello(&mut self, version: u16, nonce: u32) -> Message {
        self.counts.hellos += 1;
        // A new session: nothing enabled, nothing latched.
        self.running = version == self.spec.version;
        self.seq = 0;
        self.tau = [0; 3];
        self.enabled = false;
        self.tripped = false;
        Message::Info(Info {
            protocol_version: self.spec.version,
            nonce,
            device_id: self.spec.device_id,
            firmware_version: FIRMWARE_VERSION,
            counts_per_rev: self.spec.counts_per_rev,
            rate_hz: self.spec.rate_hz,
            watchdog_ms: self.spec.watchdog_ms,
        })
    }

    fn torque(&mut self, t: Torque, now_ns: u64, rx_errors: u16) -> Message {
        self.counts.torque_frames += 1;
        self.on_clock(now_ns);
        let enable = t.flags & torque_flags::ENABLE != 0;
        if !enable {
            // The host acknowledged: it no longer asks for torque.
            self.tripped = false;
        }
        self.enabled = enable;
        self.tau = t.tau;
        self.last_torque_ns = now_ns;
        if self.ticks <= self.wall_ticks(now_ns) + 1 {
            let tau = self.applied();
            let _ = self.plant.write(&tau);
            self.ticks += 1;
        }
        self.seq = self.seq.wrapping_add(1);
        let mut bits = 0;
        if self.tripped {
            bits |= status::WATCHDOG;
        }
        if self.enabled && !self.tripped {
            bits |= status::ENABLED;
        }
        Message::Sensor(Sensor {
            seq: self.seq,
            ack: t.seq,
            counts: self.encoder(),
            status: bits,
            rx_errors,
        })
    }

    fn encoder(&mut self) -> [i32; 3] {
        let q = self
            .plant
            .read()
            .map(|r| r.q)
            .unwrap_or_else(|_| Joints::zeros());
        std::array::from_fn(|i| {
            let per_count = TAU / f64::from(self.spec.counts_per_rev[i]);
            ((q[i] - self.spec.offset_rad[i]) / per_count).round() as i32
        })
    }
}

/// The default announced version (overridden by `--version`).
pub const VERSION: u16 = PROTOCOL_VERSION;
