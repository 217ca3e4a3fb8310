//! Client side of armd's iceoryx2 services.
//!
//! [`Connection::connect`] opens the daemon's command service under a prefix; the other
//! services are opened only when a port on them is asked for, so that a process that only
//! watches the state does not occupy slots on services it never uses.
//!
//! Clients only ever `open()` services: if armd is not running they fail with
//! [`ConnectError::NoDaemon`] instead of creating an empty service that nobody serves.
//!
//! iceoryx2's ports (`ipc::Service`) are not `Send`, so neither are [`Connection`] and the
//! port wrappers: keep each client on one thread.

#![deny(missing_docs)]

mod access;
pub mod args;
pub mod clock;
mod commands;
pub mod control;
pub mod exit;
mod link;
pub mod out;
mod ports;

#[cfg(test)]
mod tests;

pub use commands::*;
pub use link::{DiagnosticsFeed, EventFeed, Link, PointSink, StateFeed};
pub use ports::{
    DiagnosticsSubscriber, EventSubscriber, PublishError, SamplePublisher, SetpointPublisher,
    StateSubscriber, TrajectoryPublisher,
};

use armd_ipc_types::{self as ipc_types, service, Command, Reply, PROTOCOL_VERSION};
use iceoryx2::port::client::Client;
use iceoryx2::prelude::*;
use iceoryx2::service::builder::event::EventOpenError;
use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenError;
use iceoryx2::service::builder::request_response::RequestResponseOpenError;
use iceoryx2::service::port_factory::request_response::PortFactory as RequestResponseService;
use std::cell::OnceCell;
use std::time::{Duration, Instant};

/// How long [`Connection::request`] sleeps between polls for the reply: the daemon answers
/// once per control cycle (1 ms), so a fraction of that keeps the added latency small
/// without spinning a core.
const REPLY_POLL: Duration = Duration::from_micros(200);

/// The service prefix to use when none is given: `$ARMD_PREFIX`, else `arm/`.
pub fn default_prefix() -> String {
    match std::env::var("ARMD_PREFIX") {
        Ok(p) if !p.is_empty() => p,
        _ => ipc_types::DEFAULT_SERVICE_PREFIX.to_string(),
    }
}

/// The error of the transport underneath (iceoryx2's, or Zenoh's on the network path), kept
/// as the source of a [`ConnectError`], [`RequestError`] or [`PublishError`] whose text
/// includes it.
pub type Cause = Box<dyn std::error::Error + Send + Sync + 'static>;

/// Failure to reach the daemon or to open one of its services or ports.
#[derive(Debug, thiserror::Error)]
pub enum ConnectError {
    /// No daemon serves the prefix (its command service is missing or has no server).
    #[error("no armd is running on prefix `{prefix}` (start it with `armd`, or pass --prefix)")]
    NoDaemon {
        /// The service prefix.
        prefix: String,
    },
    /// A node or service name iceoryx2 does not accept.
    #[error("`{name}` is not a valid iceoryx2 {what} name")]
    InvalidName {
        /// "node" or "service".
        what: &'static str,
        /// The name.
        name: String,
    },
    /// iceoryx2 could not create this client's node.
    #[error("cannot create the iceoryx2 node: {0}")]
    Node(#[source] Cause),
    #[error(
        "cannot use iceoryx2's directory {root}: it belongs to {owner} and this client runs as \
         {me}. armd's services are open only to the daemon's user: run the client as {owner} \
         (e.g. `sudo -u {owner} armctl status`)"
    )]
    /// iceoryx2's directory belongs to another user (the daemon's).
    OtherUser {
        /// iceoryx2's root directory.
        root: String,
        /// The user it belongs to (the daemon's).
        owner: String,
        /// The user this client runs as.
        me: String,
    },
    #[error(
        "service `{service}` does not match this client ({source}): armd and this client are \
         probably from different versions"
    )]
    /// The service exists with other types or settings than this client's.
    Incompatible {
        /// The service's name.
        service: String,
        /// iceoryx2's reason.
        #[source]
        source: Cause,
    },
    #[error(
        "no permission to open `{service}`: armd runs as another user (run the client as the \
         daemon's user)"
    )]
    /// The service belongs to another user.
    Permission {
        /// The service's name.
        service: String,
    },
    /// The service admits no more nodes or ports of this kind.
    #[error("service `{service}` has no room for another {what} (too many clients are attached)")]
    Full {
        /// The service's name.
        service: String,
        /// "process", "subscriber", "publisher" or "listener".
        what: &'static str,
    },
    /// The service cannot be opened for another reason.
    #[error("cannot open service `{service}`: {source}")]
    Open {
        /// The service's name.
        service: String,
        /// iceoryx2's reason.
        #[source]
        source: Cause,
    },
    /// The network path (`armd-remote`): no session, no bridge, a refused declaration.
    #[error("{0}")]
    Remote(String),
    /// The network path's configuration (`armd-remote`): a file that cannot be read, a value
    /// Zenoh refuses, a secret others can read. Bad input: the clients exit 2.
    #[error("{0}")]
    RemoteConfig(String),
    /// A port on an opened service cannot be created.
    #[error("cannot create a {what} on `{service}`: {source}")]
    Port {
        /// The service's name.
        service: String,
        /// The kind of port.
        what: &'static str,
        /// iceoryx2's reason.
        #[source]
        source: Cause,
    },
}

/// Failure of [`Connection::request`].
#[derive(Debug, thiserror::Error)]
pub enum RequestError {
    /// No reply within the timeout.
    #[error("no reply to `{command}` within {} ms (is armd stalled?)", .timeout.as_millis())]
    Timeout {
        /// The command's name.
        command: String,
        /// How long this client waited.
        timeout: Duration,
    },
    /// The daemon speaks another IPC protocol version.
    #[error("armd speaks IPC protocol version {daemon}, this client version {client}: update one of them")]
    ProtocolMismatch {
        /// The daemon's version.
        daemon: u32,
        /// This client's ([`PROTOCOL_VERSION`]).
        client: u32,
    },
    /// The command service has no server: the daemon has exited.
    #[error("armd on prefix `{prefix}` is not serving commands (it has exited?)")]
    NoServer {
        /// The service prefix.
        prefix: String,
    },
    /// The daemon took the request and let it go unanswered.
    #[error("armd dropped `{command}` without replying")]
    Unanswered {
        /// The command's name.
        command: String,
    },
    /// The command client port cannot be created.
    #[error("cannot create a command client on `{service}`: {source}")]
    Port {
        /// The service's name.
        service: String,
        /// iceoryx2's reason.
        #[source]
        source: Cause,
    },
    /// The request cannot be sent.
    #[error("cannot send `{command}`: {source}")]
    Send {
        /// The command's name.
        command: String,
        /// The transport's reason.
        #[source]
        source: Cause,
    },
    /// The reply cannot be received (or decoded, on the network path).
    #[error("cannot receive the reply to `{command}`: {source}")]
    Receive {
        /// The command's name.
        command: String,
        /// The transport's reason.
        #[source]
        source: Cause,
    },
    /// The network path (`armd-remote`): no bridge answered, the reply was not armd's.
    #[error("{0}")]
    Remote(String),
}

type CommandService = RequestResponseService<ipc::Service, Command, (), Reply, ()>;
type CommandClient = Client<ipc::Service, Command, (), Reply, ()>;

/// A client's handle on one daemon: an iceoryx2 node plus the daemon's command service.
///
/// Fields drop in declaration order: the node last, after the ports and service that were
/// made from it, as in the daemon's `Services` (tests/tests/iceoryx_resources.rs checks
/// that a client leaves nothing behind in iceoryx2's directory).
pub struct Connection {
    prefix: String,
    client_name: String,
    /// Created on the first request: a watcher never sends one, and client ports are a
    /// limited resource of the service.
    client: OnceCell<CommandClient>,
    command: CommandService,
    node: Node<ipc::Service>,
}

impl std::fmt::Debug for Connection {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Connection")
            .field("prefix", &self.prefix)
            .field("client_name", &self.client_name)
            .finish_non_exhaustive()
    }
}

impl Drop for Connection {
    /// Runs before the fields drop: the node's drop cleans up dead nodes, which hangs on a
    /// torn shared-memory file (see `remove_torn_shared_memory`).
    fn drop(&mut self) {
        ipc_types::remove_torn_shared_memory();
    }
}

impl Connection {
    /// Opens the daemon's command service under `prefix`; `client_name` names the iceoryx2
    /// node and is sent with every command (for `take-control` and the daemon's logs).
    pub fn connect(prefix: &str, client_name: &str) -> Result<Self, ConnectError> {
        let node_name = NodeName::new(client_name).map_err(|_| ConnectError::InvalidName {
            what: "node",
            name: client_name.to_string(),
        })?;
        // Creating a node cleans up dead ones, which hangs on a torn file (see the function).
        ipc_types::remove_torn_shared_memory();
        // The clients' own signal handling: iceoryx2 must not swallow Ctrl-C.
        let node = NodeBuilder::new()
            .name(&node_name)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(access::explain)?;
        let name = service_name(prefix, service::COMMAND)?;
        let command = node
            .service_builder(&name)
            .request_response::<Command, Reply>()
            .open()
            .map_err(|e| open_error(prefix, &name, classify_request_response(e)))?;
        // A service outlives the daemon while any client still holds it open: without a
        // server it is a leftover, not a daemon.
        if command.dynamic_config().number_of_servers() == 0 {
            return Err(ConnectError::NoDaemon {
                prefix: prefix.to_string(),
            });
        }
        Ok(Self {
            node,
            prefix: prefix.to_string(),
            client_name: client_name.to_string(),
            command,
            client: OnceCell::new(),
        })
    }

    /// The service prefix this connection opened.
    pub fn prefix(&self) -> &str {
        &self.prefix
    }

    /// The name this client registers under (its node, and the holder name others see).
    pub fn client_name(&self) -> &str {
        &self.client_name
    }

    /// Sends `cmd` (with this client's protocol version, pid and name filled in) and waits
    /// up to `timeout` for the reply. A refusal is still `Ok`: see [`check`].
    pub fn request(&self, mut cmd: Command, timeout: Duration) -> Result<Reply, RequestError> {
        cmd.protocol_version = PROTOCOL_VERSION;
        cmd.pid = std::process::id();
        cmd.name = ipc_types::text(&self.client_name);
        let command = command_text(cmd.code);
        let client = self.client()?;
        let pending = client.send_copy(cmd).map_err(|e| RequestError::Send {
            command: command.clone(),
            source: e.into(),
        })?;
        if pending.number_of_server_connections() == 0 {
            return Err(RequestError::NoServer {
                prefix: self.prefix.clone(),
            });
        }
        let receive = || {
            pending
                .receive()
                .map(|r| r.map(|r| *r.payload()))
                .map_err(|e| RequestError::Receive {
                    command: command.clone(),
                    source: e.into(),
                })
        };
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(reply) = receive()? {
                return check_protocol(reply);
            }
            if !pending.is_connected() {
                // The reply may have landed between the receive and the check.
                return match receive()? {
                    Some(reply) => check_protocol(reply),
                    None => Err(RequestError::Unanswered { command }),
                };
            }
            if Instant::now() >= deadline {
                return Err(RequestError::Timeout { command, timeout });
            }
            std::thread::sleep(REPLY_POLL);
        }
    }

    /// A subscriber to the state, with the largest buffer the daemon offers (up to 1024
    /// samples; armd offers 256), so that a recorder does not lose samples.
    pub fn state_subscriber(&self) -> Result<StateSubscriber, ConnectError> {
        self.state_subscriber_with_buffer(ports::STATE_BUFFER)
    }

    /// A subscriber to the state holding up to `buffer` unread samples (clamped to what the
    /// daemon offers, and at least 1).
    pub fn state_subscriber_with_buffer(
        &self,
        buffer: usize,
    ) -> Result<StateSubscriber, ConnectError> {
        let name = self.service_name(service::STATE)?;
        let svc = self
            .node
            .service_builder(&name)
            .publish_subscribe::<ipc_types::State>()
            .open()
            .map_err(|e| open_error(&self.prefix, &name, classify_pubsub(e)))?;
        StateSubscriber::new(&name, svc, buffer, self.node.config())
    }

    /// A publisher of setpoints (the daemon accepts them only from the control holder).
    pub fn setpoint_publisher(&self) -> Result<SetpointPublisher, ConnectError> {
        let name = self.service_name(service::SETPOINT)?;
        let svc = self
            .node
            .service_builder(&name)
            .publish_subscribe::<ipc_types::Setpoint>()
            .open()
            .map_err(|e| open_error(&self.prefix, &name, classify_pubsub(e)))?;
        SetpointPublisher::new(&name, svc)
    }

    /// A publisher of trajectory points (the daemon buffers them only from the control
    /// holder).
    pub fn trajectory_publisher(&self) -> Result<TrajectoryPublisher, ConnectError> {
        let name = self.service_name(service::TRAJECTORY)?;
        let svc = self
            .node
            .service_builder(&name)
            .publish_subscribe::<ipc_types::TrajectoryPoint>()
            .open()
            .map_err(|e| open_error(&self.prefix, &name, classify_pubsub(e)))?;
        TrajectoryPublisher::new(&name, svc)
    }

    /// A subscriber to the daemon's events, woken by the event service of the same name.
    pub fn event_subscriber(&self) -> Result<EventSubscriber, ConnectError> {
        let name = self.service_name(service::EVENTS)?;
        let samples = self
            .node
            .service_builder(&name)
            .publish_subscribe::<ipc_types::Event>()
            .open()
            .map_err(|e| open_error(&self.prefix, &name, classify_pubsub(e)))?;
        let wakeups = self
            .node
            .service_builder(&name)
            .event()
            .open()
            .map_err(|e| open_error(&self.prefix, &name, classify_event(e)))?;
        EventSubscriber::new(&name, samples, wakeups)
    }

    /// A subscriber to the daemon's diagnostics (counters and timing histograms).
    pub fn diagnostics_subscriber(&self) -> Result<DiagnosticsSubscriber, ConnectError> {
        let name = self.service_name(service::DIAGNOSTICS)?;
        let svc = self
            .node
            .service_builder(&name)
            .publish_subscribe::<ipc_types::Diagnostics>()
            .open()
            .map_err(|e| open_error(&self.prefix, &name, classify_pubsub(e)))?;
        DiagnosticsSubscriber::new(&name, &svc)
    }

    /// The limits the daemon runs with, waiting up to `timeout` for them.
    pub fn limits(&self, timeout: Duration) -> Result<Option<ipc_types::Limits>, ConnectError> {
        let name = self.service_name(service::LIMITS)?;
        let svc = self
            .node
            .service_builder(&name)
            .publish_subscribe::<ipc_types::Limits>()
            .open()
            .map_err(|e| open_error(&self.prefix, &name, classify_pubsub(e)))?;
        ports::receive_limits(&name, &svc, timeout)
    }

    fn service_name(&self, suffix: &str) -> Result<ServiceName, ConnectError> {
        service_name(&self.prefix, suffix)
    }

    fn client(&self) -> Result<&CommandClient, RequestError> {
        if let Some(c) = self.client.get() {
            return Ok(c);
        }
        let c = self
            .command
            .client_builder()
            .create()
            .map_err(|e| RequestError::Port {
                service: self.command.name().to_string(),
                source: e.into(),
            })?;
        Ok(self.client.get_or_init(|| c))
    }
}

fn check_protocol(reply: Reply) -> Result<Reply, RequestError> {
    if reply.protocol_version == PROTOCOL_VERSION {
        Ok(reply)
    } else {
        Err(RequestError::ProtocolMismatch {
            daemon: reply.protocol_version,
            client: PROTOCOL_VERSION,
        })
    }
}

fn service_name(prefix: &str, suffix: &str) -> Result<ServiceName, ConnectError> {
    let full = service::name(prefix, suffix);
    ServiceName::new(&full).map_err(|_| ConnectError::InvalidName {
        what: "service",
        name: full,
    })
}

/// What went wrong opening a service, independent of its messaging pattern.
enum OpenFailure {
    Missing,
    Incompatible(Cause),
    Permission,
    Full,
    Other(Cause),
}

fn open_error(prefix: &str, name: &ServiceName, why: OpenFailure) -> ConnectError {
    let service = name.to_string();
    match why {
        OpenFailure::Missing => ConnectError::NoDaemon {
            prefix: prefix.to_string(),
        },
        OpenFailure::Incompatible(source) => ConnectError::Incompatible { service, source },
        OpenFailure::Permission => ConnectError::Permission { service },
        OpenFailure::Full => ConnectError::Full {
            service,
            what: "process",
        },
        OpenFailure::Other(source) => ConnectError::Open { service, source },
    }
}

fn classify_request_response(e: RequestResponseOpenError) -> OpenFailure {
    use RequestResponseOpenError as E;
    match e {
        E::DoesNotExist | E::IsMarkedForDestruction => OpenFailure::Missing,
        E::IncompatibleRequestType
        | E::IncompatibleResponseType
        | E::IncompatibleAttributes
        | E::IncompatibleMessagingPattern => OpenFailure::Incompatible(e.into()),
        E::InsufficientPermissions => OpenFailure::Permission,
        E::ExceedsMaxNumberOfNodes => OpenFailure::Full,
        _ => OpenFailure::Other(e.into()),
    }
}

fn classify_pubsub(e: PublishSubscribeOpenError) -> OpenFailure {
    use PublishSubscribeOpenError as E;
    match e {
        E::DoesNotExist | E::IsMarkedForDestruction => OpenFailure::Missing,
        E::IncompatibleTypes | E::IncompatibleAttributes | E::IncompatibleMessagingPattern => {
            OpenFailure::Incompatible(e.into())
        }
        E::InsufficientPermissions => OpenFailure::Permission,
        E::ExceedsMaxNumberOfNodes => OpenFailure::Full,
        _ => OpenFailure::Other(e.into()),
    }
}

fn classify_event(e: EventOpenError) -> OpenFailure {
    use EventOpenError as E;
    match e {
        E::DoesNotExist | E::IsMarkedForDestruction => OpenFailure::Missing,
        E::IncompatibleAttributes | E::IncompatibleMessagingPattern => {
            OpenFailure::Incompatible(e.into())
        }
        E::InsufficientPermissions => OpenFailure::Permission,
        E::ExceedsMaxNumberOfNodes => OpenFailure::Full,
        _ => OpenFailure::Other(e.into()),
    }
}
