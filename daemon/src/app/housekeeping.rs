//! The non-real-time side of the process: watchdog pings that follow the loop's progress,
//! event logging, and waiting for shutdown.

use super::control_thread::ControlThread;
use crate::rt::{Notifier, ShutdownFlag};
use armd_config::Config;
use armd_ipc_types::{service, Event, EventKind, Mode, SetpointRejection};
use iceoryx2::prelude::*;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

/// How often the housekeeping thread looks at the loop.
const POLL: Duration = Duration::from_millis(20);

/// Runs until shutdown is requested or the control thread ends.
pub fn run(cfg: &Config, notifier: &Notifier, shutdown: &ShutdownFlag, control: &ControlThread) {
    let events = EventLog::open(&cfg.daemon.service_prefix);
    let interval = notifier.watchdog_interval();
    let mut last_beat = control.heartbeat.load(Ordering::Acquire);
    let mut last_ping = Instant::now();
    while !shutdown.requested() && !control.is_finished() {
        std::thread::sleep(POLL);
        if let Some(log) = &events {
            log.drain();
        }
        let Some(interval) = interval else { continue };
        if last_ping.elapsed() < interval {
            continue;
        }
        // Ping only if the loop made progress since the last ping: a stuck loop stops the
        // pings and systemd restarts the daemon.
        let beat = control.heartbeat.load(Ordering::Acquire);
        if beat != last_beat {
            notifier.watchdog();
            last_beat = beat;
            last_ping = Instant::now();
        }
    }
    if shutdown.requested() {
        tracing::info!("shutdown requested: torque to zero, stopping");
    }
}

/// Logs the daemon's own events (mode changes, faults) from outside the real-time thread.
struct EventLog {
    // Port before node: fields drop in order, and the node must outlive its ports.
    sub: iceoryx2::port::subscriber::Subscriber<ipc::Service, Event, ()>,
    _node: Node<ipc::Service>,
}

impl EventLog {
    fn open(prefix: &str) -> Option<Self> {
        let node = NodeBuilder::new()
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .ok()?;
        let name = ServiceName::new(&service::name(prefix, service::EVENTS)).ok()?;
        let svc = node
            .service_builder(&name)
            .publish_subscribe::<Event>()
            .open()
            .ok()?;
        let sub = svc.subscriber_builder().create().ok()?;
        Some(Self { _node: node, sub })
    }

    fn drain(&self) {
        while let Ok(Some(s)) = self.sub.receive() {
            let e = s.payload();
            let kind = EventKind::from_code(e.kind).map_or("unknown", |k| k.text());
            let mode = Mode::from_code(e.mode).map_or("unknown", |m| m.text());
            if e.kind == EventKind::SetpointRejected.code() {
                let why = SetpointRejection::from_code(e.detail).map_or("unknown", |r| r.text());
                tracing::warn!("{kind}: {why}; mode {mode}");
            } else if e.kind == EventKind::Fault.code() {
                tracing::warn!(
                    faults = format_args!("{:#x}", e.faults),
                    "{kind}; mode {mode}"
                );
            } else {
                tracing::info!(detail = e.detail, "{kind}; mode {mode}");
            }
        }
    }
}
