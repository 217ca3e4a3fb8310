//! The daemon's iceoryx2 services. Created once before the loop; the per-cycle methods are
//! real-time safe with iceoryx2 0.9.3 (no heap allocation in loan/send/receive, see
//! docs/ipc.md), and never wait for a client: slow subscribers lose their oldest samples.

use armd_core::cycle::bus::{Bus, POINTS_PER_CYCLE, SETPOINT_QUEUE};
use armd_ipc_types::{
    service, Command, Diagnostics, Event, Limits, Reply, Setpoint, State, TrajectoryPoint,
};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use thiserror::Error;

/// Why the services could not be set up.
#[derive(Debug, Error)]
pub enum ServiceError {
    /// Another daemon runs on the prefix.
    #[error("another armd is already running on prefix `{prefix}` (service `{service}` exists); stop it or choose another daemon.service_prefix")]
    AlreadyRunning {
        /// The service prefix.
        prefix: String,
        /// The instance service found.
        service: String,
    },
    /// A service name iceoryx2 does not accept.
    #[error("invalid service name `{0}`")]
    BadName(String),
    /// iceoryx2 (or the relay thread) could not set up `what`.
    #[error("iceoryx2: cannot set up `{what}`: {source}")]
    Iceoryx {
        /// What was being set up.
        what: String,
        /// Why not.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// A first sample could not be published.
    #[error("iceoryx2: cannot set up `{what}`: could not publish")]
    NotPublished {
        /// The service.
        what: &'static str,
    },
}

/// Subscribers of the state service at most (monitors, loggers, trajectory clients): room
/// for fifty clients at once plus a logger and a trajectory client (faults_lifecycle.rs).
pub const MAX_STATE_SUBSCRIBERS: usize = 64;
/// Samples a state subscriber may buffer: 256 ms at 1 kHz.
pub const STATE_BUFFER: usize = 256;
/// Trajectory points the daemon's subscriber holds unread: a client may have this many in
/// flight (sent, not yet seen in `State.traj_seq`) without losing any.
pub const TRAJECTORY_QUEUE: usize = 1024;
/// Nodes that may open one service (each client process has one).
pub const MAX_NODES: usize = 128;

type Pub<T> = Publisher<ipc::Service, T, ()>;

/// Every service of one daemon instance.
/// Fields drop in declaration order: ports first, then the instance service, the node last,
/// or iceoryx2 cannot remove the node's resources.
pub struct Services {
    /// First: its thread's server goes before the daemon's node.
    commands: CommandRelay,
    state: Pub<State>,
    setpoints: Subscriber<ipc::Service, Setpoint, ()>,
    points: Subscriber<ipc::Service, TrajectoryPoint, ()>,
    events: Pub<Event>,
    event_notifier: Notifier<ipc::Service>,
    diagnostics: Pub<Diagnostics>,
    limits: Pub<Limits>,
    /// What `limits` publishes, again with every diagnostics sample: iceoryx2 hands its
    /// history to a new subscriber only inside a later send, so a value sent once would
    /// never reach a client that connects afterwards.
    limits_value: Limits,
    _instance: EventService,
    _node: Node<ipc::Service>,
}

mod relay;
use relay::CommandRelay;

/// The error of setting up `what`, keeping iceoryx2's (or the relay thread's) as its source.
fn iox<E: std::error::Error + Send + Sync + 'static>(
    what: &str,
) -> impl Fn(E) -> ServiceError + '_ {
    move |e| ServiceError::Iceoryx {
        what: what.to_string(),
        source: Box::new(e),
    }
}

fn name(prefix: &str, suffix: &str) -> Result<ServiceName, ServiceError> {
    let full = service::name(prefix, suffix);
    ServiceName::new(&full).map_err(|_| ServiceError::BadName(full))
}

impl Services {
    /// Creates the services under `prefix`; refuses when a daemon already runs there. The
    /// command relay thread runs at normal priority ([`Services::create_with`]).
    pub fn create(prefix: &str) -> Result<Self, ServiceError> {
        Self::create_with(prefix, None)
    }

    /// [`Services::create`] with the command relay thread at SCHED_FIFO `relay_priority`.
    pub fn create_with(prefix: &str, relay_priority: Option<u8>) -> Result<Self, ServiceError> {
        // Creating a node cleans up dead ones, which hangs on a torn file left by a client
        // SIGKILLed mid-connection (iceoryx2 0.9.3; see `remove_torn_shared_memory`).
        armd_ipc_types::remove_torn_shared_memory();
        let node = NodeBuilder::new()
            .name(&NodeName::new("armd").map_err(iox("node name"))?)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(iox("node"))?;
        let instance = instance(&node, prefix)?;
        let state = publish_subscribe::<State>(&node, prefix, &STATE_SETTINGS)?;
        let setpoint = publish_subscribe::<Setpoint>(&node, prefix, &SETPOINT_SETTINGS)?;
        let trajectory = publish_subscribe::<TrajectoryPoint>(&node, prefix, &TRAJECTORY_SETTINGS)?;
        let command_name = name(prefix, service::COMMAND)?;
        let command = command(&node, &command_name)?;
        let events = publish_subscribe::<Event>(&node, prefix, &EVENT_SETTINGS)?;
        let wake = wake_up(&node, prefix)?;
        let diagnostics = publish_subscribe::<Diagnostics>(&node, prefix, &DIAGNOSTICS_SETTINGS)?;
        let limits = publish_subscribe::<Limits>(&node, prefix, &LIMITS_SETTINGS)?;
        // The service stays until the relay's server has opened it.
        let commands = CommandRelay::start(command_name, relay_priority)?;
        drop(command);
        Ok(Self {
            commands,
            state: state
                .publisher_builder()
                .create()
                .map_err(iox("state publisher"))?,
            setpoints: setpoint
                .subscriber_builder()
                .create()
                .map_err(iox("setpoint subscriber"))?,
            points: trajectory
                .subscriber_builder()
                .buffer_size(TRAJECTORY_QUEUE)
                .create()
                .map_err(iox("trajectory subscriber"))?,
            events: events
                .publisher_builder()
                .create()
                .map_err(iox("event publisher"))?,
            event_notifier: wake
                .notifier_builder()
                .create()
                .map_err(iox("event notifier"))?,
            diagnostics: diagnostics
                .publisher_builder()
                .create()
                .map_err(iox("diagnostics publisher"))?,
            limits: limits
                .publisher_builder()
                .create()
                .map_err(iox("limits publisher"))?,
            limits_value: Limits::default(),
            _instance: instance,
            _node: node,
        })
    }
}

/// How one publish-subscribe service is sized (ipc-types/README.md lists them); every one
/// admits [`MAX_NODES`] nodes and overflows safely (a slow subscriber loses its oldest).
struct PubSubSettings {
    /// The service's name after the prefix, and what errors call it.
    suffix: &'static str,
    what: &'static str,
    publishers: usize,
    subscribers: usize,
    history: usize,
    buffer: usize,
}

const STATE_SETTINGS: PubSubSettings = PubSubSettings {
    suffix: service::STATE,
    what: "state",
    publishers: 1,
    subscribers: MAX_STATE_SUBSCRIBERS,
    history: 1,
    buffer: STATE_BUFFER,
};
const SETPOINT_SETTINGS: PubSubSettings = PubSubSettings {
    suffix: service::SETPOINT,
    what: "setpoint",
    publishers: 8,
    subscribers: 2,
    history: 0,
    buffer: SETPOINT_QUEUE,
};
const TRAJECTORY_SETTINGS: PubSubSettings = PubSubSettings {
    suffix: service::TRAJECTORY,
    what: "trajectory",
    publishers: 8,
    subscribers: 2,
    history: 0,
    buffer: TRAJECTORY_QUEUE,
};
const EVENT_SETTINGS: PubSubSettings = PubSubSettings {
    suffix: service::EVENTS,
    what: "events",
    publishers: 1,
    subscribers: 64,
    history: 0,
    buffer: 64,
};
const DIAGNOSTICS_SETTINGS: PubSubSettings = PubSubSettings {
    suffix: service::DIAGNOSTICS,
    what: "diagnostics",
    publishers: 1,
    subscribers: 32,
    history: 1,
    buffer: 8,
};
const LIMITS_SETTINGS: PubSubSettings = PubSubSettings {
    suffix: service::LIMITS,
    what: "limits",
    publishers: 1,
    subscribers: 32,
    history: 1,
    buffer: 1,
};

type PubSubService<T> =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, ()>;
type EventService = iceoryx2::service::port_factory::event::PortFactory<ipc::Service>;

/// Opens (or creates) the publish-subscribe service `s` under `prefix`.
fn publish_subscribe<T: std::fmt::Debug + ZeroCopySend>(
    node: &Node<ipc::Service>,
    prefix: &str,
    s: &PubSubSettings,
) -> Result<PubSubService<T>, ServiceError> {
    node.service_builder(&name(prefix, s.suffix)?)
        .publish_subscribe::<T>()
        .max_publishers(s.publishers)
        .max_subscribers(s.subscribers)
        .max_nodes(MAX_NODES)
        .history_size(s.history)
        .subscriber_max_buffer_size(s.buffer)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(iox(s.what))
}

/// The instance service: only daemons create it, so it exists exactly while a daemon
/// lives (a SIGKILLed daemon's is cleaned up when the daemon's node is created); its
/// existence refuses a second daemon on the prefix.
fn instance(node: &Node<ipc::Service>, prefix: &str) -> Result<EventService, ServiceError> {
    let instance_name = name(prefix, service::INSTANCE)?;
    node.service_builder(&instance_name)
        .event()
        .create()
        .map_err(|e| match e {
            iceoryx2::service::builder::event::EventCreateError::AlreadyExists => {
                ServiceError::AlreadyRunning {
                    prefix: prefix.to_string(),
                    service: instance_name.to_string(),
                }
            }
            other => iox("instance")(other),
        })
}

/// The command service, which the relay's server opens.
fn command(
    node: &Node<ipc::Service>,
    name: &ServiceName,
) -> Result<
    iceoryx2::service::port_factory::request_response::PortFactory<
        ipc::Service,
        Command,
        (),
        Reply,
        (),
    >,
    ServiceError,
> {
    node.service_builder(name)
        .request_response::<Command, Reply>()
        .max_servers(1)
        .max_clients(64)
        .max_nodes(MAX_NODES)
        .max_active_requests_per_client(4)
        .max_response_buffer_size(2)
        .open_or_create()
        .map_err(iox("command"))
}

/// The event service that wakes the clients waiting for events.
fn wake_up(node: &Node<ipc::Service>, prefix: &str) -> Result<EventService, ServiceError> {
    node.service_builder(&name(prefix, service::EVENTS)?)
        .event()
        .max_listeners(64)
        .max_notifiers(2)
        .max_nodes(MAX_NODES)
        .open_or_create()
        .map_err(iox("event wake-up"))
}

impl Services {
    /// Publishes the limits the daemon runs with, once before the loop starts; the history
    /// of 1 hands them to every subscriber that connects later.
    pub fn publish_limits(&mut self, l: &Limits) -> Result<(), ServiceError> {
        self.limits_value = *l;
        if publish(&self.limits, l) {
            Ok(())
        } else {
            Err(ServiceError::NotPublished { what: "limits" })
        }
    }
}

/// The cycle's ports over iceoryx2: real-time safe with iceoryx2 0.9.3 (no heap allocation
/// in loan/send/receive, see docs/ipc.md), and never waiting for a client.
impl Bus for Services {
    /// Publishes one state sample; false when it could not (the caller counts it).
    fn publish_state(&mut self, s: &State) -> bool {
        publish(&self.state, s)
    }

    /// Publishes an event and wakes the clients waiting for events; false when either
    /// failed (the caller counts it).
    fn publish_event(&mut self, e: &Event) -> bool {
        let sent = publish(&self.events, e);
        let woken = self
            .event_notifier
            .notify_with_custom_event_id(EventId::new(e.kind as usize))
            .is_ok();
        sent && woken
    }

    /// Publishes diagnostics; false when it could not (the caller counts it).
    fn publish_diagnostics(&mut self, d: &Diagnostics) -> bool {
        // Real-time safe as every publish here; a failure is the diagnostics' own to count.
        let _ = publish(&self.limits, &self.limits_value);
        publish(&self.diagnostics, d)
    }

    /// Hands every setpoint received since the last call, oldest first, to `f`. Full when
    /// [`SETPOINT_QUEUE`] of them were waiting: older ones may have been dropped (iceoryx2
    /// does not say how many).
    fn drain_setpoints(&mut self, mut f: impl FnMut(&Setpoint)) -> bool {
        let mut n = 0;
        while let Ok(Some(sample)) = self.setpoints.receive() {
            f(sample.payload());
            n += 1;
        }
        n >= SETPOINT_QUEUE
    }

    /// Hands the trajectory points received since the last call, oldest first and at most
    /// [`POINTS_PER_CYCLE`], to `f`.
    fn drain_points(&mut self, mut f: impl FnMut(&TrajectoryPoint)) {
        for _ in 0..POINTS_PER_CYCLE {
            match self.points.receive() {
                Ok(Some(sample)) => f(sample.payload()),
                _ => break,
            }
        }
    }

    /// Handles every command the relay thread has queued with `f` and queues its reply
    /// (`relay.rs`: the server and its client connections live on that thread).
    fn handle_commands(&mut self, f: impl FnMut(&Command) -> Reply) {
        self.commands.handle(f);
    }
}

fn publish<T: std::fmt::Debug + ZeroCopySend + Copy>(p: &Pub<T>, v: &T) -> bool {
    match p.loan_uninit() {
        Ok(sample) => sample.write_payload(*v).send().is_ok(),
        Err(_) => false,
    }
}

#[cfg(test)]
mod tests {
    use std::error::Error;

    #[test]
    fn setup_errors_keep_their_source() {
        let e = super::iox("command relay thread")(std::io::Error::other("no threads"));
        assert_eq!(
            e.to_string(),
            "iceoryx2: cannot set up `command relay thread`: no threads"
        );
        let io = e.source().and_then(|s| s.downcast_ref::<std::io::Error>());
        assert_eq!(io.map(ToString::to_string).as_deref(), Some("no threads"));
    }
}
