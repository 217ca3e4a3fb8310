//! The serial plant: the motor board over the link of `docs/serial-protocol.md`.
//!
//! Each cycle `read` takes whatever bytes are waiting (non-blocking), decodes them and
//! returns the newest valid sensor frame; `write` sends one torque frame. The host's clock
//! paces the loop: the device answers each torque frame with one sensor frame, so the
//! sensor samples lie near the host's 1 kHz grid (see the doc for why).
//!
//! Time between measurements comes from the device: each sensor frame carries `t_us`, the
//! device's microsecond counter when it sampled the encoders, and a reading reports the
//! device time since the previous measurement ([`sample_interval_us`]). The host's own
//! timing (when a frame arrived, which torque frame it answers, whether this thread was
//! descheduled between its read and its write) never enters the velocity estimate, so a
//! late frame or a burst of them is not read as motion.
//!
//! Faults (each makes `read` return `Err`, which the loop latches as `fault::LINK` with zero
//! torque): no new measurement for `serial.link_timeout_periods` cycles the loop ran after a
//! torque frame, a device status fault bit, or a failing port. CRC errors, sequence gaps
//! and late frames alone are only counted ([`stats`]). After a loss the helper thread
//! reconnects (`serial.reconnect`); the daemon stays faulted until `reset`.
//!
//! ENABLE is explicit: `write`'s `enable` (the loop's mode commands torque) sets the flag,
//! never the torque's value, so Hold at an exact equilibrium keeps the amplifiers on. As
//! long as the port is open, a torque frame goes out every cycle the loop runs, with zero
//! torque and ENABLE clear whenever the loop does not control the arm. After a link
//! timeout the port stays open and those frames go on; the helper thread borrows the port
//! for each handshake attempt (whose Hellos switch the device off too) and gives it back.
//!
//! Steady state allocates nothing: the buffers live in the struct, the counters are atomics.

mod amps;
mod handshake;
mod helper;
mod port;
pub mod stats;

pub use handshake::LinkError;

use amps::EnableWatch;
use armd_config::SerialConfig;
use armd_core::plant::{Plant, PlantError, SensorReading};
use armd_core::Joints;
use armd_serial_proto::{
    encode, status, torque_flags, Decoder, Info, Message, Sensor, Torque, MAX_WIRE,
};
use handshake::Link;
use port::Port;
use stats::{add, set, LinkState, Shared};

use std::f64::consts::TAU;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, Receiver, SyncSender, TrySendError};
use std::sync::Arc;
use std::thread::JoinHandle;

/// Names the set bits of a sensor status byte, for messages.
pub fn describe_status(s: u8) -> String {
    let names = [
        (status::AMP_FAULT, "amplifier fault"),
        (status::ESTOP, "hardware e-stop"),
        (status::WATCHDOG, "device watchdog tripped"),
        (status::ENABLED, "enabled"),
    ];
    let set: Vec<_> = names
        .iter()
        .filter(|(bit, _)| s & bit != 0)
        .map(|(_, n)| *n)
        .collect();
    format!(
        "{s:#04x}: {}",
        if set.is_empty() {
            "none".into()
        } else {
            set.join(", ")
        }
    )
}

/// Device time from the measurement stamped `prev` to the one stamped `next` (both
/// `Sensor::t_us`), µs; `None` when `next` is no later: the same sample again, or an older
/// one. The counter wraps every 2³² µs (71.6 min), so the difference is taken modulo 2³²,
/// and one of 2³¹ µs (35.8 min) or more reads as going backwards, as sequence numbers do;
/// a link silent for that long has timed out and handshaken afresh long before.
pub fn sample_interval_us(prev: u32, next: u32) -> Option<u32> {
    let d = next.wrapping_sub(prev);
    (d != 0 && d < 1 << 31).then_some(d)
}

/// The fault a sensor frame's status byte reports, if any. ESTOP is looked at first, so that
/// a pressed e-stop is reported as one (`fault::ESTOP`) whatever other fault bits come with
/// it; any other fault bit is a device fault carrying the whole byte, for the message.
fn status_fault(bits: u8) -> Option<PlantError> {
    if bits & status::FAULTS == 0 {
        return None;
    }
    Some(if bits & status::ESTOP != 0 {
        PlantError::HardwareEStop
    } else {
        PlantError::Device(bits)
    })
}

/// Counts ↔ SI units, from the configuration.
#[derive(Debug, Clone, Copy)]
struct Scale {
    rad_per_count: [f64; 3],
    offset_rad: [f64; 3],
    nm_per_count: [f64; 3],
}

impl Scale {
    fn new(cfg: &SerialConfig) -> Self {
        Self {
            rad_per_count: cfg.encoder_counts_per_rev.map(|c| TAU / f64::from(c)),
            offset_rad: cfg.encoder_offset_rad,
            nm_per_count: cfg.torque_nm_per_count,
        }
    }

    fn q(&self, counts: &[i32; 3]) -> Joints {
        Joints::from_fn(|i, _| self.offset_rad[i] + f64::from(counts[i]) * self.rad_per_count[i])
    }

    /// Rounded to the nearest count, halves away from zero (`f64::round`: 0.5 → 1,
    /// −2.5 → −3), clipped to ±32767 (never −32768); NaN becomes 0 (Rust's saturating float
    /// → int cast).
    fn dac(&self, tau: &Joints) -> [i16; 3] {
        std::array::from_fn(|i| {
            (tau[i] / self.nm_per_count[i])
                .round()
                .clamp(-32767.0, 32767.0) as i16
        })
    }
}

/// The torque frame `seq` for `tau` and `enable`: the ENABLE flag is `enable`, never
/// inferred from the torque, and without it the torque sent is zero.
fn torque_frame(scale: &Scale, seq: u16, tau: &Joints, enable: bool) -> Torque {
    Torque {
        seq,
        tau: if enable { scale.dac(tau) } else { [0; 3] },
        flags: if enable { torque_flags::ENABLE } else { 0 },
    }
}

/// Encodes `msg` as a wire frame into `tx`; returns its length.
///
/// `encode` fails only for a buffer shorter than the frame, and never for one of `MAX_WIRE`
/// bytes, which the type of `tx` guarantees at compile time: a failure would be a bug in
/// the codec, not a condition of the link, so it panics and says so. Sending nothing
/// instead (what `unwrap_or(0)` did) would count an empty write as a torque frame sent and
/// surface only as a link timeout with no cause; a `PlantError` would report a link fault
/// that no link caused. The panic, the only path that allocates, cannot be reached while
/// the codec keeps its contract.
fn encode_wire(msg: &Message, tx: &mut [u8; MAX_WIRE]) -> usize {
    encode(msg, tx).expect("armd_serial_proto::encode: a MAX_WIRE buffer holds any frame")
}

/// From the control thread to the helper thread.
pub(crate) enum ToHelper {
    /// A port given up: close it (closing a tty may wait).
    Close(Port),
    /// The port held after a link timeout, lent for a handshake attempt.
    Handshake(Port),
}

/// From the helper thread to the control thread.
pub(crate) enum Offer {
    /// A new link: handshaken, with its first reading.
    Link(Link),
    /// The lent port back after a failed handshake attempt.
    Back(Port),
}

/// The serial link as a [`Plant`].
pub struct SerialPlant {
    port: Option<Port>,
    dec: Decoder,
    rx: [u8; 1024],
    /// `MAX_WIRE` long, so that encoding a frame into it cannot fail ([`encode_wire`]).
    tx: [u8; MAX_WIRE],
    scale: Scale,
    /// `seq` of the last torque frame sent.
    tx_seq: u16,
    /// `seq` of the newest sensor frame taken.
    rx_seq: u16,
    q: Joints,
    /// The device's sample time of `q` (`Sensor::t_us`).
    t_us: u32,
    /// The loop's period in µs: readings give the device time between measurements in
    /// periods.
    period_us: f64,
    /// A torque frame went out since the last read, so an answer is due.
    awaiting: bool,
    /// Consecutive reads, after a torque frame, that brought no new measurement. Counted in
    /// cycles the loop ran: while this thread is descheduled it sends nothing, so nothing
    /// is owed and the device is not to blame.
    stale: u32,
    timeout_periods: u32,
    reconnect: bool,
    /// After a link timeout (with `reconnect`): the port, if held, gets zero torque with
    /// ENABLE clear every cycle and its input is only counted, until a new handshake.
    resync: bool,
    info: Info,
    /// Whether the amplifiers follow the ENABLE sent.
    amps: EnableWatch,
    shared: Arc<Shared>,
    offered: Arc<AtomicBool>,
    links: Receiver<Offer>,
    dead: SyncSender<ToHelper>,
    stop: Arc<AtomicBool>,
    helper: Option<JoinHandle<()>>,
}

impl SerialPlant {
    /// Opens the port and runs the handshake (blocking, before the loop starts); then starts
    /// the helper thread. Call it before the real-time settings, so that the helper thread
    /// does not inherit them. `period_s` is the loop's period, the unit of
    /// [`SensorReading::periods`].
    pub fn open(cfg: &SerialConfig, period_s: f64) -> Result<Self, LinkError> {
        let rate_hz = (1.0 / period_s).round() as u32;
        let link = handshake::connect(cfg, rate_hz)?;
        let shared = Arc::new(Shared::default());
        let stop = Arc::new(AtomicBool::new(false));
        let offered = Arc::new(AtomicBool::new(false));
        // Capacity > 0: the channel's slots are allocated here, so sends never allocate.
        let (links_tx, links) = mpsc::sync_channel(1);
        let (dead, dead_rx) = mpsc::sync_channel(4);
        let helper = helper::Helper {
            cfg: cfg.clone(),
            rate_hz,
            shared: Arc::clone(&shared),
            stop: Arc::clone(&stop),
            dead: dead_rx,
            links: links_tx,
            offered: Arc::clone(&offered),
        };
        let helper = std::thread::Builder::new()
            .name("armd-serial".into())
            .spawn(move || helper.run())
            .map_err(|e| LinkError::Io {
                port: cfg.port.clone(),
                reason: format!("cannot start the serial helper thread: {e}"),
            })?;
        let scale = Scale::new(cfg);
        let info = link.info;
        let mut plant = Self {
            port: None,
            dec: Decoder::new(),
            rx: [0; 1024],
            tx: [0; MAX_WIRE],
            scale,
            tx_seq: 0,
            rx_seq: 0,
            q: Joints::zeros(),
            t_us: 0,
            period_us: period_s * 1e6,
            awaiting: false,
            stale: 0,
            timeout_periods: cfg.link_timeout_periods,
            reconnect: cfg.reconnect,
            resync: false,
            info,
            amps: EnableWatch::default(),
            shared,
            offered,
            links,
            dead,
            stop,
            helper: Some(helper),
        };
        plant.adopt(link);
        // `adopt` counts re-established links; the first one is not a reconnection.
        set(&plant.shared.counters.reconnects, 0);
        Ok(plant)
    }

    /// The device's answer to the handshake.
    pub fn info(&self) -> &Info {
        &self.info
    }

    /// The pose of the last sensor frame taken (after `open`: the initial pose).
    pub fn q(&self) -> Joints {
        self.q
    }

    /// The link counters now.
    pub fn counters(&self) -> stats::Snapshot {
        self.shared.counters.snapshot()
    }

    fn adopt(&mut self, link: Link) {
        self.set_resync(false);
        self.port = Some(link.port);
        self.info = link.info;
        self.dec.reset();
        // The handshake sent torque frame 0 and took its answer.
        self.tx_seq = 0;
        self.amps.reset();
        self.rx_seq = link.first.seq;
        self.q = self.scale.q(&link.first.counts);
        self.t_us = link.first.t_us;
        self.awaiting = false;
        self.stale = 0;
        self.shared.has_port.store(true, Ordering::Release);
        self.shared.set_state(LinkState::Up);
        add(&self.shared.counters.reconnects, 1);
    }

    fn set_resync(&mut self, on: bool) {
        self.resync = on;
        self.shared.resync.store(on, Ordering::Release);
    }

    /// Gives up the port (closed by the helper thread) after `why`.
    fn lose(&mut self, state: LinkState, errno: i32) {
        self.set_resync(false);
        if let Some(mut port) = self.port.take() {
            port.discard_output();
            if let Err(TrySendError::Full(p) | TrySendError::Disconnected(p)) =
                self.dead.try_send(ToHelper::Close(port))
            {
                drop(p);
            }
        }
        self.shared.errno.store(errno, Ordering::Relaxed);
        self.shared.has_port.store(false, Ordering::Release);
        self.shared.set_state(state);
    }

    fn publish_decoder_counters(&self) {
        let d = self.dec.counters();
        let c = &self.shared.counters;
        set(&c.crc_errors, u64::from(d.crc_errors));
        set(&c.framing_errors, u64::from(d.framing_errors));
        set(&c.malformed, u64::from(d.malformed));
    }

    /// Takes a sensor frame if it is newer than the last one taken.
    fn take(&mut self, s: Sensor, newest: &mut Option<Sensor>) {
        let c = &self.shared.counters;
        let d = armd_serial_proto::seq_distance(self.rx_seq, s.seq);
        if d == 0 || d >= 0x8000 {
            add(&c.stale_seq, 1);
            return;
        }
        add(&c.seq_gaps, u64::from(d - 1));
        add(&c.sensor_frames, 1);
        self.rx_seq = s.seq;
        // Several answers in one read (a burst): only the newest is the cycle's reading.
        if newest.replace(s).is_some() {
            add(&c.superseded, 1);
        }
    }
}

impl Plant for SerialPlant {
    /// Up, or up with the device reporting a fault; not timed out or lost.
    fn link_up(&self) -> bool {
        matches!(self.shared.state(), LinkState::Up | LinkState::DeviceFault)
    }

    /// Relaxed loads of the shared atomics: no allocation, no lock.
    fn link_counters(&self) -> armd_ipc_types::LinkCounters {
        let c = self.shared.counters.snapshot();
        armd_ipc_types::LinkCounters {
            sensor_frames: c.sensor_frames,
            crc_errors: c.crc_errors,
            framing_errors: c.framing_errors + c.malformed,
            seq_gaps: c.seq_gaps,
            late_frames: c.late,
            timeouts: c.timeouts,
            reconnects: c.reconnects,
            tx_dropped: c.tx_dropped,
        }
    }

    /// Relaxed loads of the shared atomics, as [`Plant::link_counters`].
    fn link_detail(&self) -> armd_ipc_types::LinkDetail {
        let c = self.shared.counters.snapshot();
        armd_ipc_types::LinkDetail {
            malformed: c.malformed,
            stale_seq: c.stale_seq,
            superseded: c.superseded,
            unexpected: c.unexpected,
            stale_time: c.stale_time,
            stale_cycles: c.stale_cycles,
            torque_frames: c.torque_frames,
            device_rx_errors: c.device_rx_errors,
            device_faults: c.device_faults,
        }
    }

    /// The order matters: a frame's report and measurement are taken before its status is
    /// judged, so that the fault's log line names the status and `q` stays the newest pose;
    /// and a fault status faults even when the frame repeats an old sample, which alone
    /// would only be a stale cycle.
    fn read(&mut self) -> Result<SensorReading, PlantError> {
        self.take_offer();
        if self.resync {
            return self.idle();
        }
        let newest = self.receive()?;
        let awaiting = std::mem::replace(&mut self.awaiting, false);
        let Some(s) = newest else {
            return self.nothing_new(awaiting);
        };
        self.note_report(&s);
        let interval = self.measure(&s);
        if let Some(fault) = status_fault(s.status) {
            return Err(self.device_fault(s.status, fault));
        }
        if self.amps.answered(s.ack, s.status) {
            return Err(self.device_fault(s.status, PlantError::NotEnabled(s.status)));
        }
        let Some(us) = interval else {
            return self.nothing_new(awaiting);
        };
        Ok(self.fresh(us))
    }

    fn write(&mut self, tau_nm: &Joints, enable: bool) -> Result<(), PlantError> {
        let Some(port) = self.port.as_mut() else {
            return Err(PlantError::LinkDown);
        };
        let seq = self.tx_seq.wrapping_add(1);
        // ENABLE is the loop's: its mode commands torque (Hold at an exact equilibrium too).
        // After a link timeout nothing is enabled, whatever the caller asks.
        let enable = enable && !self.resync;
        let frame = Message::Torque(torque_frame(&self.scale, seq, tau_nm, enable));
        let n = encode_wire(&frame, &mut self.tx);
        let c = &self.shared.counters;
        match port.write(&self.tx[..n]) {
            Ok(k) if k == n => add(&c.torque_frames, 1),
            // The device resynchronises at the next delimiter after a partial frame.
            Ok(_) => add(&c.tx_dropped, 1),
            Err(gone) => {
                self.lose(LinkState::Lost, gone.0);
                return Err(PlantError::LinkDown);
            }
        }
        self.tx_seq = seq;
        self.amps.sent(seq, enable);
        self.awaiting = true;
        Ok(())
    }
}

impl SerialPlant {
    /// Takes what the helper thread offers, without waiting: a new link (adopted), or the
    /// port lent for a handshake attempt that failed (the decoder drops the partial frame it
    /// held: the attempt read from the port meanwhile). Polled only with no port or while
    /// resynchronising: the helper thread offers nothing otherwise.
    fn take_offer(&mut self) {
        if self.port.is_some() && !self.resync {
            return;
        }
        match self.links.try_recv() {
            Ok(Offer::Link(link)) => {
                self.offered.store(false, Ordering::Release);
                self.adopt(link);
            }
            Ok(Offer::Back(port)) => {
                self.dec.reset();
                self.port = Some(port);
            }
            Err(_) => {}
        }
    }

    /// Reads what is waiting into `rx`, without blocking: how many bytes, or `None` with no
    /// port or when the port failed (then given up, the link `Lost`).
    fn read_waiting(&mut self) -> Option<usize> {
        let port = self.port.as_mut()?;
        match port.read(&mut self.rx) {
            Ok(n) => Some(n),
            Err(gone) => {
                self.lose(LinkState::Lost, gone.0);
                None
            }
        }
    }

    /// Decodes everything waiting and returns the newest sensor frame taken ([`Self::take`]),
    /// if any. Reads until the port has less than a full buffer, so that a backlog is
    /// consumed in one cycle and the reading is the newest frame, not the oldest waiting.
    /// `LinkDown` with no port or when it fails (the decoder's counters are then left for a
    /// later read to publish).
    fn receive(&mut self) -> Result<Option<Sensor>, PlantError> {
        let mut newest = None;
        loop {
            let Some(n) = self.read_waiting() else {
                return Err(PlantError::LinkDown);
            };
            for i in 0..n {
                match self.dec.push(self.rx[i]) {
                    Some(Ok(Message::Sensor(s))) => self.take(s, &mut newest),
                    // An Info (a device that restarted its handshake by itself) or any
                    // other valid frame a device does not send mid-session: ignored, counted.
                    Some(Ok(_)) => add(&self.shared.counters.unexpected, 1),
                    _ => {}
                }
            }
            if n < self.rx.len() {
                break;
            }
        }
        self.publish_decoder_counters();
        Ok(newest)
    }

    /// Publishes what the newest frame reports about the link and the device, whether or
    /// not it is a new measurement: an answer to an older torque frame than the last sent
    /// is late, and the device's receive errors and status are its current ones.
    fn note_report(&self, s: &Sensor) {
        let c = &self.shared.counters;
        if s.ack != self.tx_seq {
            add(&c.late, 1);
        }
        set(&c.device_rx_errors, u64::from(s.rx_errors));
        self.shared.status.store(s.status, Ordering::Relaxed);
    }

    /// Records a device fault for the helper thread's log line (real-time: stores only).
    fn device_fault(&self, bits: u8, e: PlantError) -> PlantError {
        self.shared.fault_status.store(bits, Ordering::Relaxed);
        add(&self.shared.counters.device_faults, 1);
        self.shared.set_state(LinkState::DeviceFault);
        e
    }

    /// Takes the pose of `s` if it is a new measurement, and returns the device time since
    /// the previous one. A frame is a new measurement only if the device sampled after the
    /// last one taken (a repeat of an old sample, counted as `stale_time`, is not motion).
    fn measure(&mut self, s: &Sensor) -> Option<u32> {
        let interval = sample_interval_us(self.t_us, s.t_us);
        if interval.is_some() {
            self.q = self.scale.q(&s.counts);
            self.t_us = s.t_us;
        } else {
            add(&self.shared.counters.stale_time, 1);
        }
        interval
    }

    /// The reading of a new measurement `us` of device time after the previous one: the
    /// link watchdog starts over, and the link is up (again, after a timeout or a device
    /// fault whose bits cleared).
    fn fresh(&mut self, us: u32) -> SensorReading {
        self.stale = 0;
        self.shared.set_state(LinkState::Up);
        SensorReading {
            q: self.q,
            periods: Some(f64::from(us) / self.period_us),
        }
    }

    /// A read after a link timeout (with reconnection on): the port, while held, only
    /// drains and counts its input (`write` sends zero torque, ENABLE clear); it is lent to
    /// the helper thread when that asks, for a handshake attempt.
    fn idle(&mut self) -> Result<SensorReading, PlantError> {
        if self.shared.want_port.load(Ordering::Acquire) {
            if let Some(port) = self.port.take() {
                match self.dead.try_send(ToHelper::Handshake(port)) {
                    Ok(()) => self.shared.want_port.store(false, Ordering::Release),
                    Err(TrySendError::Full(m) | TrySendError::Disconnected(m)) => {
                        let (ToHelper::Handshake(p) | ToHelper::Close(p)) = m;
                        self.port = Some(p);
                    }
                }
            }
        }
        while let Some(n) = self.read_waiting() {
            for i in 0..n {
                let _ = self.dec.push(self.rx[i]);
            }
            if n < self.rx.len() {
                break;
            }
        }
        self.publish_decoder_counters();
        Err(PlantError::LinkDown)
    }

    /// The previous reading again: nothing new was measured.
    fn again(&self) -> SensorReading {
        SensorReading {
            q: self.q,
            periods: Some(0.0),
        }
    }

    /// A read that brought no new measurement: one more stale cycle if an answer was due,
    /// and the link watchdog's expiry after `timeout_periods` of them in a row.
    fn nothing_new(&mut self, awaiting: bool) -> Result<SensorReading, PlantError> {
        if !awaiting {
            return Ok(self.again());
        }
        let c = &self.shared.counters;
        add(&c.stale_cycles, 1);
        self.stale += 1;
        if self.stale < self.timeout_periods {
            return Ok(self.again());
        }
        if self.stale == self.timeout_periods {
            add(&c.timeouts, 1);
        }
        if self.reconnect {
            // Start afresh: the device may have rebooted and wait for a Hello. The port stays
            // open meanwhile, sending zero torque with ENABLE clear.
            self.set_resync(true);
        }
        self.shared.set_state(LinkState::TimedOut);
        Err(PlantError::Timeout)
    }
}

impl Drop for SerialPlant {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Release);
        if let Some(h) = self.helper.take() {
            let _ = h.join();
        }
        tracing::info!(
            "serial link counters at shutdown: {}",
            self.shared.counters.snapshot()
        );
    }
}

#[cfg(test)]
mod tests;
