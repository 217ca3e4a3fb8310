//! The client side of `arm-zenoh`: [`Remote`] implements [`Link`] over a Zenoh session.

use crate::keys::{default_robot, Keys};
use crate::session::{self, RemoteArgs, Role};
use crate::wire::{self, Payload};
use armd_client::{
    command_text, ConnectError, DiagnosticsFeed, EventFeed, Link, PointSink, PublishError,
    RequestError, StateFeed,
};
use armd_ipc_types::{
    text, Command, CommandCode, Diagnostics, Event, Reply, State, TrajectoryPoint, PROTOCOL_VERSION,
};
use std::time::Duration;
use zenoh::handlers::{FifoChannelHandler, RingChannel, RingChannelHandler};
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::sample::Sample;
use zenoh::{Session, Wait};

/// How long [`StateFeed::has_publisher`] waits for the bridge's liveliness token.
const ALIVE_QUERY: Duration = Duration::from_millis(500);

/// [`Remote::connect`] as a boxed [`Link`], for a client's `--remote`: a bad configuration
/// (unreadable, refused by Zenoh, a secret others can read) is
/// [`ConnectError::RemoteConfig`], bad input, which the clients exit 2 for
/// ([`armd_client::exit::exit_code`]); the rest (nothing answers) exit 1.
pub fn connect_link(args: &RemoteArgs, client_name: &str) -> Result<Box<dyn Link>, ConnectError> {
    Ok(Box::new(Remote::connect(args, client_name)?))
}

/// One daemon behind `arm-zenoh`, reached over Zenoh.
pub struct Remote {
    // Dropped before the session: undeclared while the session still runs.
    _token: LivelinessToken,
    session: Session,
    keys: Keys,
    endpoint: String,
    client_name: String,
}

impl Remote {
    /// Opens a client session to `args.remote` and announces this client with a liveliness
    /// token (the bridge releases the arm when a controlling client's token goes).
    pub fn connect(args: &RemoteArgs, client_name: &str) -> Result<Self, ConnectError> {
        let endpoint = args
            .remote
            .clone()
            .ok_or_else(|| ConnectError::Remote("no --remote endpoint given".into()))?;
        let robot = args.robot.clone().unwrap_or_else(default_robot);
        let keys = Keys::new(&robot).map_err(|e| ConnectError::Remote(e.to_string()))?;
        let remote_err = |e: session::SessionError| ConnectError::Remote(e.to_string());
        let config_err = |e: session::SessionError| ConnectError::RemoteConfig(e.to_string());
        let config = session::config(
            Role::Client,
            &[],
            std::slice::from_ref(&endpoint),
            args.zenoh_config.as_deref(),
        )
        .map_err(config_err)?;
        session::check_secrets(&config, args.zenoh_config.as_deref()).map_err(config_err)?;
        let session = session::open(config, &format!("to {endpoint}")).map_err(remote_err)?;
        let id = session.zid().to_string();
        let token = session
            .liveliness()
            .declare_token(keys.client(&id))
            .wait()
            .map_err(|e| ConnectError::Remote(format!("cannot declare this client: {e}")))?;
        Ok(Self {
            _token: token,
            session,
            keys,
            endpoint,
            client_name: client_name.to_string(),
        })
    }

    /// The Zenoh id this client's commands carry (the bridge's key for the control holder).
    pub fn id(&self) -> String {
        self.session.zid().to_string()
    }

    fn subscribe<T>(&self, key: String, depth: usize) -> Result<Feed<T>, ConnectError> {
        let sub = self
            .session
            .declare_subscriber(&key)
            .with(RingChannel::new(depth.max(1)))
            .wait()
            .map_err(|e| ConnectError::Remote(format!("cannot subscribe to `{key}`: {e}")))?;
        Ok(Feed {
            sub,
            session: self.session.clone(),
            alive: self.keys.alive(),
            _t: std::marker::PhantomData,
        })
    }

    fn bridge_alive(&self) -> bool {
        alive(&self.session, &self.keys.alive())
    }
}

fn alive(session: &Session, key: &str) -> bool {
    match session.liveliness().get(key).timeout(ALIVE_QUERY).wait() {
        Ok(replies) => replies.recv().is_ok(),
        Err(_) => false,
    }
}

impl Link for Remote {
    fn place(&self) -> String {
        format!("robot `{}` via {}", self.keys.robot(), self.endpoint)
    }

    fn request(&self, mut cmd: Command, timeout: Duration) -> Result<Reply, RequestError> {
        cmd.protocol_version = PROTOCOL_VERSION;
        cmd.pid = std::process::id();
        cmd.name = text(&self.client_name);
        let command = command_text(cmd.code);
        // E-stop and get-status have keys of their own, open to every user; the rest is
        // for operators (docs/remote.md, access control).
        let key = match CommandCode::from_code(cmd.code) {
            Some(CommandCode::EStop) => self.keys.estop(),
            Some(CommandCode::GetStatus) => self.keys.status(),
            _ => self.keys.command(),
        };
        let replies: FifoChannelHandler<zenoh::query::Reply> = self
            .session
            .get(key)
            .payload(wire::encode(&cmd))
            .encoding(wire::encoding::<Command>())
            .attachment(self.id())
            .timeout(timeout)
            .wait()
            .map_err(|source| RequestError::Send {
                command: command.clone(),
                source,
            })?;
        let Ok(reply) = replies.recv() else {
            return Err(if self.bridge_alive() {
                // The bridge is there and said nothing: its access control dropped the
                // query (a monitor's command), or the daemon is slow.
                RequestError::Remote(format!(
                    "no reply to `{command}` within {} ms: this user may not send it (the \
                     bridge's access control gives it to operators), or armd is stalled",
                    timeout.as_millis()
                ))
            } else {
                RequestError::Remote(format!(
                    "no arm-zenoh serves robot `{}` at {} (is it running, with this --robot?)",
                    self.keys.robot(),
                    self.endpoint
                ))
            });
        };
        let sample = reply.result().map_err(|e| {
            RequestError::Remote(format!(
                "arm-zenoh refused `{command}`: {}",
                String::from_utf8_lossy(&e.payload().to_bytes())
            ))
        })?;
        let reply: Reply = wire::decode_sample(sample.encoding(), &sample.payload().to_bytes())
            .map_err(|e| RequestError::Receive {
                command: command.clone(),
                source: e.into(),
            })?;
        if reply.protocol_version != PROTOCOL_VERSION {
            return Err(RequestError::ProtocolMismatch {
                daemon: reply.protocol_version,
                client: PROTOCOL_VERSION,
            });
        }
        Ok(reply)
    }

    fn states(&self, buffer: usize) -> Result<Box<dyn StateFeed>, ConnectError> {
        Ok(Box::new(
            self.subscribe::<State>(self.keys.state(), buffer)?,
        ))
    }

    fn diagnostics(&self) -> Result<Box<dyn DiagnosticsFeed>, ConnectError> {
        Ok(Box::new(
            self.subscribe::<Diagnostics>(self.keys.diagnostics(), 1)?,
        ))
    }

    fn events(&self) -> Result<Box<dyn EventFeed>, ConnectError> {
        Ok(Box::new(self.subscribe::<Event>(self.keys.events(), 64)?))
    }

    fn trajectory(&self) -> Result<Box<dyn PointSink>, ConnectError> {
        let key = self.keys.trajectory();
        let publisher = self
            .session
            .declare_publisher(key.clone())
            .encoding(wire::encoding::<TrajectoryPoint>())
            .wait()
            .map_err(|e| ConnectError::Remote(format!("cannot publish on `{key}`: {e}")))?;
        Ok(Box::new(Points {
            publisher,
            session: self.session.clone(),
            alive: self.keys.alive(),
            id: self.id(),
        }))
    }
}

/// A subscription whose samples are `T`s; samples that are not are skipped (and said once).
struct Feed<T> {
    sub: Subscriber<RingChannelHandler<Sample>>,
    session: Session,
    alive: String,
    _t: std::marker::PhantomData<T>,
}

impl<T: Payload> Feed<T> {
    fn decode(&self, s: &Sample) -> Option<T> {
        wire::decode_sample(s.encoding(), &s.payload().to_bytes()).ok()
    }

    fn try_next(&self) -> Option<T> {
        while let Ok(Some(s)) = self.sub.try_recv() {
            if let Some(v) = self.decode(&s) {
                return Some(v);
            }
        }
        None
    }

    fn latest(&self) -> Option<T> {
        let mut last = None;
        while let Some(v) = self.try_next() {
            last = Some(v);
        }
        last
    }

    fn next(&self, timeout: Duration) -> Option<T> {
        let deadline = std::time::Instant::now() + timeout;
        if let Some(v) = self.try_next() {
            return Some(v);
        }
        loop {
            let left = deadline.saturating_duration_since(std::time::Instant::now());
            match self.sub.recv_timeout(left) {
                Ok(Some(s)) => {
                    if let Some(v) = self.decode(&s) {
                        return Some(v);
                    }
                }
                _ => return None,
            }
        }
    }
}

impl StateFeed for Feed<State> {
    fn latest(&self) -> Option<State> {
        Feed::latest(self)
    }
    fn next(&self, timeout: Duration) -> Option<State> {
        Feed::next(self, timeout)
    }
    fn drain(&self, f: &mut dyn FnMut(&State)) -> usize {
        let mut n = 0;
        while let Some(s) = self.try_next() {
            f(&s);
            n += 1;
        }
        n
    }
    fn has_publisher(&self) -> bool {
        alive(&self.session, &self.alive)
    }
}

impl DiagnosticsFeed for Feed<Diagnostics> {
    fn latest(&self) -> Option<Diagnostics> {
        Feed::latest(self)
    }
    fn next(&self, timeout: Duration) -> Option<Diagnostics> {
        Feed::next(self, timeout)
    }
}

impl EventFeed for Feed<Event> {
    fn wait(&self, timeout: Duration) -> Vec<Event> {
        let mut out = Vec::new();
        if let Some(e) = Feed::next(self, timeout) {
            out.push(e);
            while let Some(e) = self.try_next() {
                out.push(e);
            }
        }
        out
    }
}

/// Trajectory points to the bridge; each carries this client's id (for the bridge's log).
/// Whose points the daemon takes is decided by the token they carry, as locally.
struct Points {
    publisher: Publisher<'static>,
    session: Session,
    alive: String,
    id: String,
}

impl PointSink for Points {
    fn send(&self, point: TrajectoryPoint) -> Result<(), PublishError> {
        self.publisher
            .put(wire::encode(&point))
            .attachment(self.id.clone())
            .wait()
            .map_err(PublishError)
    }
    fn has_subscriber(&self) -> bool {
        alive(&self.session, &self.alive)
    }
}
