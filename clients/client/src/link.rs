//! What a client needs of a daemon, whatever carries it: iceoryx2 on this machine
//! ([`Connection`]) or Zenoh through `arm-zenoh` (the `armd-remote` crate). The commands of
//! `armctl` and the streaming of `arm-traj` are written against these traits once, so the
//! remote path prints what the local one prints.

use crate::{
    ConnectError, Connection, DiagnosticsSubscriber, EventSubscriber, PublishError, RequestError,
    StateSubscriber, TrajectoryPublisher,
};
use armd_ipc_types::{Command, Diagnostics, Event, Reply, State, TrajectoryPoint};
use std::time::Duration;

/// The daemon's state stream.
pub trait StateFeed {
    /// The newest unread sample, discarding the older ones.
    fn latest(&self) -> Option<State>;
    /// The oldest unread sample, waiting up to `timeout` for one.
    fn next(&self, timeout: Duration) -> Option<State>;
    /// Calls `f` on every unread sample, oldest first; returns how many there were.
    fn drain(&self, f: &mut dyn FnMut(&State)) -> usize;
    /// Whether anything still publishes: silence with a publisher is a stalled daemon,
    /// without one an exited daemon (or bridge). Call it on silence, not per sample.
    fn has_publisher(&self) -> bool;

    /// The newest sample, waiting up to `timeout` if none is unread.
    fn fresh(&self, timeout: Duration) -> Option<State> {
        let first = self.latest().or_else(|| self.next(timeout))?;
        Some(self.latest().unwrap_or(first))
    }
}

/// The daemon's diagnostics (published at `daemon.diagnostics_hz`).
pub trait DiagnosticsFeed {
    /// The newest unread sample.
    fn latest(&self) -> Option<Diagnostics>;
    /// The next sample, waiting up to `timeout`.
    fn next(&self, timeout: Duration) -> Option<Diagnostics>;
}

/// The daemon's events.
pub trait EventFeed {
    /// The unread events, oldest first, waiting up to `timeout` until there is one.
    fn wait(&self, timeout: Duration) -> Vec<Event>;
}

/// Where trajectory points go (the daemon buffers them only from the control holder).
pub trait PointSink {
    /// Sends one point.
    fn send(&self, point: TrajectoryPoint) -> Result<(), PublishError>;
    /// Whether the daemon (or the bridge to it) is there to take them.
    fn has_subscriber(&self) -> bool;
}

/// One daemon, as a client sees it.
pub trait Link {
    /// Where the daemon is, for messages: "prefix `armd/`", "robot `arm1` via tcp/…".
    fn place(&self) -> String;
    /// Sends `cmd` and waits up to `timeout` for the reply.
    fn request(&self, cmd: Command, timeout: Duration) -> Result<Reply, RequestError>;
    /// A state subscriber holding up to `buffer` unread samples.
    fn states(&self, buffer: usize) -> Result<Box<dyn StateFeed>, ConnectError>;
    /// A diagnostics subscriber.
    fn diagnostics(&self) -> Result<Box<dyn DiagnosticsFeed>, ConnectError>;
    /// An event subscriber.
    fn events(&self) -> Result<Box<dyn EventFeed>, ConnectError>;
    /// A trajectory point publisher.
    fn trajectory(&self) -> Result<Box<dyn PointSink>, ConnectError>;
    /// The limits the daemon runs with; `None` where this link does not carry them (the
    /// network bridge does not, yet).
    fn limits(&self, _timeout: Duration) -> Result<Option<armd_ipc_types::Limits>, ConnectError> {
        Ok(None)
    }
}

impl StateFeed for StateSubscriber {
    fn latest(&self) -> Option<State> {
        StateSubscriber::latest(self)
    }
    fn next(&self, timeout: Duration) -> Option<State> {
        StateSubscriber::next(self, timeout)
    }
    fn drain(&self, f: &mut dyn FnMut(&State)) -> usize {
        StateSubscriber::drain(self, f)
    }
    fn has_publisher(&self) -> bool {
        StateSubscriber::has_publisher(self)
    }
}

impl DiagnosticsFeed for DiagnosticsSubscriber {
    fn latest(&self) -> Option<Diagnostics> {
        DiagnosticsSubscriber::latest(self)
    }
    fn next(&self, timeout: Duration) -> Option<Diagnostics> {
        DiagnosticsSubscriber::next(self, timeout)
    }
}

impl EventFeed for EventSubscriber {
    fn wait(&self, timeout: Duration) -> Vec<Event> {
        EventSubscriber::wait(self, timeout)
    }
}

impl PointSink for TrajectoryPublisher {
    fn send(&self, point: TrajectoryPoint) -> Result<(), PublishError> {
        TrajectoryPublisher::send(self, point)
    }
    fn has_subscriber(&self) -> bool {
        TrajectoryPublisher::has_subscriber(self)
    }
}

impl Link for Connection {
    fn place(&self) -> String {
        format!("prefix `{}`", self.prefix())
    }
    fn request(&self, cmd: Command, timeout: Duration) -> Result<Reply, RequestError> {
        Connection::request(self, cmd, timeout)
    }
    fn states(&self, buffer: usize) -> Result<Box<dyn StateFeed>, ConnectError> {
        Ok(Box::new(self.state_subscriber_with_buffer(buffer)?))
    }
    fn diagnostics(&self) -> Result<Box<dyn DiagnosticsFeed>, ConnectError> {
        Ok(Box::new(self.diagnostics_subscriber()?))
    }
    fn events(&self) -> Result<Box<dyn EventFeed>, ConnectError> {
        Ok(Box::new(self.event_subscriber()?))
    }
    fn trajectory(&self) -> Result<Box<dyn PointSink>, ConnectError> {
        Ok(Box::new(self.trajectory_publisher()?))
    }
    fn limits(&self, timeout: Duration) -> Result<Option<armd_ipc_types::Limits>, ConnectError> {
        Connection::limits(self, timeout)
    }
}
