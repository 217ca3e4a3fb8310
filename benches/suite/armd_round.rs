//! One round of the real daemon: start it, follow its State stream, stop it.

use crate::procs::{self, Proc};
use crate::stats::Pool;
use armd_client::{Connection, StateSubscriber};
use armd_ipc_types::{service, State};
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubService;
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// Samples the bench's subscriber can hold: the daemon's maximum.
const BUFFER: usize = 256;
/// How often the bench drains its subscriber.
const DRAIN_EVERY: Duration = Duration::from_millis(5);
/// Discarded after the state starts flowing (and the extra monitors are attached).
const WARM_UP: Duration = Duration::from_millis(500);
const START_TIMEOUT: Duration = Duration::from_secs(10);

/// The plant the daemon drives.
#[derive(Debug, Clone)]
pub enum Plant {
    /// The built-in simulator (the default configuration: no extra arguments).
    Sim,
    /// `--plant serial --port PATH`, e.g. arm-vdev's pseudo-terminal.
    Serial { port: String },
}

impl Plant {
    fn args(&self) -> Vec<String> {
        match self {
            Plant::Sim => Vec::new(),
            Plant::Serial { port } => {
                vec![
                    "--plant".into(),
                    "serial".into(),
                    "--port".into(),
                    port.clone(),
                ]
            }
        }
    }
}

/// Who watches the state besides the bench's own draining subscriber.
#[derive(Debug, Clone)]
pub enum Monitors {
    /// Nobody else.
    One,
    /// `armctl watch --rate 10` processes.
    Watchers { armctl: PathBuf, count: usize },
    /// A second subscriber in the bench that is never drained.
    Stuck,
}

impl Monitors {
    /// State subscribers attached in this case, the bench's own included.
    pub fn expected(&self) -> usize {
        match self {
            Monitors::One => 1,
            Monitors::Watchers { count, .. } => 1 + count,
            Monitors::Stuck => 2,
        }
    }
}

/// What one round saw besides the samples.
#[derive(Debug, Default, Clone)]
pub struct RoundInfo {
    /// Scheduling of the `armd-rt` thread.
    pub rt_thread: String,
    /// Involuntary context switches of `armd-rt` while measured.
    pub involuntary: u64,
    pub subscribers: usize,
    pub exit_code: Option<i32>,
    pub vm_lck_kb: Option<u64>,
    /// utime + stime of the daemon over the measured window, clock ticks.
    pub cpu_ticks: u64,
    /// The measured window's wall time.
    pub wall: Duration,
    /// VmRSS and VmHWM at the end of the window, kB.
    pub vm_rss_kb: Option<u64>,
    pub vm_hwm_kb: Option<u64>,
    /// How the daemon's CPU time since start splits over its threads.
    pub threads: String,
}

/// Runs the daemon on `plant` for `measure` after its warm-up and returns its pooled
/// samples.
pub fn round(
    prefix: &str,
    monitors: &Monitors,
    measure: Duration,
    plant: &Plant,
) -> (Pool, RoundInfo) {
    let mut armd = procs::spawn_armd(prefix, &plant.args());
    let mut info = RoundInfo::default();
    let pool = {
        let conn = connect(prefix, &armd);
        let probe = Probe::open(prefix);
        let sub = conn
            .state_subscriber_with_buffer(BUFFER)
            .expect("state subscriber");
        wait_for_state(&sub, &mut armd);
        let mut extras = attach(monitors, &conn, prefix);
        probe.wait_for(monitors.expected());
        let mut rec = Recorder::default();
        drain_for(&sub, &mut rec, WARM_UP);
        rec.start();
        let rt_dir = procs::rt_thread_dir(armd.pid()).unwrap_or_default();
        info.rt_thread = procs::describe_task(&rt_dir);
        info.subscribers = probe.subscribers();
        let invol0 = procs::involuntary_switches(&rt_dir);
        let (t0, ticks0) = (Instant::now(), procs::cpu_ticks(armd.pid()));
        drain_for(&sub, &mut rec, measure);
        let ticks1 = procs::cpu_ticks(armd.pid());
        let invol1 = procs::involuntary_switches(&rt_dir);
        info.involuntary = invol1.zip(invol0).map_or(0, |(b, a)| b - a);
        info.wall = t0.elapsed();
        info.cpu_ticks = ticks1.zip(ticks0).map_or(0, |(b, a)| b - a);
        let status = format!("/proc/{}/status", armd.pid());
        info.vm_rss_kb = procs::status_kb(&status, "VmRSS");
        info.vm_hwm_kb = procs::status_kb(&status, "VmHWM");
        info.vm_lck_kb = procs::status_kb(&status, "VmLck");
        info.threads = procs::thread_shares(armd.pid());
        extras.check_alive();
        let mut pool = rec.finish();
        pool.cpu_ns = info.cpu_ticks * 1_000_000_000 / procs::clock_ticks_per_s();
        pool
    };
    info.exit_code = armd.terminate(Duration::from_secs(5));
    if info.exit_code != Some(0) {
        eprintln!("armd exited with {:?} after SIGTERM", info.exit_code);
    }
    (pool, info)
}

/// Connects once the daemon has created its services.
pub fn connect(prefix: &str, armd: &Proc) -> Connection {
    let start = Instant::now();
    loop {
        match Connection::connect(prefix, "bench") {
            Ok(c) => return c,
            Err(e) if start.elapsed() > START_TIMEOUT => {
                panic!("armd (pid {}) did not come up: {e}", armd.pid())
            }
            Err(_) => std::thread::sleep(Duration::from_millis(20)),
        }
    }
}

/// Waits until the state flows. The services exist before the plant is open, so on the
/// serial plant this also waits out the handshake (up to `serial.handshake_timeout_ms`);
/// a failed handshake ends the daemon.
pub fn wait_for_state(sub: &StateSubscriber, armd: &mut Proc) {
    let start = Instant::now();
    while sub.next(Duration::from_millis(100)).is_none() {
        if !armd.alive() {
            panic!("armd (pid {}) exited before publishing state", armd.pid());
        }
        if start.elapsed() > START_TIMEOUT {
            panic!("armd (pid {}) publishes no state", armd.pid());
        }
    }
}

/// Drains every [`DRAIN_EVERY`] for `span`.
pub fn drain_for(sub: &StateSubscriber, rec: &mut Recorder, span: Duration) {
    let end = Instant::now() + span;
    while Instant::now() < end {
        std::thread::sleep(DRAIN_EVERY);
        sub.drain(|s| rec.push(s));
    }
}

/// The extra monitors of a round; dropping them stops them.
struct Extras {
    watchers: Vec<Proc>,
    _stuck: Option<StateSubscriber>,
}

impl Extras {
    fn check_alive(&mut self) {
        let mut dead = 0;
        for w in &mut self.watchers {
            dead += usize::from(!w.alive());
        }
        if dead > 0 {
            eprintln!("{dead} armctl watch processes exited during the round");
        }
    }
}

impl Drop for Extras {
    /// One SIGTERM each (a second one makes `armctl watch` exit without releasing its
    /// port), then waits for all of them.
    fn drop(&mut self) {
        for w in &self.watchers {
            w.signal(libc::SIGTERM);
        }
        for w in self.watchers.drain(..) {
            w.wait_exit(Duration::from_secs(2));
        }
    }
}

fn attach(monitors: &Monitors, conn: &Connection, prefix: &str) -> Extras {
    let mut extras = Extras {
        watchers: Vec::new(),
        _stuck: None,
    };
    match monitors {
        Monitors::One => {}
        Monitors::Watchers { armctl, count } => {
            extras.watchers = (0..*count)
                .map(|_| procs::spawn_watcher(armctl, prefix))
                .collect();
        }
        Monitors::Stuck => {
            extras._stuck = Some(conn.state_subscriber_with_buffer(BUFFER).expect("stuck"));
        }
    }
    extras
}

/// Collects latency and compute time per sample; checks `seq` contiguity throughout and
/// counts gaps only while measuring.
#[derive(Default)]
pub struct Recorder {
    measuring: bool,
    last_seq: Option<u64>,
    first: Option<State>,
    last: Option<State>,
    pool: Pool,
}

impl Recorder {
    fn start(&mut self) {
        self.measuring = true;
    }

    fn push(&mut self, s: &State) {
        let gap = self.last_seq.map_or(0, |l| s.seq.saturating_sub(l + 1));
        self.last_seq = Some(s.seq);
        if !self.measuring {
            return;
        }
        self.pool.lost += gap;
        self.first.get_or_insert(*s);
        self.last = Some(*s);
        self.pool.latency.push(s.wake_latency_ns);
        self.pool.cycle.push(s.cycle_ns);
        self.pool.max_latency = self.pool.max_latency.max(s.wake_latency_ns);
        self.pool.faults |= s.faults;
    }

    fn finish(mut self) -> Pool {
        if let (Some(a), Some(b)) = (self.first, self.last) {
            self.pool.overruns = b.overruns - a.overruns;
            self.pool.duration_ns = b.t_ns - a.t_ns;
        }
        self.pool.rounds = 1;
        self.pool
    }
}

/// The daemon's state service seen from outside, to count its subscribers.
struct Probe {
    // Service before node: the node must outlive it.
    svc: Option<PubSubService<ipc::Service, State, ()>>,
    _node: Node<ipc::Service>,
}

impl Probe {
    fn open(prefix: &str) -> Self {
        let node = NodeBuilder::new()
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .expect("iceoryx2 node");
        let name = ServiceName::new(&service::name(prefix, service::STATE)).expect("name");
        let svc = node
            .service_builder(&name)
            .publish_subscribe::<State>()
            .open()
            .ok();
        Self { svc, _node: node }
    }

    fn subscribers(&self) -> usize {
        self.svc
            .as_ref()
            .map_or(0, |s| s.dynamic_config().number_of_subscribers())
    }

    /// Waits up to 20 s (a loaded machine starts 15 processes slowly) until `n`
    /// subscribers are attached.
    fn wait_for(&self, n: usize) {
        let start = Instant::now();
        while self.subscribers() < n && start.elapsed() < Duration::from_secs(20) {
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}
