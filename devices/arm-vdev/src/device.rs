//! The device side of the protocol around the simulated arm, independent of I/O.
//!
//! Timing: the device keeps its own clock, CLOCK_MONOTONIC from its start, and the
//! simulated arm runs on it in whole periods. Each valid torque frame advances the arm by
//! one period with that torque and is answered with the pose at the end of it — the same
//! phase as the in-process plant, so the loop behaves alike on both — stamped (`t_us`)
//! with that instant of the arm's time: `clock_start_us` + periods integrated × the period.
//! The stamp is the simulated sampling instant, not the moment the answer is written, so
//! the host's Δq/Δt is the arm's true mean speed between two samples however late the
//! frames travel. Periods without a torque frame (drops, a stalled or dead host) are
//! integrated on the device's clock with the held torque, so the arm keeps real time; the
//! arm is never more than two periods behind the clock nor ahead of it. A frame that finds
//! the arm two periods ahead does not advance it and is answered with the same sample
//! (same pose, same stamp), which the host does not take as a new measurement.

use armd_config::Config;
use armd_core::plant::{Plant, SimPlant};
use armd_core::Joints;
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
    /// The sample clock's value at the start, µs (it wraps at 2³²).
    pub clock_start_us: u32,
}

impl Spec {
    /// The unit conversions of `cfg.serial`, announcing the default version as device 1 at
    /// 1000 Hz with a 50 ms watchdog and the clock starting at 0.
    pub fn from_config(cfg: &Config) -> Self {
        Self {
            version: VERSION,
            device_id: 1,
            counts_per_rev: cfg.serial.encoder_counts_per_rev,
            offset_rad: cfg.serial.encoder_offset_rad,
            nm_per_count: cfg.serial.torque_nm_per_count,
            rate_hz: 1000,
            watchdog_ms: 50,
            clock_start_us: 0,
        }
    }
}

pub const FIRMWARE_VERSION: u16 = 0x0001;

/// Counters, printed at exit.
#[derive(Debug, Default, Clone, Copy)]
pub struct Counts {
    pub torque_frames: u64,
    pub torque_ignored: u64,
    pub hellos: u64,
    pub watchdog_trips: u64,
    /// Torque frames handled (in a session) with ENABLE set...
    pub torque_enabled: u64,
    /// ...and with ENABLE clear...
    pub torque_disabled: u64,
    /// ...of which carried a non-zero torque (the host sends zero with ENABLE clear).
    pub torque_disabled_nonzero: u64,
}

/// The ENABLE flag of the torque frames changed: `on`, with the counts before this frame.
#[derive(Debug, Clone, Copy)]
pub struct EnableChange {
    pub on: bool,
    pub counts: Counts,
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
    /// Injected (`--amps-off-ms`): the amplifiers ignore ENABLE (no torque, ENABLED clear).
    pub amps_off: bool,
    last_torque_ns: u64,
    /// The ENABLE flag of the last torque frame handled, and its changes not yet taken.
    last_flag: bool,
    changes: Vec<EnableChange>,
    pub counts: Counts,
    /// The largest |speed| of each simulated joint at a period's end while recording
    /// ([`Device::reset_peak`] to [`Device::freeze_peak`]; from the start without them),
    /// rad/s: the truth the host's estimate is held to.
    peak_speed: [f64; 3],
    recording_peak: bool,
}

impl Device {
    pub fn new(spec: Spec, plant: SimPlant, now_ns: u64) -> Self {
        Self {
            period_ns: armd_config::period_ns_at(u32::from(spec.rate_hz)),
            spec,
            plant,
            t0_ns: now_ns,
            ticks: 0,
            running: false,
            seq: 0,
            tau: [0; 3],
            enabled: false,
            tripped: false,
            amps_off: false,
            last_torque_ns: now_ns,
            last_flag: false,
            changes: Vec::new(),
            counts: Counts::default(),
            peak_speed: [0.0; 3],
            recording_peak: true,
        }
    }

    /// Starts a new peak-speed record (the fault window opens).
    pub fn reset_peak(&mut self) {
        self.peak_speed = [0.0; 3];
        self.recording_peak = true;
    }

    /// Ends the record (the fault window closes; the arm falls when the host lets go).
    pub fn freeze_peak(&mut self) {
        self.recording_peak = false;
    }

    pub fn peak_speed(&self) -> [f64; 3] {
        self.peak_speed
    }

    /// One period of the simulated arm with the applied torque.
    fn step(&mut self) {
        let tau = self.applied();
        let _ = self.plant.write(&tau, true);
        self.ticks += 1;
        let qd = self.plant.qd();
        if !self.recording_peak {
            return;
        }
        for (peak, v) in self.peak_speed.iter_mut().zip(qd.iter()) {
            *peak = peak.max(v.abs());
        }
    }

    /// When the clock next has work without a torque frame (the arm two periods behind
    /// it, see `catch_up`), for the caller's sleep. Not the next period's start: the arm is
    /// one period behind the clock whenever a period's torque frame has not come yet, and
    /// waking for that instant would spin (at real-time priority) until the frame comes.
    pub fn next_tick_ns(&self) -> u64 {
        self.t0_ns + (self.ticks + 2) * self.period_ns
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

    /// Integrates the periods the clock is ahead by more than two.
    fn catch_up(&mut self, now_ns: u64) {
        let wall = self.wall_ticks(now_ns);
        while self.ticks + 2 <= wall {
            self.step();
        }
    }

    /// Integrates the periods the clock is ahead by more than two, and runs the watchdog
    /// (on the device's clock). Returns true if the watchdog tripped just now.
    ///
    /// Call it after handling what has arrived, never before: this process, unlike a
    /// board whose UART interrupt takes each byte as it comes, may itself be descheduled
    /// with torque frames waiting, and those frames did come in time. The injected stall
    /// is different (the device is deaf): the caller runs the watchdog at its end, before
    /// reading.
    pub fn on_clock(&mut self, now_ns: u64) -> bool {
        self.catch_up(now_ns);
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
        // Any Hello ends the session: nothing enabled, nothing latched. Only one of this
        // device's own version starts a new one; after another the device ignores torque
        // frames until a matching Hello.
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

    /// The ENABLE changes since the last call, oldest first (for the `enable` events).
    pub fn take_changes(&mut self) -> Vec<EnableChange> {
        std::mem::take(&mut self.changes)
    }

    fn torque(&mut self, t: Torque, now_ns: u64, rx_errors: u16) -> Message {
        let enable = t.flags & torque_flags::ENABLE != 0;
        if enable != self.last_flag {
            self.changes.push(EnableChange {
                on: enable,
                counts: self.counts,
            });
            self.last_flag = enable;
        }
        self.counts.torque_frames += 1;
        if enable {
            self.counts.torque_enabled += 1;
        } else {
            self.counts.torque_disabled += 1;
            self.counts.torque_disabled_nonzero += u64::from(t.tau != [0; 3]);
        }
        // The arm moved on under the held torque until now; the watchdog runs after the
        // input is handled (see `on_clock`).
        self.catch_up(now_ns);
        if !enable {
            // The host acknowledged: it no longer asks for torque.
            self.tripped = false;
        }
        self.enabled = enable && !self.amps_off;
        // −32768 has no positive counterpart: applied as −32767, so full scale is symmetric
        // (the host never sends it).
        self.tau = t.tau.map(|v| v.max(-i16::MAX));
        self.last_torque_ns = now_ns;
        if self.ticks <= self.wall_ticks(now_ns) + 1 {
            self.step();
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
            t_us: self.sample_time_us(),
        })
    }

    /// The sample time of the arm's current pose: its simulated time on the device's
    /// microsecond counter, which wraps as a firmware's u32 timer does.
    fn sample_time_us(&self) -> u32 {
        let us = self.ticks * self.period_ns / 1000;
        self.spec.clock_start_us.wrapping_add(us as u32)
    }

    /// Angle → encoder counts: to the nearest count, halves away from zero (as a real
    /// encoder's count is its nearest line; the host does not round counts → angle).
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

#[cfg(test)]
mod tests {
    use super::*;
    use armd_core::model::ArmModel;
    use armd_serial_proto::{version, Hello};

    fn device() -> Device {
        let cfg = Config::default();
        let spec = Spec::from_config(&cfg);
        let q0 = Joints::from(cfg.plant.initial_q_rad);
        let plant = SimPlant::new(ArmModel::from_config(&cfg.model), &cfg.plant, 0.001, q0);
        Device::new(spec, plant, 0)
    }

    fn hello(d: &mut Device, v: u16) -> Option<Message> {
        d.on_frame(
            Message::Hello(Hello {
                protocol_version: v,
                nonce: 7,
            }),
            0,
            0,
        )
    }

    fn torque(d: &mut Device, seq: u16, tau: [i16; 3], flags: u8, now_ns: u64) -> Option<Message> {
        d.on_frame(Message::Torque(Torque { seq, tau, flags }), now_ns, 0)
    }

    #[test]
    fn a_mismatched_hello_ends_the_session_and_torque_frames_are_then_ignored() {
        let mut d = device();
        assert!(matches!(hello(&mut d, VERSION), Some(Message::Info(_))));
        assert!(torque(&mut d, 1, [100, 0, 0], torque_flags::ENABLE, 1_000_000).is_some());
        // Answered with the device's own version, and the session is over.
        let Some(Message::Info(i)) = hello(&mut d, version(2, 0)) else {
            panic!("no Info");
        };
        assert_eq!(i.protocol_version, VERSION);
        assert!(torque(&mut d, 2, [100, 0, 0], torque_flags::ENABLE, 2_000_000).is_none());
        assert_eq!(d.counts.torque_ignored, 1);
        assert!(!d.enabled);
    }

    #[test]
    fn minus_32768_is_applied_as_minus_32767() {
        let mut d = device();
        hello(&mut d, VERSION);
        torque(
            &mut d,
            1,
            [i16::MIN, 5, i16::MAX],
            torque_flags::ENABLE,
            1_000_000,
        );
        assert_eq!(d.tau, [-32767, 5, 32767]);
    }

    #[test]
    fn enabled_and_disabled_torque_frames_are_counted_and_changes_reported() {
        let mut d = device();
        hello(&mut d, VERSION);
        torque(&mut d, 0, [0; 3], 0, 1_000_000);
        torque(&mut d, 1, [0; 3], torque_flags::ENABLE, 2_000_000);
        torque(&mut d, 2, [10, 0, 0], torque_flags::ENABLE, 3_000_000);
        torque(&mut d, 3, [0; 3], 0, 4_000_000);
        torque(&mut d, 4, [3, 0, 0], 0, 5_000_000);
        let c = d.counts;
        assert_eq!(
            (
                c.torque_frames,
                c.torque_enabled,
                c.torque_disabled,
                c.torque_disabled_nonzero
            ),
            (5, 2, 3, 1)
        );
        let ch = d.take_changes();
        assert_eq!(ch.len(), 2);
        assert!(ch[0].on && ch[0].counts.torque_disabled == 1);
        assert!(!ch[1].on && ch[1].counts.torque_enabled == 2);
        assert!(d.take_changes().is_empty());
    }

    #[test]
    fn angles_round_to_the_nearest_count_halves_away_from_zero() {
        let mut d = device();
        let per_count = TAU / f64::from(1u32 << 20);
        d.spec.offset_rad = [0.0; 3];
        let q = Joints::new(2.5 * per_count, -2.5 * per_count, 0.49 * per_count);
        d.plant.set_state(q, Joints::zeros());
        assert_eq!(d.encoder(), [3, -3, 0]);
    }
}
