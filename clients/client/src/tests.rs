//! The client against a fake daemon that creates the services the way armd does, on a
//! per-test prefix so tests run in parallel. iceoryx2 ports are not `Send`: the fake builds
//! its own node and ports on its thread.

use super::*;
use armd_ipc_types::{text, CommandCode, Event, EventKind, Mode, ReplyStatus, State};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::thread::JoinHandle;

fn prefix(test: &str) -> String {
    format!("t_client_{test}_{}/", std::process::id())
}

#[derive(Clone, Copy)]
enum Behaviour {
    /// Reply with what the function makes of the command.
    Answer(fn(&Command) -> Reply),
    /// Receive requests and keep them open, never replying.
    Silent,
    /// Receive requests and drop them unanswered.
    Drop,
    /// Create the services but no server, as a leftover of an exited daemon.
    NoServer,
}

struct FakeDaemon {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl Drop for FakeDaemon {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            t.join().unwrap();
        }
    }
}

fn echo_ok(cmd: &Command) -> Reply {
    Reply {
        code: cmd.code,
        gains: cmd.values,
        holder_pid: cmd.pid,
        holder_name: cmd.name,
        message: text("fine"),
        seq: 7,
        ..Reply::default()
    }
}

fn from_the_future(cmd: &Command) -> Reply {
    Reply {
        protocol_version: PROTOCOL_VERSION + 1,
        ..echo_ok(cmd)
    }
}

/// Starts the fake and returns once its services exist. It publishes a state sample every
/// millisecond, and answers a move with a `MoveDone` event.
fn fake_daemon(prefix: &str, behaviour: Behaviour) -> FakeDaemon {
    let prefix = prefix.to_string();
    let stop = Arc::new(AtomicBool::new(false));
    let (ready_tx, ready_rx) = mpsc::channel();
    let thread = std::thread::spawn({
        let stop = stop.clone();
        move || {
            let node = NodeBuilder::new()
                .name(&NodeName::new("fake-armd").unwrap())
                .create::<ipc::Service>()
                .unwrap();
            let name = |suffix| ServiceName::new(&service::name(&prefix, suffix)).unwrap();
            // The settings of armd's services (daemon/src/services.rs).
            let state = node
                .service_builder(&name(service::STATE))
                .publish_subscribe::<State>()
                .max_publishers(1)
                .max_subscribers(48)
                .history_size(1)
                .subscriber_max_buffer_size(256)
                .enable_safe_overflow(true)
                .create()
                .unwrap();
            let events = node
                .service_builder(&name(service::EVENTS))
                .publish_subscribe::<Event>()
                .max_publishers(1)
                .max_subscribers(64)
                .history_size(0)
                .subscriber_max_buffer_size(64)
                .enable_safe_overflow(true)
                .create()
                .unwrap();
            let wakeups = node
                .service_builder(&name(service::EVENTS))
                .event()
                .max_listeners(64)
                .max_notifiers(2)
                .create()
                .unwrap();
            let command = node
                .service_builder(&name(service::COMMAND))
                .request_response::<Command, Reply>()
                .max_servers(1)
                .max_clients(64)
                .max_active_requests_per_client(4)
                .max_response_buffer_size(2)
                .create()
                .unwrap();
            let state_pub = state.publisher_builder().create().unwrap();
            let event_pub = events.publisher_builder().create().unwrap();
            let notifier = wakeups.notifier_builder().create().unwrap();
            let server = match behaviour {
                Behaviour::NoServer => None,
                _ => Some(command.server_builder().create().unwrap()),
            };
            ready_tx.send(()).unwrap();
            let mut held = Vec::new();
            let mut seq = 0;
            while !stop.load(Ordering::Relaxed) {
                while let Some(req) = server.as_ref().and_then(|s| s.receive().unwrap()) {
                    let cmd = *req.payload();
                    match behaviour {
                        Behaviour::Answer(f) => req.send_copy(f(&cmd)).unwrap(),
                        Behaviour::Silent => held.push(req),
                        Behaviour::Drop | Behaviour::NoServer => {}
                    }
                    if cmd.code == CommandCode::MoveJoint.code() {
                        let done = Event {
                            kind: EventKind::MoveDone.code(),
                            mode: Mode::Hold.code(),
                            ..Event::default()
                        };
                        event_pub.send_copy(done).unwrap();
                        notifier
                            .notify_with_custom_event_id(EventId::new(done.kind as usize))
                            .unwrap();
                    }
                }
                seq += 1;
                state_pub
                    .send_copy(State {
                        seq,
                        protocol_version: PROTOCOL_VERSION,
                        ..State::default()
                    })
                    .unwrap();
                std::thread::sleep(Duration::from_millis(1));
            }
        }
    });
    ready_rx.recv().unwrap();
    FakeDaemon {
        stop,
        thread: Some(thread),
    }
}

#[test]
fn no_daemon_is_reported_with_the_prefix() {
    let p = prefix("none");
    let e = Connection::connect(&p, "t-none").unwrap_err();
    assert!(
        matches!(&e, ConnectError::NoDaemon { prefix } if *prefix == p),
        "{e:?}"
    );
    assert_eq!(
        e.to_string(),
        format!("no armd is running on prefix `{p}` (start it with `armd`, or pass --prefix)")
    );
}

#[test]
fn services_without_a_server_are_no_daemon() {
    let p = prefix("leftover");
    let _fake = fake_daemon(&p, Behaviour::NoServer);
    let e = Connection::connect(&p, "t-leftover").unwrap_err();
    assert!(matches!(e, ConnectError::NoDaemon { .. }), "{e:?}");
}

#[test]
fn request_returns_the_daemons_reply_and_identifies_the_client() {
    let p = prefix("roundtrip");
    let _fake = fake_daemon(&p, Behaviour::Answer(echo_ok));
    let conn = Connection::connect(&p, "t-roundtrip").unwrap();
    let g = Gains {
        kp: [1.0, 2.0, 3.0],
        ..Gains::default()
    };
    for _ in 0..3 {
        let reply = conn.request(set_gains(&g), Duration::from_secs(2)).unwrap();
        assert_eq!(reply.code, CommandCode::SetGains.code());
        assert_eq!(reply.status, ReplyStatus::Ok.code());
        assert_eq!(Gains::from_values(&reply.gains), g);
        assert_eq!(reply.holder_pid, std::process::id());
        assert_eq!(ipc_types::text_str(&reply.holder_name), "t-roundtrip");
        assert_eq!(reply.seq, 7);
        assert!(check(&reply).is_ok());
    }
}

#[test]
fn a_silent_daemon_times_out_naming_the_command() {
    let p = prefix("silent");
    let _fake = fake_daemon(&p, Behaviour::Silent);
    let conn = Connection::connect(&p, "t-silent").unwrap();
    let timeout = Duration::from_millis(150);
    let t0 = Instant::now();
    let e = conn
        .request(command(CommandCode::Enable), timeout)
        .unwrap_err();
    let took = t0.elapsed();
    assert!(matches!(e, RequestError::Timeout { .. }), "{e:?}");
    assert!(
        took >= timeout && took < timeout + Duration::from_millis(500),
        "{took:?}"
    );
    assert_eq!(
        e.to_string(),
        "no reply to `enable` within 150 ms (is armd stalled?)"
    );
}

#[test]
fn a_dropped_request_fails_without_waiting_for_the_timeout() {
    let p = prefix("dropped");
    let _fake = fake_daemon(&p, Behaviour::Drop);
    let conn = Connection::connect(&p, "t-dropped").unwrap();
    let t0 = Instant::now();
    let e = conn
        .request(command(CommandCode::Hold), Duration::from_secs(5))
        .unwrap_err();
    assert!(matches!(e, RequestError::Unanswered { .. }), "{e:?}");
    assert!(t0.elapsed() < Duration::from_secs(2));
}

#[test]
fn another_protocol_version_is_refused() {
    let p = prefix("protocol");
    let _fake = fake_daemon(&p, Behaviour::Answer(from_the_future));
    let conn = Connection::connect(&p, "t-protocol").unwrap();
    let e = conn
        .request(command(CommandCode::GetStatus), Duration::from_secs(2))
        .unwrap_err();
    assert!(
        matches!(e, RequestError::ProtocolMismatch { daemon, client }
            if daemon == PROTOCOL_VERSION + 1 && client == PROTOCOL_VERSION),
        "{e:?}"
    );
}

#[test]
fn state_samples_arrive_in_order_and_latest_is_the_newest() {
    let p = prefix("state");
    let _fake = fake_daemon(&p, Behaviour::Answer(echo_ok));
    let conn = Connection::connect(&p, "t-state").unwrap();
    let sub = conn.state_subscriber().unwrap();
    // Asked for 1024, clamped to what the service offers.
    assert_eq!(sub.buffer_size(), 256);
    assert!(sub.has_publisher());
    let a = sub.next(Duration::from_secs(2)).unwrap();
    let b = sub.next(Duration::from_secs(2)).unwrap();
    assert!(b.seq > a.seq);
    std::thread::sleep(Duration::from_millis(20));
    let mut seen = Vec::new();
    sub.drain(|s| seen.push(s.seq));
    assert!(
        seen.len() > 1 && seen.windows(2).all(|w| w[1] == w[0] + 1),
        "{seen:?}"
    );
    std::thread::sleep(Duration::from_millis(20));
    let newest = sub.latest().unwrap();
    assert!(newest.seq > *seen.last().unwrap());
    assert!(sub.fresh(Duration::from_secs(2)).unwrap().seq > newest.seq);
    // A second subscriber in the same process, as several watchers would be.
    let other = conn.state_subscriber().unwrap();
    assert!(other.next(Duration::from_secs(2)).is_some());
}

#[test]
fn event_wait_wakes_on_the_event_and_times_out_without_one() {
    let p = prefix("events");
    let _fake = fake_daemon(&p, Behaviour::Answer(echo_ok));
    let conn = Connection::connect(&p, "t-events").unwrap();
    let events = conn.event_subscriber().unwrap();
    let t0 = Instant::now();
    assert!(events.wait(Duration::from_millis(50)).is_empty());
    assert!(t0.elapsed() >= Duration::from_millis(50));
    conn.request(move_joint([0.0; 3], 1.0), Duration::from_secs(2))
        .unwrap();
    let got = events.wait(Duration::from_secs(2));
    assert_eq!(got.len(), 1, "{got:?}");
    assert_eq!(got[0].kind, EventKind::MoveDone.code());
    assert!(events.wait(Duration::from_millis(20)).is_empty());
}

#[test]
fn the_prefix_defaults_to_arm() {
    // Only the fallback is checked: the environment is shared by the parallel tests.
    if std::env::var_os("ARMD_PREFIX").is_none() {
        assert_eq!(default_prefix(), "arm/");
    }
}

#[test]
fn a_refusal_says_its_status_once() {
    let refused = |status: &str, message: &str| {
        crate::Refused {
            status: status.into(),
            code: 0,
            message: message.into(),
        }
        .to_string()
    };
    let held = "control is held by another client";
    assert_eq!(
        refused(held, "wait for the holder; held by arm-traj (pid 7)"),
        format!("{held}: wait for the holder; held by arm-traj (pid 7)")
    );
    assert_eq!(refused("wrong mode", "e-stopped"), "wrong mode: e-stopped");
    assert_eq!(refused("wrong mode", ""), "wrong mode");
}

#[test]
fn transport_errors_keep_their_source_and_say_it() {
    use iceoryx2::port::publisher::PublisherCreateError;
    let e = ConnectError::Port {
        service: "arm/trajectory".into(),
        what: "publisher",
        source: PublisherCreateError::UnableToCreateDataSegment.into(),
    };
    let source =
        std::error::Error::source(&e).and_then(|s| s.downcast_ref::<PublisherCreateError>());
    assert_eq!(
        source,
        Some(&PublisherCreateError::UnableToCreateDataSegment)
    );
    assert!(e.to_string().ends_with("UnableToCreateDataSegment"), "{e}");
}
