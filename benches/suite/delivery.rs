//! State delivery latency: from the daemon's publish to a subscriber's receive in another
//! process, busy-polling and woken by an iceoryx2 event, beside a reference measured the
//! way iceoryx2's own publish-subscribe benchmark measures (a ping-pong between two
//! parties, round trip / 2), rebuilt here on the same crate version with the same payload
//! (`State`, 288 B), in alternated rounds.
//!
//! Ours: a thread at the daemon's scheduling (SCHED_FIFO 80 on CPU 1) publishes at 1 kHz
//! through the daemon's own `Services::publish_state`, stamping `t_ns` with the clock just
//! before; a child process on CPU 0 receives through `armd-client` and takes `now − t_ns`
//! (CLOCK_MONOTONIC is one clock for every process). In the event mode the publisher
//! notifies an event service after each publish and the child blocks on its listener.
//!
//! Reference: the same two CPUs and priorities, two services `a2b` and `b2a` (history 0,
//! buffer 1, safe overflow, as upstream's benchmark), the parent sends, the child answers
//! each sample at once; each iteration's round trip / 2 is one sample (upstream prints only
//! the mean, total time / 2n, which the context line also gives).
//!
//! The child is this bench re-run with `--delivery-child ROLE PREFIX COUNT`, at SCHED_FIFO
//! 70 so that other work on the machine does not queue in front of it. Our busy-polling
//! receiver sleeps from a sample until shortly before the next is due and polls from
//! there: a receiver spinning all the time at SCHED_FIFO would be throttled by the kernel
//! (`sched_rt_runtime_us`) for 50 ms of every second. Both sides run while
//! `/dev/cpu_dma_latency` is held at 0, as it is whenever armd runs.

use crate::procs::Proc;
use crate::report::{self, fmt_ns, Row};
use crate::stats::percentile;
use armd::services::Services;
use armd_client::Connection;
use armd_core::cycle::Bus;
use armd_ipc_types::{service, State};
use armd_rt::{hold_cpu_latency, now_ns, sleep_until_ns};
use iceoryx2::prelude::*;
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::time::{Duration, Instant};

/// The argument that makes this bench the delivery child.
pub const CHILD_ARG: &str = "--delivery-child";
/// The target: our p50 at most this many times the reference's.
const LIMIT: f64 = 1.5;
/// Samples a child discards first (the history sample, the first wake-ups).
const SKIP: usize = 50;
const PUB_CPU: usize = 1;
const SUB_CPU: usize = 0;
const PUB_PRIORITY: i32 = 80;
const SUB_PRIORITY: i32 = 70;
/// Our busy-polling receiver starts polling this long before the next sample is due.
const POLL_LEAD_NS: u64 = 200_000;
const PERIOD_NS: u64 = 1_000_000;
/// How long the ping-pong parent waits for its child's first answer.
const START: Duration = Duration::from_secs(30);
/// No sample for this long ends a child or a ping-pong: the other side is gone.
const SILENCE: Duration = Duration::from_secs(5);

/// How much to measure.
#[derive(Debug, Clone, Copy)]
pub struct Settings {
    pub rounds: usize,
    /// State samples the child records per round (one per ms).
    pub samples: usize,
    /// Ping-pong iterations per round.
    pub iterations: usize,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Mode {
    Busy,
    Event,
}

impl Mode {
    fn name(self) -> &'static str {
        match self {
            Mode::Busy => "busy",
            Mode::Event => "event",
        }
    }
}

/// Alternated rounds of ours and the reference per mode; the rows.
pub fn rows(prefix: &str, s: Settings, ctx: &mut Vec<String>) -> Vec<Row> {
    ctx.push(format!(
        "state delivery: {} alternated rounds per mode of {} samples at 1 kHz (ours) and \
         {} ping-pong iterations (reference); publisher SCHED_FIFO {PUB_PRIORITY} on CPU \
         {PUB_CPU}, receiver SCHED_FIFO {SUB_PRIORITY} on CPU {SUB_CPU}, /dev/cpu_dma_latency \
         held at 0; our busy receiver polls from {} µs before each sample is due; payload \
         State, {} B",
        s.rounds,
        s.samples,
        s.iterations,
        POLL_LEAD_NS / 1000,
        std::mem::size_of::<State>()
    ));
    // As armd holds it while it runs (rt.cpu_dma_latency_us = 0), for both sides.
    let _qos = hold_cpu_latency(0)
        .map_err(|e| {
            ctx.push(format!(
                "state delivery: /dev/cpu_dma_latency not held: {e}"
            ))
        })
        .ok();
    let mut rows = Vec::new();
    for mode in [Mode::Busy, Mode::Event] {
        let (mut ours, mut reference, mut paced) = (Vec::new(), Vec::new(), Vec::new());
        let mut total_ns = 0u64;
        for r in 0..s.rounds {
            let pfx = format!("{prefix}dlv{}{r}/", mode.name());
            eprintln!(
                "state delivery: round {}/{}: {}, ours",
                r + 1,
                s.rounds,
                mode.name()
            );
            ours.extend(ours_round(&pfx, mode, s.samples));
            eprintln!(
                "state delivery: round {}/{}: {}, ping-pong",
                r + 1,
                s.rounds,
                mode.name()
            );
            // Fresh service names per round: no port of an earlier round can linger.
            let (v, total) = ping_pong_round(&format!("{pfx}pp/"), mode, s.iterations, false);
            reference.extend(v);
            total_ns += total;
            eprintln!(
                "state delivery: round {}/{}: {}, ping-pong paced at 1 kHz",
                r + 1,
                s.rounds,
                mode.name()
            );
            paced.extend(ping_pong_round(&format!("{pfx}paced/"), mode, s.samples, true).0);
        }
        ours.sort_unstable();
        reference.sort_unstable();
        paced.sort_unstable();
        let mean = total_ns as f64 / (2.0 * (s.rounds * s.iterations) as f64);
        ctx.push(format!(
            "state delivery, {}: reference mean (upstream's figure, total / 2n) {}; ours: \
             {} samples, max {}",
            mode.name(),
            fmt_ns(mean as u64),
            ours.len(),
            fmt_ns(ours.last().copied().unwrap_or(0))
        ));
        rows.extend(mode_rows(mode, &ours, &reference, &paced));
    }
    rows
}

/// p50 (with the target) and p99 against the reference, then p50 against the reference
/// paced at 1 kHz (no target: it shows how much of the gap is the pacing).
fn mode_rows(mode: Mode, ours: &[u64], reference: &[u64], paced: &[u64]) -> Vec<Row> {
    let case = match mode {
        Mode::Busy => "state delivery, busy-polling",
        Mode::Event => "state delivery, event-woken",
    };
    let who = match mode {
        Mode::Busy => "iceoryx2 ping-pong / 2",
        Mode::Event => "iceoryx2 ping-pong + event / 2",
    };
    let row = |metric: &str, o: u64, r: u64, who: &str, limit: Option<f64>| Row {
        case: case.into(),
        metric: metric.into(),
        ours: fmt_ns(o),
        reference: format!("{} ({who})", fmt_ns(r)),
        ratio: report::ratio(o as f64, r as f64),
        target: limit.map_or_else(String::new, |l| {
            format!("≤ {l}× {}", report::verdict(o as f64 <= l * r as f64))
        }),
    };
    let p = |v: &[u64], q: f64| percentile(v, q);
    vec![
        row("p50", p(ours, 0.5), p(reference, 0.5), who, Some(LIMIT)),
        row("p99", p(ours, 0.99), p(reference, 0.99), who, None),
        row(
            PACED_METRIC,
            p(ours, 0.5),
            p(paced, 0.5),
            &format!("{who}, paced at 1 kHz"),
            None,
        ),
    ]
}

/// The metric of the row against the paced reference.
pub const PACED_METRIC: &str = "p50 vs paced";

/// Pins the calling thread to `cpu` and, if given, makes it SCHED_FIFO `priority`.
fn place_thread(cpu: usize, priority: Option<i32>) {
    // SAFETY: an all-zero cpu_set_t is a valid empty set; CPU_SET writes inside it.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(cpu, &mut set);
        libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set);
    }
    if let Some(p) = priority {
        let param = libc::sched_param { sched_priority: p };
        // SAFETY: pid 0 is the calling thread; `param` is a valid sched_param.
        if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } != 0 {
            eprintln!("state delivery: SCHED_FIFO {p} refused");
        }
    }
}

fn node() -> Node<ipc::Service> {
    NodeBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .expect("iceoryx2 node")
}

fn name(prefix: &str, suffix: &str) -> ServiceName {
    ServiceName::new(&service::name(prefix, suffix)).expect("service name")
}

/// The event service the publisher notifies after each state sample (event mode).
const READY: &str = "bench-state-ready";

/// Runs this bench as a child in `role`; returns its stdout.
fn child(role: &str, prefix: &str, count: usize) -> String {
    let exe = std::env::current_exe().expect("own executable");
    let mut cmd = Command::new(exe);
    cmd.args([CHILD_ARG, role, prefix, &count.to_string()])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .env("ARMD_LOG", "warn,iceoryx2=error");
    Proc::spawn("delivery child", &mut cmd).output()
}

fn parse(out: &str) -> Vec<u64> {
    out.lines().filter_map(|l| l.trim().parse().ok()).collect()
}

/// One round of ours: the daemon's services publishing at 1 kHz, a child receiving.
fn ours_round(prefix: &str, mode: Mode, samples: usize) -> Vec<u64> {
    let stop = Arc::new(AtomicBool::new(false));
    let (ready_tx, ready_rx) = mpsc::channel();
    let publisher = {
        let (stop, prefix) = (stop.clone(), prefix.to_string());
        std::thread::spawn(move || {
            place_thread(PUB_CPU, Some(PUB_PRIORITY));
            let mut services = Services::create(&prefix).expect("daemon services");
            let node = node();
            let notifier = node
                .service_builder(&name(&prefix, READY))
                .event()
                .open_or_create()
                .expect("event service")
                .notifier_builder()
                .create()
                .expect("notifier");
            ready_tx.send(()).expect("ready");
            let (mut next, mut seq) = (now_ns(), 0);
            while !stop.load(Ordering::Relaxed) {
                next += 1_000_000;
                sleep_until_ns(next);
                seq += 1;
                let s = State {
                    seq,
                    t_ns: now_ns(),
                    ..State::default()
                };
                services.publish_state(&s);
                if mode == Mode::Event {
                    let _ = notifier.notify();
                }
            }
        })
    };
    ready_rx.recv().expect("publisher started");
    let role = format!("ours-{}", mode.name());
    let out = child(&role, prefix, samples);
    stop.store(true, Ordering::Relaxed);
    publisher.join().expect("publisher thread");
    parse(&out)
}

type PingPub = iceoryx2::port::publisher::Publisher<ipc::Service, State, ()>;
type PingSub = iceoryx2::port::subscriber::Subscriber<ipc::Service, State, ()>;

/// One side of the ping-pong: its publisher and notifier towards the peer, its subscriber
/// and listener from it.
struct Side {
    tx: PingPub,
    rx: PingSub,
    notifier: iceoryx2::port::notifier::Notifier<ipc::Service>,
    listener: iceoryx2::port::listener::Listener<ipc::Service>,
    mode: Mode,
    _node: Node<ipc::Service>,
}

impl Side {
    /// `out`/`inp`: the service names it sends on and receives from; `create` on the
    /// parent's side, open (retrying until the parent made them) on the child's.
    fn new(prefix: &str, out: &str, inp: &str, mode: Mode, create: bool) -> Self {
        let node = node();
        let deadline = Instant::now() + SILENCE;
        let pubsub = |n: &str| loop {
            let b = node
                .service_builder(&name(prefix, n))
                .publish_subscribe::<State>()
                .history_size(0)
                .subscriber_max_buffer_size(1)
                .enable_safe_overflow(true);
            // Two error types, one message: each boxed as the error it is.
            let r: Result<_, Box<dyn std::error::Error>> = if create {
                b.create().map_err(Into::into)
            } else {
                b.open().map_err(Into::into)
            };
            match r {
                Ok(s) => return s,
                Err(e) if Instant::now() > deadline => panic!("ping-pong service {n}: {e}"),
                Err(_) => std::thread::sleep(Duration::from_millis(5)),
            }
        };
        let event = |n: &str| {
            node.service_builder(&name(prefix, &format!("{n}-ev")))
                .event()
                .open_or_create()
                .expect("ping-pong event")
        };
        let (svc_out, svc_in) = (pubsub(out), pubsub(inp));
        Self {
            tx: svc_out.publisher_builder().create().expect("publisher"),
            rx: svc_in.subscriber_builder().create().expect("subscriber"),
            notifier: event(out).notifier_builder().create().expect("notifier"),
            listener: event(inp).listener_builder().create().expect("listener"),
            mode,
            _node: node,
        }
    }

    /// Sends `seq`; `t_ns`: when it was due (the paced pings), else 0.
    fn send(&self, seq: u64, t_ns: u64) {
        let sample = self.tx.loan_uninit().expect("loan");
        sample
            .write_payload(State {
                seq,
                t_ns,
                ..State::default()
            })
            .send()
            .expect("send");
        if self.mode == Mode::Event {
            self.notifier.notify().expect("notify");
        }
    }

    /// The next sample's `seq` and `t_ns`, busy-polling or blocked on the listener; None
    /// after `wait` of silence.
    fn receive(&self, wait: Duration) -> Option<(u64, u64)> {
        let deadline = Instant::now() + wait;
        loop {
            if let Some(s) = self.rx.receive().expect("receive") {
                return Some((s.payload().seq, s.payload().t_ns));
            }
            match self.mode {
                Mode::Busy => {
                    if Instant::now() > deadline {
                        return None;
                    }
                }
                Mode::Event => {
                    let left = deadline.saturating_duration_since(Instant::now());
                    if left.is_zero() {
                        return None;
                    }
                    let _ = self.listener.timed_wait_one(left);
                }
            }
        }
    }
}

/// Sequence number that ends the child's answering loop.
const STOP: u64 = u64::MAX;

/// One round of the reference: `iterations` round trips / 2 (ns) and their total time;
/// `paced`: one ping per period, as armd's stream comes, instead of back to back.
fn ping_pong_round(prefix: &str, mode: Mode, iterations: usize, paced: bool) -> (Vec<u64>, u64) {
    let (ready_tx, ready_rx) = mpsc::channel();
    let measure = {
        let prefix = prefix.to_string();
        std::thread::spawn(move || {
            place_thread(PUB_CPU, Some(PUB_PRIORITY));
            let side = Side::new(&prefix, "a2b", "b2a", mode, true);
            ready_tx.send(()).expect("ready");
            // The child's ports connect inside the first sends: ping until it answers.
            let start = Instant::now();
            loop {
                side.send(0, 0);
                if side.receive(Duration::from_millis(20)).is_some() {
                    break;
                }
                // A child process can take seconds to start on a loaded machine.
                assert!(start.elapsed() < START, "ping-pong child never answered");
            }
            // Answers to the other pings of the handshake may still come: let them.
            std::thread::sleep(Duration::from_millis(30));
            while side.receive(Duration::ZERO).is_some() {}
            let mut half = Vec::with_capacity(iterations);
            let t0 = now_ns();
            let mut due = t0;
            for i in 1..=iterations as u64 {
                if paced {
                    due += PERIOD_NS;
                    sleep_until_ns(due);
                }
                let t = now_ns();
                side.send(i, due);
                while side.receive(SILENCE).expect("ping-pong child stopped").0 != i {}
                half.push((now_ns() - t) / 2);
            }
            let total = now_ns() - t0;
            side.send(STOP, 0);
            (half, total)
        })
    };
    ready_rx.recv().expect("ping-pong parent started");
    let role = format!("{}-{}", if paced { "paced" } else { "pong" }, mode.name());
    let out = child(&role, prefix, iterations);
    if !out.trim().is_empty() {
        eprintln!("ping-pong child: {}", out.trim());
    }
    measure.join().expect("ping-pong parent thread")
}

/// The child's side: `--delivery-child ROLE PREFIX COUNT`. Exits the process.
pub fn child_main(args: &[String]) -> ! {
    let [role, prefix, count] = args else {
        eprintln!("usage: {CHILD_ARG} ROLE PREFIX COUNT");
        std::process::exit(2);
    };
    let count: usize = count.parse().expect("COUNT");
    let mode = if role.ends_with("event") {
        Mode::Event
    } else {
        Mode::Busy
    };
    place_thread(SUB_CPU, Some(SUB_PRIORITY));
    if role.starts_with("ours") {
        receive_states(prefix, mode, count);
    } else {
        answer(prefix, mode, role.starts_with("paced"));
    }
    std::process::exit(0)
}

/// Receives `count` state samples (after [`SKIP`]) and prints `now − t_ns` of each.
fn receive_states(prefix: &str, mode: Mode, count: usize) {
    let conn = Connection::connect(prefix, "bench-rx").expect("connect to the publisher");
    let sub = conn.state_subscriber_with_buffer(256).expect("state sub");
    let node = node();
    let listener = node
        .service_builder(&name(prefix, READY))
        .event()
        .open_or_create()
        .expect("event service")
        .listener_builder()
        .create()
        .expect("listener");
    let mut lat = Vec::with_capacity(count + SKIP);
    let (mut last, mut last_t) = (Instant::now(), None);
    while lat.len() < count + SKIP {
        match (mode, last_t) {
            (Mode::Event, _) => {
                let _ = listener.timed_wait_one(Duration::from_millis(100));
            }
            (Mode::Busy, Some(t)) => sleep_until_ns(t + PERIOD_NS - POLL_LEAD_NS),
            (Mode::Busy, None) => {}
        }
        let n = loop {
            let n = sub.drain(|s| {
                lat.push(now_ns().saturating_sub(s.t_ns));
                last_t = Some(s.t_ns);
            });
            if n > 0 || mode == Mode::Event || last.elapsed() > SILENCE {
                break n;
            }
        };
        if n > 0 {
            last = Instant::now();
        } else if last.elapsed() > SILENCE {
            panic!("no state for {SILENCE:?}");
        }
    }
    let text: Vec<String> = lat[SKIP..].iter().map(u64::to_string).collect();
    println!("{}", text.join("\n"));
}

/// Answers every ping at once until [`STOP`] or silence. Paced and busy-polling, it
/// sleeps until shortly before the next ping is due, as our receiver does.
fn answer(prefix: &str, mode: Mode, paced: bool) {
    let side = Side::new(prefix, "b2a", "a2b", mode, false);
    while let Some((seq, due)) = side.receive(SILENCE) {
        if seq == STOP {
            return;
        }
        side.send(seq, 0);
        if paced && mode == Mode::Busy && due > 0 {
            sleep_until_ns(due + PERIOD_NS - POLL_LEAD_NS);
        }
    }
    println!("ping-pong child: silence, stopping");
}
