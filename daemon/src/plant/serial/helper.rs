//! The serial helper thread (`armd-serial`, normal scheduling): logs every change of the
//! link's state with the counters, closes ports the control thread gave up, and — if
//! `serial.reconnect` — reopens the port and runs the handshake again, off the real-time
//! thread. It hands a new link over through a one-slot channel that the control cycle polls
//! with `try_recv` (no allocation, no lock, no wait).

use super::handshake::{connect, Link};
use super::port::{Port, PortGone};
use super::stats::{LinkState, Shared};
use armd_config::SerialConfig;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError};
use std::sync::Arc;
use std::time::{Duration, Instant};

const POLL: Duration = Duration::from_millis(20);

pub struct Helper {
    pub cfg: SerialConfig,
    pub shared: Arc<Shared>,
    pub stop: Arc<AtomicBool>,
    /// Ports the control thread dropped: closed here (closing a tty may wait).
    pub dead: Receiver<Port>,
    pub links: SyncSender<Link>,
    /// Set while a new link waits in `links`, cleared when the control thread takes it.
    pub offered: Arc<AtomicBool>,
}

impl Helper {
    pub fn run(self) {
        let mut last = LinkState::Up;
        let mut next_try = Instant::now();
        let mut last_error = String::new();
        while !self.stop.load(Ordering::Acquire) {
            std::thread::sleep(POLL);
            while let Ok(port) = self.dead.try_recv() {
                drop(port);
            }
            let state = self.shared.state();
            if state != last {
                self.log_change(last, state);
                last = state;
                next_try = Instant::now() + self.interval();
            }
            let closed = !self.shared.has_port.load(Ordering::Acquire);
            if !closed || !self.cfg.reconnect || self.offered.load(Ordering::Acquire) {
                continue;
            }
            if Instant::now() < next_try {
                continue;
            }
            next_try = Instant::now() + self.interval();
            match connect(&self.cfg) {
                Ok(link) => {
                    tracing::info!(
                        "serial link re-established on {} (device id {}, firmware {:#06x}); \
                         the daemon stays faulted until `reset`",
                        self.cfg.port,
                        link.info.device_id,
                        link.info.firmware_version
                    );
                    self.offered.store(true, Ordering::Release);
                    if let Err(TrySendError::Full(l) | TrySendError::Disconnected(l)) =
                        self.links.try_send(link)
                    {
                        drop(l);
                        self.offered.store(false, Ordering::Release);
                    }
                    last_error.clear();
                }
                Err(e) => {
                    // Once per distinct reason, not every attempt.
                    let msg = e.to_string();
                    if msg != last_error {
                        tracing::warn!("serial reconnect failed (retrying): {msg}");
                        last_error = msg;
                    }
                }
            }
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
                    ", reconnecting"
                } else {
                    ""
                }
            ),
            LinkState::DeviceFault => tracing::error!(
                "serial device on {port} reports a fault (status {}): link fault, zero torque; \
                 counters: {c}",
                super::describe_status(self.shared.status.load(Ordering::Relaxed))
            ),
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
