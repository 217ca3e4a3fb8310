//! The bridge's loop. iceoryx2's ports are not `Send`, so everything runs on this one
//! thread: each turn forwards what the daemon published since the last, then answers the
//! queries and forwards the trajectory points that Zenoh queued meanwhile.

use crate::control::Control;
use crate::ros2::Ros2;
use crate::ros2_traj::Trajectories;
use crate::Args;
use armd_client::{
    command, release_control, Connection, DiagnosticsSubscriber, EventSubscriber, RequestError,
    StateSubscriber, TrajectoryPublisher,
};
use armd_ipc_types::{Command, CommandCode, Diagnostics, Event, State, TrajectoryPoint};
use armd_remote::wire::{self, Payload};
use armd_remote::Keys;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};
use zenoh::handlers::FifoChannelHandler;
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::query::{Query, Queryable};
use zenoh::sample::{Sample, SampleKind};
use zenoh::{Session, Wait};

/// Sleep between polls once a state is due: a state waits at most this long in shared
/// memory before it goes out.
const POLL: Duration = Duration::from_micros(50);
/// How long after its deadline the daemon publishes a state, at the earliest (its wake-up
/// latency and compute: tens of µs); the bridge sleeps until then.
const PUBLISH_AFTER_NS: u64 = 20_000;
/// The longest sleep between turns, so commands and points wait at most this long.
const MAX_SLEEP: Duration = Duration::from_millis(1);
/// Silence after which the bridge checks whether armd is still there.
const SILENCE: Duration = Duration::from_secs(1);
/// How long a forwarded command may take: the daemon answers within a cycle or two.
const COMMAND_TIMEOUT: Duration = Duration::from_secs(1);

pub struct Bridge<'a> {
    conn: &'a Connection,
    states: StateSubscriber,
    events: EventSubscriber,
    diagnostics: DiagnosticsSubscriber,
    points: TrajectoryPublisher,
    state_out: Publisher<'static>,
    events_out: Publisher<'static>,
    diagnostics_out: Publisher<'static>,
    commands: Queryable<FifoChannelHandler<Query>>,
    estops: Queryable<FifoChannelHandler<Query>>,
    statuses: Queryable<FifoChannelHandler<Query>>,
    points_in: Subscriber<FifoChannelHandler<Sample>>,
    clients: Subscriber<FifoChannelHandler<Sample>>,
    _alive: LivelinessToken,
    control: Control,
    ros2: Option<Ros2>,
    ros2_trajectories: Option<Trajectories<'a>>,
    /// Minimum daemon-clock spacing of published states (0: all).
    state_every_ns: u64,
    last_state_ns: Option<u64>,
    /// The newest state sample: where ROS 2 trajectories start from.
    newest: Option<State>,
    /// The newest state's deadline and the daemon's period (the least spacing seen), ns:
    /// when the next state is due.
    newest_ns: Option<u64>,
    period_ns: Option<u64>,
}

fn publisher<T: Payload>(session: &Session, key: String) -> anyhow::Result<Publisher<'static>> {
    session
        .declare_publisher(key.clone())
        .encoding(wire::encoding::<T>())
        .wait()
        .map_err(|e| anyhow::anyhow!("cannot publish on `{key}`: {e}"))
}

impl<'a> Bridge<'a> {
    pub fn new(
        conn: &'a Connection,
        session: &Session,
        keys: &Keys,
        args: &Args,
    ) -> anyhow::Result<Self> {
        let z = |what: String| move |e: zenoh::Error| anyhow::anyhow!("{what}: {e}");
        Ok(Self {
            conn,
            states: conn.state_subscriber()?,
            events: conn.event_subscriber()?,
            diagnostics: conn.diagnostics_subscriber()?,
            points: conn.trajectory_publisher()?,
            state_out: publisher::<State>(session, keys.state())?,
            events_out: publisher::<Event>(session, keys.events())?,
            diagnostics_out: publisher::<Diagnostics>(session, keys.diagnostics())?,
            commands: session
                .declare_queryable(keys.command())
                .wait()
                .map_err(z(format!("cannot serve `{}`", keys.command())))?,
            estops: session
                .declare_queryable(keys.estop())
                .wait()
                .map_err(z(format!("cannot serve `{}`", keys.estop())))?,
            statuses: session
                .declare_queryable(keys.status())
                .wait()
                .map_err(z(format!("cannot serve `{}`", keys.status())))?,
            points_in: session
                .declare_subscriber(keys.trajectory())
                .wait()
                .map_err(z(format!("cannot subscribe to `{}`", keys.trajectory())))?,
            clients: session
                .liveliness()
                .declare_subscriber(keys.clients())
                .wait()
                .map_err(z(format!("cannot follow `{}`", keys.clients())))?,
            _alive: session
                .liveliness()
                .declare_token(keys.alive())
                .wait()
                .map_err(z(format!("cannot declare `{}`", keys.alive())))?,
            control: Control::default(),
            ros2: if args.no_ros2 {
                None
            } else {
                Some(Ros2::new(session, args.ros_domain)?)
            },
            ros2_trajectories: if args.no_ros2 {
                None
            } else {
                Some(Trajectories::new(
                    session,
                    args.ros_domain,
                    keys.notices(),
                    conn,
                    COMMAND_TIMEOUT,
                )?)
            },
            state_every_ns: if args.state_hz > 0.0 {
                (1e9 / args.state_hz) as u64
            } else {
                0
            },
            last_state_ns: None,
            newest: None,
            newest_ns: None,
            period_ns: None,
        })
    }

    /// Serves until `stop` is set or armd goes away (an error: systemd restarts the bridge,
    /// which then waits for the new daemon's services).
    pub fn run(mut self, stop: &AtomicBool) -> anyhow::Result<()> {
        eprintln!("arm-zenoh: serving prefix `{}`", self.conn.prefix());
        let mut heard = Instant::now();
        while !stop.load(Ordering::Relaxed) {
            let n = self.forward_states();
            self.forward_events();
            self.forward_diagnostics();
            self.answer_fixed(CommandCode::EStop);
            self.answer_fixed(CommandCode::GetStatus);
            self.answer_commands();
            self.forward_points();
            self.follow_clients();
            if let Some(t) = self.ros2_trajectories.as_mut() {
                t.turn(self.newest.as_ref());
            }
            if n > 0 {
                heard = Instant::now();
            } else if heard.elapsed() >= SILENCE {
                if !self.states.has_publisher() {
                    self.release_all();
                    anyhow::bail!(
                        "armd on prefix `{}` stopped publishing state (it has exited?)",
                        self.conn.prefix()
                    );
                }
                heard = Instant::now();
            } else {
                std::thread::sleep(self.until_due());
            }
        }
        self.release_all();
        Ok(())
    }

    /// How long to sleep: until the next state is due (its deadline plus the daemon's
    /// least publishing delay), then in short polls; never more than [`MAX_SLEEP`]. Polling
    /// every 50 µs all along would cost a core a tenth of its time for nothing.
    fn until_due(&self) -> Duration {
        let (Some(newest), Some(period)) = (self.newest_ns, self.period_ns) else {
            return POLL;
        };
        let due = newest + period + PUBLISH_AFTER_NS;
        let now = armd_client::clock::monotonic_ns();
        if now >= due {
            POLL
        } else {
            Duration::from_nanos(due - now).min(MAX_SLEEP)
        }
    }

    fn forward_states(&mut self) -> usize {
        let (out, every, last) = (
            &self.state_out,
            self.state_every_ns,
            &mut self.last_state_ns,
        );
        let ros2 = &mut self.ros2;
        let newest_state = &mut self.newest;
        let (newest, period) = (&mut self.newest_ns, &mut self.period_ns);
        self.states.drain(|s| {
            *newest_state = Some(*s);
            if let Some(prev) = newest.filter(|&p| s.t_ns > p) {
                let d = s.t_ns - prev;
                *period = Some(period.map_or(d, |p| p.min(d)));
            }
            *newest = Some(s.t_ns);
            if every == 0 || last.is_none_or(|t| s.t_ns >= t + every) {
                *last = Some(s.t_ns);
                // A put fails only when the session is closing; the next turn sees the stop.
                let _ = out.put(wire::encode(s)).wait();
                if let Some(r) = ros2.as_mut() {
                    r.publish(s);
                }
            }
        })
    }

    fn forward_events(&self) {
        for e in self.events.wait(Duration::ZERO) {
            let _ = self.events_out.put(wire::encode(&e)).wait();
        }
    }

    fn forward_diagnostics(&self) {
        if let Some(d) = self.diagnostics.latest() {
            let _ = self.diagnostics_out.put(wire::encode(&d)).wait();
        }
    }

    fn answer_commands(&mut self) {
        while let Ok(Some(q)) = self.commands.try_recv() {
            let client = attachment_text(q.attachment());
            let answer = match decode_query(&q) {
                Ok(cmd) => {
                    let result = self.conn.request(cmd, COMMAND_TIMEOUT);
                    if let Ok(reply) = &result {
                        self.control.observe(&client, cmd.code, reply);
                    }
                    answer(&q, result)
                }
                Err(e) => q.reply_err(e).wait(),
            };
            if let Err(e) = answer {
                eprintln!("arm-zenoh: cannot answer a command from {client}: {e}");
            }
        }
    }

    /// The queryables of one command each (`estop`, `status`): whatever a query carries,
    /// the command is that one, so access control on the key is access to the command.
    fn answer_fixed(&self, code: CommandCode) {
        let queries = match code {
            CommandCode::EStop => &self.estops,
            _ => &self.statuses,
        };
        while let Ok(Some(q)) = queries.try_recv() {
            let client = attachment_text(q.attachment());
            let answer = answer(&q, self.conn.request(command(code), COMMAND_TIMEOUT));
            if code == CommandCode::EStop {
                eprintln!("arm-zenoh: e-stop from {client}");
            }
            if let Err(e) = answer {
                eprintln!(
                    "arm-zenoh: cannot answer `{}` from {client}: {e}",
                    code.text()
                );
            }
        }
    }

    fn forward_points(&self) {
        while let Ok(Some(s)) = self.points_in.try_recv() {
            match wire::decode_sample::<TrajectoryPoint>(s.encoding(), &s.payload().to_bytes()) {
                Ok(p) => {
                    if let Err(e) = self.points.send(p) {
                        eprintln!("arm-zenoh: a trajectory point was not passed on: {e}");
                    }
                }
                Err(e) => eprintln!("arm-zenoh: a trajectory point was dropped: {e}"),
            }
        }
    }

    /// A controlling client whose token went (it exited, was killed, or its session's
    /// lease ran out): the arm is given back, so another client can take it. The daemon
    /// meanwhile runs out the buffered points and holds.
    fn follow_clients(&mut self) {
        while let Ok(Some(s)) = self.clients.try_recv() {
            if s.kind() != SampleKind::Delete {
                continue;
            }
            let id = s.key_expr().as_str().rsplit('/').next().unwrap_or("");
            if let Some(h) = self.control.vanished(id) {
                self.release(h.token, &format!("client {id} vanished"));
            }
        }
    }

    fn release_all(&mut self) {
        if let Some(t) = self.ros2_trajectories.as_mut() {
            t.stop();
        }
        if let Some(h) = self.control.take() {
            self.release(h.token, "the bridge is stopping");
        }
    }

    fn release(&self, token: u64, why: &str) {
        match self.conn.request(release_control(token), COMMAND_TIMEOUT) {
            Ok(_) => eprintln!("arm-zenoh: released control ({why})"),
            Err(e) => eprintln!("arm-zenoh: could not release control ({why}): {e}"),
        }
    }
}

/// The daemon's reply as one `Reply`, or its failure as a reply error.
fn answer(q: &Query, result: Result<armd_ipc_types::Reply, RequestError>) -> zenoh::Result<()> {
    match result {
        Ok(reply) => q
            .reply(q.key_expr().clone(), wire::encode(&reply))
            .encoding(wire::encoding::<armd_ipc_types::Reply>())
            .wait(),
        Err(e) => q.reply_err(format!("armd: {e}")).wait(),
    }
}

fn attachment_text(a: Option<&zenoh::bytes::ZBytes>) -> String {
    a.and_then(|a| a.try_to_string().ok().map(|s| s.into_owned()))
        .unwrap_or_else(|| "an unnamed client".to_string())
}

fn decode_query(q: &Query) -> Result<Command, String> {
    let (Some(payload), Some(encoding)) = (q.payload(), q.encoding()) else {
        return Err("a command query carries one armd Command as its payload".to_string());
    };
    wire::decode_sample::<Command>(encoding, &payload.to_bytes()).map_err(|e| e.to_string())
}
