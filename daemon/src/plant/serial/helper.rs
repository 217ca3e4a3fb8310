//! The serial helper thread (`armd-serial`, normal scheduling): logs every change of the
//! link's state with the counters, closes ports the control thread gave up, and — if
//! `serial.reconnect` — runs the handshake again, off the real-time thread: on the port the
//! control thread still holds after a link timeout (lent for each attempt and given back
//! when it fails), or on a reopened port after the port failed. It hands a new link over
//! through a one-slot channel that the control cycle polls with `try_recv` (no allocation,
//! no lock, no wait). Failed attempts are logged once per distinct reason every
//! [`REPEAT_EVERY`], with how often they failed alike in between.

use super::handshake::{connect, resume, Link, LinkError};
use super::port::PortGone;
use super::stats::{LinkState, Shared};
use super::{Offer, ToHelper};
use armd_config::SerialConfig;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError};
use std::sync::Arc;
use std::time::{Duration, Instant};

const POLL: Duration = Duration::from_millis(20);

/// A reconnection failure that repeats is logged again after this long.
pub const REPEAT_EVERY: Duration = Duration::from_secs(10);

/// Rate-limits the log of failed reconnection attempts: each distinct reason is logged when
/// first seen and then at most once per `every`, with the number of attempts that failed
/// alike since it was last logged.
#[derive(Debug)]
pub struct FailureLog {
    every: Duration,
    /// (reason, when last logged, failures since).
    seen: Vec<(String, Instant, u64)>,
}

impl FailureLog {
    pub fn new(every: Duration) -> Self {
        Self {
            every,
            seen: Vec::new(),
        }
    }

    /// One failed attempt for `reason` at `now`: the line to log, if it is due.
    pub fn note(&mut self, reason: &str, now: Instant) -> Option<String> {
        let Some((_, last, since)) = self.seen.iter_mut().find(|(r, ..)| r == reason) else {
            // A bounded memory of reasons: the oldest goes.
            if self.seen.len() >= 16 {
                self.seen.remove(0);
            }
            self.seen.push((reason.to_owned(), now, 0));
            return Some(format!("serial reconnect failed (retrying): {reason}"));
        };
        if now.saturating_duration_since(*last) < self.every {
            *since += 1;
            return None;
        }
        let repeats = std::mem::take(since);
        *last = now;
        Some(format!(
            "serial reconnect failed (retrying): {reason} (still failing: {} more attempts \
             failed alike since it was last logged)",
            repeats
        ))
    }

    /// A link is back: every reason is new again.
    pub fn clear(&mut self) {
        self.seen.clear();
    }
}

pub struct Helper {
    pub cfg: SerialConfig,
    /// The loop's rate: the device must announce it.
    pub rate_hz: u32,
    pub shared: Arc<Shared>,
    pub stop: Arc<AtomicBool>,
    /// Ports the control thread gave up (closed here: closing a tty may wait) or lends for
    /// a handshake.
    pub dead: Receiver<ToHelper>,
    pub links: SyncSender<Offer>,
    /// Set while a new link waits in `links`, cleared when the control thread takes it.
    pub offered: Arc<AtomicBool>,
}

impl Helper {
    pub fn run(self) {
        let mut last = LinkState::Up;
        let mut device_faults = 0;
        let mut next_try = Instant::now();
        let mut failures = FailureLog::new(REPEAT_EVERY);
        while !self.stop.load(Ordering::Acquire) {
            std::thread::sleep(POLL);
            while let Ok(m) = self.dead.try_recv() {
                match m {
                    ToHelper::Close(port) => drop(port),
                    ToHelper::Handshake(mut port) => {
                        // Torque frames a stalled device did not read would hold the Hello back.
                        port.discard_output();
                        match resume(port, &self.cfg, self.rate_hz) {
                            Ok(link) => self.offer(link, &mut failures),
                            Err((e, port)) => {
                                self.failed(&e, &mut failures);
                                if let Err(TrySendError::Full(m) | TrySendError::Disconnected(m)) =
                                    self.links.try_send(Offer::Back(port))
                                {
                                    drop(m);
                                }
                            }
                        }
                        next_try = Instant::now() + self.interval();
                    }
                }
            }
            let state = self.shared.state();
            // A device fault that cleared before this poll (the fault's zero torque with
            // ENABLE clear ends an amplifier or watchdog fault at once) still gets its line.
            let faults = self.shared.counters.device_faults.load(Ordering::Relaxed);
            if faults != device_faults && state != LinkState::DeviceFault {
                self.log_change(last, LinkState::DeviceFault);
                last = LinkState::DeviceFault;
            }
            device_faults = faults;
            if state != last {
                self.log_change(last, state);
                last = state;
                next_try = Instant::now() + self.interval();
            }
            if !self.cfg.reconnect || self.offered.load(Ordering::Acquire) {
                continue;
            }
            if Instant::now() < next_try {
                continue;
            }
            if self.shared.has_port.load(Ordering::Acquire) {
                // The port held after a link timeout: ask for it (the control thread lends
                // it at its next cycle).
                if self.shared.resync.load(Ordering::Acquire) {
                    self.shared.want_port.store(true, Ordering::Release);
                    next_try = Instant::now() + self.interval();
                }
                continue;
            }
            next_try = Instant::now() + self.interval();
            match connect(&self.cfg, self.rate_hz) {
                Ok(link) => self.offer(link, &mut failures),
                Err(e) => self.failed(&e, &mut failures),
            }
        }
    }

    fn offer(&self, link: Link, failures: &mut FailureLog) {
        tracing::info!(
            "serial link re-established on {} (device id {}, firmware {:#06x}); the daemon \
             stays faulted until `reset`",
            self.cfg.port,
            link.info.device_id,
            link.info.firmware_version
        );
        self.offered.store(true, Ordering::Release);
        if let Err(TrySendError::Full(l) | TrySendError::Disconnected(l)) =
            self.links.try_send(Offer::Link(link))
        {
            drop(l);
            self.offered.store(false, Ordering::Release);
        }
        failures.clear();
    }

    fn failed(&self, e: &LinkError, failures: &mut FailureLog) {
        if let Some(line) = failures.note(&e.to_string(), Instant::now()) {
            tracing::warn!("{line}");
        }
    }

    fn interval(&self) -> Duration {
        Duration::from_secs_f64(self.cfg.reconnect_interval_ms / 1e3)
    }

    fn log_change(&self, from: LinkState, to: LinkState) {
        let c = self.shared.counters.snapshot();
        let port = &self.cfg.port;
        match to {
            LinkState::Up => {
                tracing::info!("serial link on {port} up again (was {from:?}); counters: {c}")
            }
            LinkState::TimedOut => tracing::error!(
                "serial link on {port}: no valid sensor frame with a new measurement for {} \
                 cycles: link fault, zero torque{}; counters: {c}",
                self.cfg.link_timeout_periods,
                if self.cfg.reconnect {
                    " (ENABLE clear, the port kept open), reconnecting"
                } else {
                    " (ENABLE clear)"
                }
            ),
            LinkState::DeviceFault => {
                let bits = self.shared.fault_status.load(Ordering::Relaxed);
                tracing::error!(
                    "serial device on {port} {} (status {}): {}; counters: {c}",
                    device_fault_cause(bits),
                    super::describe_status(bits),
                    device_fault_reaction(bits)
                )
            }
            LinkState::Lost => tracing::error!(
                "serial port {port} failed ({}): link fault, zero torque{}; counters: {c}",
                PortGone(self.shared.errno.load(Ordering::Relaxed)),
                if self.cfg.reconnect {
                    ", reconnecting"
                } else {
                    " (serial.reconnect = false)"
                }
            ),
        }
    }
}

/// What a device-fault status says happened, for the log line.
fn device_fault_cause(bits: u8) -> String {
    use armd_serial_proto::status;
    if bits & status::ESTOP != 0 {
        "reports its hardware e-stop pressed".into()
    } else if bits & status::FAULTS != 0 {
        "reports a fault".into()
    } else {
        format!(
            "does not enable its amplifiers though ENABLE was sent for more than {} frames",
            super::amps::GRACE_FRAMES
        )
    }
}

/// What armd does about it: the fault the loop latches (docs/faults.md).
fn device_fault_reaction(bits: u8) -> &'static str {
    if bits & armd_serial_proto::status::ESTOP != 0 {
        "e-stop latched, zero torque; release it, then `armctl reset`"
    } else {
        "device fault latched, zero torque; `armctl reset` once the device reports no fault"
    }
}
