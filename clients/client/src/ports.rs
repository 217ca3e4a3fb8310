//! Wrappers around the iceoryx2 ports a client uses. Samples are copied out and released at
//! once, so a client never holds more than one of the daemon's borrowed-sample slots.

use crate::{Cause, ConnectError};
use armd_ipc_types::{Diagnostics, Event, Limits, Setpoint, State, TrajectoryPoint};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::{Subscriber, SubscriberCreateError};
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::event::PortFactory as EventService;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubService;
use std::time::{Duration, Instant};

/// State samples a subscriber can hold unread: a second at 1 kHz.
pub(crate) const STATE_BUFFER: usize = 1024;
/// Events a subscriber can hold unread; the daemon raises at most 16 per cycle.
const EVENT_BUFFER: usize = 64;
/// Diagnostics samples a subscriber can hold unread (the most the daemon offers).
const DIAGNOSTICS_BUFFER: usize = 8;
/// Sleep between polls in [`DiagnosticsSubscriber::next`]: diagnostics come at 10 Hz.
const DIAGNOSTICS_POLL: Duration = Duration::from_millis(5);
/// Sleep between polls in [`StateSubscriber::next`]: the default period. Waking faster
/// buys nothing (the daemon publishes once per period) and, in a VM or container with a CPU
/// quota, burns the quota that stalls a vCPU for ~100 ms (docs/testing.md).
const STATE_POLL: Duration = Duration::from_millis(1);

fn subscriber<T: std::fmt::Debug + ZeroCopySend>(
    service: &str,
    svc: &PubSubService<ipc::Service, T, ()>,
    buffer: usize,
) -> Result<Subscriber<ipc::Service, T, ()>, ConnectError> {
    // Asking for more than the service offers is an error, not a clamp.
    let buffer = buffer.clamp(1, svc.static_config().subscriber_max_buffer_size().max(1));
    svc.subscriber_builder()
        .buffer_size(buffer)
        .create()
        .map_err(|e| match e {
            SubscriberCreateError::ExceedsMaxSupportedSubscribers => ConnectError::Full {
                service: service.to_string(),
                what: "subscriber",
            },
            e => ConnectError::Port {
                service: service.to_string(),
                what: "subscriber",
                source: e.into(),
            },
        })
}

/// Copies out every unread sample, oldest first. A receive error (a broken connection to a
/// dead daemon) ends the drain like an empty buffer: the caller notices the silence.
fn drain<T: std::fmt::Debug + ZeroCopySend + Copy>(
    sub: &Subscriber<ipc::Service, T, ()>,
    mut f: impl FnMut(&T),
) -> usize {
    let mut n = 0;
    while let Ok(Some(sample)) = sub.receive() {
        f(sample.payload());
        n += 1;
    }
    n
}

/// The newest unread sample of `sub`, discarding the older ones.
fn latest<T: std::fmt::Debug + ZeroCopySend + Copy>(
    sub: &Subscriber<ipc::Service, T, ()>,
) -> Option<T> {
    let mut last = None;
    drain(sub, |s| last = Some(*s));
    last
}

/// The oldest unread sample of `sub`, polling every `poll` up to `timeout` for one.
fn next<T: std::fmt::Debug + ZeroCopySend + Copy>(
    sub: &Subscriber<ipc::Service, T, ()>,
    timeout: Duration,
    poll: Duration,
) -> Option<T> {
    let deadline = Instant::now() + timeout;
    loop {
        if let Ok(Some(sample)) = sub.receive() {
            return Some(*sample.payload());
        }
        if Instant::now() >= deadline {
            return None;
        }
        std::thread::sleep(poll);
    }
}

/// Subscriber to `<prefix>state`.
pub struct StateSubscriber {
    service: PubSubService<ipc::Service, State, ()>,
    sub: Subscriber<ipc::Service, State, ()>,
    config: Config,
}

impl StateSubscriber {
    pub(crate) fn new(
        name: &ServiceName,
        service: PubSubService<ipc::Service, State, ()>,
        buffer: usize,
        config: &Config,
    ) -> Result<Self, ConnectError> {
        let sub = subscriber(name.as_str(), &service, buffer)?;
        Ok(Self {
            service,
            sub,
            config: config.clone(),
        })
    }

    /// The newest unread sample, discarding the older ones.
    pub fn latest(&self) -> Option<State> {
        latest(&self.sub)
    }

    /// The oldest unread sample, waiting up to `timeout` for one.
    pub fn next(&self, timeout: Duration) -> Option<State> {
        next(&self.sub, timeout, STATE_POLL)
    }

    /// The newest sample, waiting up to `timeout` if none is unread.
    pub fn fresh(&self, timeout: Duration) -> Option<State> {
        let first = self.latest().or_else(|| self.next(timeout))?;
        Some(self.latest().unwrap_or(first))
    }

    /// Calls `f` on every unread sample, oldest first; returns how many there were.
    pub fn drain(&self, f: impl FnMut(&State)) -> usize {
        drain(&self.sub, f)
    }

    /// Whether the daemon's state publisher is still attached: silence with a publisher is
    /// a stalled daemon, without one an exited daemon. Call it on silence, not per sample:
    /// it first removes dead processes' ports, since a killed daemon leaves its publisher
    /// registered (a cleanup iceoryx2 otherwise does only when a node is created).
    pub fn has_publisher(&self) -> bool {
        Node::<ipc::Service>::try_cleanup_dead_nodes(&self.config);
        self.service.dynamic_config().number_of_publishers() > 0
    }

    /// How many samples this subscriber can hold unread before losing the oldest.
    pub fn buffer_size(&self) -> usize {
        self.sub.buffer_size()
    }
}

/// The limits the daemon runs with (its `limits` service): published with history 1 and
/// again with every diagnostics sample, so one arrives within a diagnostics period of
/// connecting. `None` after `timeout` without one.
pub(crate) fn receive_limits(
    name: &ServiceName,
    service: &PubSubService<ipc::Service, Limits, ()>,
    timeout: Duration,
) -> Result<Option<Limits>, ConnectError> {
    let sub = subscriber(name.as_str(), service, 1)?;
    let deadline = Instant::now() + timeout;
    loop {
        let last = latest(&sub);
        if last.is_some() || Instant::now() >= deadline {
            return Ok(last);
        }
        std::thread::sleep(DIAGNOSTICS_POLL);
    }
}

/// Subscriber to `<prefix>diagnostics` (published at `daemon.diagnostics_hz`).
pub struct DiagnosticsSubscriber {
    sub: Subscriber<ipc::Service, Diagnostics, ()>,
}

impl DiagnosticsSubscriber {
    pub(crate) fn new(
        name: &ServiceName,
        service: &PubSubService<ipc::Service, Diagnostics, ()>,
    ) -> Result<Self, ConnectError> {
        let sub = subscriber(name.as_str(), service, DIAGNOSTICS_BUFFER)?;
        Ok(Self { sub })
    }

    /// The newest unread sample, discarding the older ones.
    pub fn latest(&self) -> Option<Diagnostics> {
        latest(&self.sub)
    }

    /// The oldest unread sample, waiting up to `timeout` for one.
    pub fn next(&self, timeout: Duration) -> Option<Diagnostics> {
        next(&self.sub, timeout, DIAGNOSTICS_POLL)
    }
}

/// Failure to publish a setpoint or trajectory point: the transport's error.
#[derive(Debug, thiserror::Error)]
#[error("cannot publish: {0}")]
pub struct PublishError(#[source] pub Cause);

/// Publisher on `<prefix>setpoint`.
pub type SetpointPublisher = SamplePublisher<Setpoint>;
/// Publisher on `<prefix>trajectory`.
pub type TrajectoryPublisher = SamplePublisher<TrajectoryPoint>;

/// A publisher of one of the services the daemon subscribes to.
pub struct SamplePublisher<T: std::fmt::Debug + ZeroCopySend + 'static> {
    publisher: Publisher<ipc::Service, T, ()>,
    service: PubSubService<ipc::Service, T, ()>,
}

impl<T: std::fmt::Debug + ZeroCopySend + Copy + 'static> SamplePublisher<T> {
    pub(crate) fn new(
        name: &ServiceName,
        service: PubSubService<ipc::Service, T, ()>,
    ) -> Result<Self, ConnectError> {
        let publisher = service.publisher_builder().create().map_err(|e| {
            use iceoryx2::port::publisher::PublisherCreateError as E;
            match e {
                E::ExceedsMaxSupportedPublishers => ConnectError::Full {
                    service: name.to_string(),
                    what: "publisher",
                },
                e => ConnectError::Port {
                    service: name.to_string(),
                    what: "publisher",
                    source: e.into(),
                },
            }
        })?;
        Ok(Self { publisher, service })
    }

    /// Publishes one sample (a copy); the daemon takes it within a cycle.
    pub fn send(&self, sp: T) -> Result<(), PublishError> {
        self.publisher
            .send_copy(sp)
            .map(|_| ())
            .map_err(|e| PublishError(e.into()))
    }

    /// Whether the daemon's subscriber is attached.
    pub fn has_subscriber(&self) -> bool {
        self.service.dynamic_config().number_of_subscribers() > 0
    }
}

/// Subscriber to `<prefix>events`, woken by the event service of the same name.
pub struct EventSubscriber {
    sub: Subscriber<ipc::Service, Event, ()>,
    listener: Listener<ipc::Service>,
}

impl EventSubscriber {
    pub(crate) fn new(
        name: &ServiceName,
        samples: PubSubService<ipc::Service, Event, ()>,
        wakeups: EventService<ipc::Service>,
    ) -> Result<Self, ConnectError> {
        let sub = subscriber(name.as_str(), &samples, EVENT_BUFFER)?;
        let listener = wakeups.listener_builder().create().map_err(|e| {
            use iceoryx2::port::listener::ListenerCreateError as E;
            match e {
                E::ExceedsMaxSupportedListeners => ConnectError::Full {
                    service: name.to_string(),
                    what: "listener",
                },
                e => ConnectError::Port {
                    service: name.to_string(),
                    what: "listener",
                    source: e.into(),
                },
            }
        })?;
        Ok(Self { sub, listener })
    }

    /// The unread events, oldest first, sleeping up to `timeout` until there is one; empty
    /// on timeout.
    pub fn wait(&self, timeout: Duration) -> Vec<Event> {
        let deadline = Instant::now() + timeout;
        let mut events = Vec::new();
        loop {
            // Notifications are consumed before the samples are read, so one still pending
            // after the read belongs to a sample sent since: waiting on it never misses one.
            let _ = self.listener.try_wait_all(|_| {});
            drain(&self.sub, |e| events.push(*e));
            let now = Instant::now();
            if !events.is_empty() || now >= deadline {
                return events;
            }
            if self.listener.timed_wait_one(deadline - now).is_err() {
                // A broken listener would return at once: sleep instead of spinning.
                std::thread::sleep(Duration::from_millis(1).min(deadline - now));
            }
        }
    }
}
