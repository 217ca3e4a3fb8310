//! Counters of the link, shared lock-free between the control thread (which updates them
//! with relaxed atomic stores, allocation-free) and the serial helper thread (which logs
//! them on every link fault and at shutdown). The loop also publishes them in
//! `Diagnostics.link` at the diagnostics rate.

use std::fmt;
use std::sync::atomic::{AtomicBool, AtomicI32, AtomicU64, AtomicU8, Ordering::Relaxed};

/// Where the link stands, as seen by the control thread.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum LinkState {
    /// Measurements arrive.
    Up = 0,
    /// No new measurement for `link_timeout_periods` cycles.
    TimedOut = 1,
    /// The device reports a fault status bit (amplifier, e-stop, its watchdog).
    DeviceFault = 2,
    /// The port failed (unplugged, closed by the device).
    Lost = 3,
}

impl LinkState {
    fn from_u8(v: u8) -> Self {
        match v {
            0 => LinkState::Up,
            1 => LinkState::TimedOut,
            2 => LinkState::DeviceFault,
            _ => LinkState::Lost,
        }
    }
}

macro_rules! counters {
    ($($name:ident: $doc:literal),* $(,)?) => {
        /// Live counters (atomics).
        #[derive(Debug, Default)]
        pub struct Counters { $(#[doc = $doc] pub $name: AtomicU64,)* }
        /// A copy of the counters at one instant.
        #[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
        pub struct Snapshot { $(#[doc = $doc] pub $name: u64,)* }
        impl Counters {
            /// The counters now.
            pub fn snapshot(&self) -> Snapshot {
                Snapshot { $($name: self.$name.load(Relaxed),)* }
            }
        }
        impl fmt::Display for Snapshot {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                let mut sep = "";
                $( write!(f, "{sep}{}={}", stringify!($name), self.$name)?; sep = " "; )*
                Ok(())
            }
        }
    };
}

counters! {
    sensor_frames: "Valid sensor frames received.",
    crc_errors: "Frames rejected for a bad CRC.",
    framing_errors: "Frames rejected for bad COBS, too short or too long.",
    malformed: "Frames with a good CRC but an unknown type or wrong length.",
    seq_gaps: "Sensor frames missing by sequence number (lost on the way).",
    stale_seq: "Sensor frames whose seq is not newer than the newest taken (a repeat or an older frame): ignored.",
    superseded: "Valid sensor frames that arrived in one read with a newer one (a burst): counted as received, but only the newest is the cycle's reading.",
    unexpected: "Valid frames of another type than Sensor mid-session (an unsolicited Info): ignored.",
    late: "Sensor frames that answered an older torque frame than the last one sent.",
    stale_time: "Sensor frames whose sample time did not advance (the same measurement again, or an older one): taken for their status only.",
    stale_cycles: "Cycles after a torque frame that brought no new measurement.",
    torque_frames: "Torque frames written whole.",
    tx_dropped: "Torque frames not written (or partly): the output buffer was full.",
    device_rx_errors: "Torque frames the device rejected, as it last reported (wrapping u16).",
    timeouts: "Link watchdog expiries.",
    device_faults: "Device faults raised: a fault status bit, or amplifiers that did not follow ENABLE.",
    reconnects: "Links re-established after a loss.",
}

/// Shared between the control thread and the helper thread.
#[derive(Debug, Default)]
pub struct Shared {
    /// The link's counters.
    pub counters: Counters,
    state: AtomicU8,
    /// The errno of the last port failure (0: end of file).
    pub errno: AtomicI32,
    /// The device status byte of the last sensor frame.
    pub status: AtomicU8,
    /// The status byte of the last device fault raised (`Counters::device_faults` counts
    /// them), so that the helper thread logs a fault that cleared before it looked.
    pub fault_status: AtomicU8,
    /// The control thread holds an open port (false after a loss, until a new link).
    pub has_port: AtomicBool,
    /// The port is held after a link timeout and needs a new handshake (set by the control
    /// thread).
    pub resync: AtomicBool,
    /// The helper thread asks for that port, to lend it for a handshake attempt.
    pub want_port: AtomicBool,
}

impl Shared {
    /// Where the link stands.
    pub fn state(&self) -> LinkState {
        LinkState::from_u8(self.state.load(Relaxed))
    }

    /// Sets where the link stands (the control thread).
    pub fn set_state(&self, s: LinkState) {
        self.state.store(s as u8, Relaxed);
    }
}

/// Real-time: `counter += n`.
pub fn add(counter: &AtomicU64, n: u64) {
    counter.fetch_add(n, Relaxed);
}

/// Real-time: `counter = v`.
pub fn set(counter: &AtomicU64, v: u64) {
    counter.store(v, Relaxed);
}
