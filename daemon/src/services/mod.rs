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
    #[error("another armd is already running on prefix `{prefix}` (service `{service}` exists); stop it or choose another daemon.service_prefix")]
    AlreadyRunning { prefix: String, service: String },
    #[error("invalid service name `{0}`")]
    BadName(String),
    #[error("iceoryx2: cannot set up `{what}`: {detail}")]
    Iceoryx { what: String, detail: String },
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
    _instance: iceoryx2::service::port_factory::event::PortFactory<ipc::Service>,
    _node: Node<ipc::Service>,
}

mod relay;
use relay::CommandRelay;

fn iox(what: &str) -> impl Fn(&dyn std::fmt::Debug) -> ServiceError + '_ {
    move |e| ServiceError::Iceoryx {
        what: what.to_string(),
        detail: format!("{e:?}"),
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
            .name(&NodeName::new("armd").map_err(|e| iox("node name")(&e))?)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(|e| iox("node")(&e))?;
        // Only daemons create this one, so it exists exactly while a daemon lives (a
        // SIGKILLed daemon's is cleaned up when the node above is created).
        let instance_name = name(prefix, service::INSTANCE)?;
        let instance = node
            .service_builder(&instance_name)
            .event()
            .create()
            .map_err(|e| match e {
                iceoryx2::service::builder::event::EventCreateError::AlreadyExists => {
                    ServiceError::AlreadyRunning {
                        prefix: prefix.to_string(),
                        service: instance_name.to_string(),
                    }
                }
                other => iox("instance")(&other),
            })?;
        let state = node
            .service_builder(&name(prefix, service::STATE)?)
            .publish_subscribe::<State>()
            .max_publishers(1)
            .max_subscribers(MAX_STATE_SUBSCRIBERS)
            .max_nodes(MAX_NODES)
            .history_size(1)
            .subscriber_max_buffer_size(STATE_BUFFER)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(|e| iox("state")(&e))?;
        let setpoint = node
            .service_builder(&name(prefix, service::SETPOINT)?)
            .publish_subscribe::<Setpoint>()
            .max_publishers(8)
            .max_subscribers(2)
            .max_nodes(MAX_NODES)
            .history_size(0)
            .subscriber_max_buffer_size(SETPOINT_QUEUE)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(|e| iox("setpoint")(&e))?;
        let trajectory = node
            .service_builder(&name(prefix, service::TRAJECTORY)?)
            .publish_subscribe::<TrajectoryPoint>()
            .max_publishers(8)
            .max_subscribers(2)
            .max_nodes(MAX_NODES)
            .history_size(0)
            .subscriber_max_buffer_size(TRAJECTORY_QUEUE)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(|e| iox("trajectory")(&e))?;
        let command_name = name(prefix, service::COMMAND)?;
        let command = node
            .service_builder(&command_name)
            .request_response::<Command, Reply>()
            .max_servers(1)
            .max_clients(64)
            .max_nodes(MAX_NODES)
            .max_active_requests_per_client(4)
            .max_response_buffer_size(2)
            .open_or_create()
            .map_err(|e| iox("command")(&e))?;
        let events = node
            .service_builder(&name(prefix, service::EVENTS)?)
            .publish_subscribe::<Event>()
            .max_publishers(1)
            .max_subscribers(64)
            .max_nodes(MAX_NODES)
            .history_size(0)
            .subscriber_max_buffer_size(64)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(|e| iox("events")(&e))?;
        let wake = node
            .service_builder(&name(prefix, service::EVENTS)?)
            .event()
            .max_listeners(64)
            .max_notifiers(2)
            .max_nodes(MAX_NODES)
            .open_or_create()
            .map_err(|e| iox("event wake-up")(&e))?;
        let diagnostics = node
            .service_builder(&name(prefix, service::DIAGNOSTICS)?)
            .publish_subscribe::<Diagnostics>()
            .max_publishers(1)
            .max_subscribers(32)
            .max_nodes(MAX_NODES)
            .history_size(1)
            .subscriber_max_buffer_size(8)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(|e| iox("diagnostics")(&e))?;
        let limits = node
            .service_builder(&name(prefix, service::LIMITS)?)
            .publish_subscribe::<Limits>()
            .max_publishers(1)
            .max_subscribers(32)
            .max_nodes(MAX_NODES)
            .history_size(1)
            .subscriber_max_buffer_size(1)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(|e| iox("limits")(&e))?;
        // The service stays until the relay's server has opened it.
        let commands = CommandRelay::start(command_name, relay_priority)?;
        drop(command);
        Ok(Self {
            commands,
            state: state
                .publisher_builder()
                .create()
                .map_err(|e| iox("state publisher")(&e))?,
            setpoints: setpoint
                .subscriber_builder()
                .create()
                .map_err(|e| iox("setpoint subscriber")(&e))?,
            points: trajectory
                .subscriber_builder()
                .buffer_size(TRAJECTORY_QUEUE)
                .create()
                .map_err(|e| iox("trajectory subscriber")(&e))?,
            events: events
                .publisher_builder()
                .create()
                .map_err(|e| iox("event publisher")(&e))?,
            event_notifier: wake
                .notifier_builder()
                .create()
                .map_err(|e| iox("event notifier")(&e))?,
            diagnostics: diagnostics
                .publisher_builder()
                .create()
                .map_err(|e| iox("diagnostics publisher")(&e))?,
            limits: limits
                .publisher_builder()
                .create()
                .map_err(|e| iox("limits publisher")(&e))?,
            limits_value: Limits::default(),
            _instance: instance,
            _node: node,
        })
    }
}

impl Services {
    /// Publishes the limits the daemon runs with, once before the loop starts; the history
    /// of 1 hands them to every subscriber that connects later.
    pub fn publish_limits(&mut self, l: &Limits) -> Result<(), ServiceError> {
        self.limits_value = *l;
        if publish(&self.limits, l) {
            Ok(())
        } else {
            Err(ServiceError::Iceoryx {
                what: "limits".into(),
                detail: "could not publish".into(),
            })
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
