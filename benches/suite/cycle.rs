//! The daemon's cycle in-process with its real iceoryx2 services (a fake clock runs cycles
//! back to back, a client streams setpoints, monitors drain the state between cycles):
//! compute time per controller beside the bare control math of the same law, the cost of
//! 4 and 16 monitors and of one that never reads, what a monitor connecting or leaving
//! costs (iceoryx2 connects new subscribers inside the publisher's next `send`), and the
//! heap allocations of every measured cycle (the suite's counting allocator).

use crate::alloc_count::counted;
use crate::report::{self, fmt_ns, Row};
use crate::stats::percentile;
use armd::rt::SystemHost;
use armd::services::Services;
use armd_config::{Config, ControllerKind};
use armd_core::control::ControlCore;
use armd_core::cycle::ControlLoop;
use armd_core::cycle::Tick;
use armd_core::model::ArmModel;
use armd_core::plant::{Plant, SimPlant};
use armd_core::traj::Setpoint as Desired;
use armd_core::Joints;
use armd_ipc_types::{service, text, Command, CommandCode, ControllerCode, Reply, Setpoint, State};
use armd_rt::now_ns;
use iceoryx2::prelude::*;

type Sub = iceoryx2::port::subscriber::Subscriber<ipc::Service, State, ()>;
type SetpointPub = iceoryx2::port::publisher::Publisher<ipc::Service, Setpoint, ()>;

/// Cycles run before each measured case.
const WARM_UP: usize = 200;

struct Bench {
    daemon: ControlLoop<SimPlant>,
    services: Services,
    node: Node<ipc::Service>,
    prefix: String,
    k: u64,
    /// Heap allocations made inside measured cycles, and those cycles.
    allocs: u64,
    counted_cycles: u64,
}

impl Bench {
    fn new(prefix: &str) -> Self {
        let cfg = Config::default();
        let q0 = Joints::from(cfg.plant.initial_q_rad);
        let plant = SimPlant::new(ArmModel::default(), &cfg.plant, cfg.period_s(), q0);
        Self {
            daemon: ControlLoop::new(&cfg, plant, q0, 1),
            services: Services::create(prefix).expect("services"),
            node: NodeBuilder::new()
                .signal_handling_mode(SignalHandlingMode::Disabled)
                .create::<ipc::Service>()
                .expect("node"),
            prefix: prefix.to_string(),
            k: 0,
            allocs: 0,
            counted_cycles: 0,
        }
    }

    /// One cycle; returns its compute time (ns) and the heap allocations it made.
    fn cycle(&mut self) -> (u64, u64) {
        self.k += 1;
        let tick = Tick {
            deadline_ns: self.k * 1_000_000,
            woke_ns: self.k * 1_000_000,
            latency_ns: 0,
            missed: 0,
        };
        let (ns, allocs) = counted(|| {
            let start = now_ns();
            self.daemon.cycle(&mut self.services, &SystemHost, &tick);
            now_ns() - start
        });
        (ns, allocs)
    }

    fn name(&self, s: &str) -> ServiceName {
        ServiceName::new(&service::name(&self.prefix, s)).expect("service name")
    }

    fn monitor(&self) -> Sub {
        let svc = self
            .node
            .service_builder(&self.name(service::STATE))
            .publish_subscribe::<State>()
            .open()
            .expect("state service");
        svc.subscriber_builder()
            .buffer_size(256)
            .create()
            .expect("subscriber")
    }

    /// Sends a command and runs cycles (not measured) until its reply.
    fn command(&mut self, code: CommandCode, arg: u32) -> Reply {
        let svc = self
            .node
            .service_builder(&self.name(service::COMMAND))
            .request_response::<Command, Reply>()
            .open()
            .expect("command service");
        let client = svc.client_builder().create().expect("client");
        let cmd = Command {
            code: code.code(),
            arg,
            pid: std::process::id(),
            name: text("bench"),
            ..Command::default()
        };
        let pending = client.send_copy(cmd).expect("send command");
        loop {
            self.cycle();
            if let Some(r) = pending.receive().expect("reply") {
                return *r.payload();
            }
        }
    }
}

/// A client streaming a slow sine around the initial pose, one setpoint per cycle.
struct Stream {
    publisher: SetpointPub,
    token: u64,
    seq: u64,
    q0: Joints,
}

impl Stream {
    /// `n` cycles, each after one setpoint, the monitors drained after each; the compute
    /// times, ns. The cycles' allocations are added to the bench's count.
    fn run(&mut self, b: &mut Bench, monitors: &[Sub], n: usize) -> Vec<u64> {
        (0..n)
            .map(|_| {
                self.seq += 1;
                let a = 0.02 * (self.seq as f64 * 0.003).sin();
                let sp = Setpoint {
                    token: self.token,
                    seq: self.seq,
                    q: (self.q0 + Joints::repeat(a)).into(),
                    ..Setpoint::default()
                };
                self.publisher.send_copy(sp).expect("setpoint");
                let (t, allocs) = b.cycle();
                b.allocs += allocs;
                b.counted_cycles += 1;
                for m in monitors {
                    while m.receive().expect("receive").is_some() {}
                }
                t
            })
            .collect()
    }

    /// [`Stream::run`] without counting: warm-up, and cycles next to a monitor's churn.
    fn run_uncounted(&mut self, b: &mut Bench, monitors: &[Sub], n: usize) -> Vec<u64> {
        let (allocs, cycles) = (b.allocs, b.counted_cycles);
        let t = self.run(b, monitors, n);
        (b.allocs, b.counted_cycles) = (allocs, cycles);
        t
    }
}

/// p50 and p99 of `v`, ns.
fn p50_p99(mut v: Vec<u64>) -> (u64, u64) {
    v.sort_unstable();
    (percentile(&v, 0.5), percentile(&v, 0.99))
}

/// The same law's bare math per period: read → estimate → control → write on a plant,
/// no supervisor, no IPC; p50 and p99 of `n` periods, ns.
fn math_only(kind: ControllerKind, n: usize) -> (u64, u64) {
    let cfg = Config::default();
    let q0 = Joints::from(cfg.plant.initial_q_rad);
    let model = ArmModel::from_config(&cfg.model);
    let mut plant = SimPlant::new(model, &cfg.plant, cfg.period_s(), q0);
    let mut core = ControlCore::new(kind, &cfg.controller, model, cfg.period_s(), q0);
    let times = (0..WARM_UP + n)
        .map(|i| {
            let a = 0.02 * (i as f64 * 0.003).sin();
            let des = Desired::rest(q0 + Joints::repeat(a));
            let start = now_ns();
            let q = plant.read().expect("read").q;
            let out = core.step(&q, &des);
            plant.write(&out.tau, true).expect("write");
            now_ns() - start
        })
        .skip(WARM_UP)
        .collect();
    p50_p99(times)
}

fn pair_rows(case: &str, ours: (u64, u64), base: (u64, u64), who: &str) -> [Row; 2] {
    let row = |metric: &str, o: u64, r: u64| Row {
        case: case.into(),
        metric: metric.into(),
        ours: fmt_ns(o),
        reference: format!("{} ({who})", fmt_ns(r)),
        ratio: report::ratio(o as f64, r as f64),
        target: String::new(),
    };
    [
        row("cycle p50", ours.0, base.0),
        row("cycle p99", ours.1, base.1),
    ]
}

/// What the cycle section measured: its rows, the allocation count and the cycles counted.
pub struct Cycles {
    pub rows: Vec<Row>,
    pub scaling: Vec<Row>,
    pub allocs: u64,
    pub cycles: u64,
}

/// `n` measured cycles per case.
pub fn measure(n: usize, ctx: &mut Vec<String>) -> Cycles {
    let mut b = Bench::new(&format!("bench_cycle_{}/", std::process::id()));
    b.command(CommandCode::Enable, 0);
    let token = b.command(CommandCode::TakeControl, 0).token;
    let publisher = b
        .node
        .service_builder(&b.name(service::SETPOINT))
        .publish_subscribe::<Setpoint>()
        .open()
        .expect("setpoint service")
        .publisher_builder()
        .create()
        .expect("setpoint publisher");
    let q0 = Joints::from(Config::default().plant.initial_q_rad);
    let mut stream = Stream {
        publisher,
        token,
        seq: 0,
        q0,
    };
    let mut monitors = vec![b.monitor()];
    let mut rows = Vec::new();
    for kind in ControllerKind::ALL {
        let code = ControllerCode::from(kind).code();
        b.command(CommandCode::SelectController, code);
        stream.run_uncounted(&mut b, &monitors, WARM_UP);
        let ours = p50_p99(stream.run(&mut b, &monitors, n));
        let case = format!("cycle in-process, {}", kind.name());
        rows.extend(pair_rows(
            &case,
            ours,
            math_only(kind, n),
            "control math only",
        ));
    }
    b.command(CommandCode::SelectController, ControllerCode::PidFf.code());
    let scaling = scaling(&mut b, &mut stream, &mut monitors, n);
    rows.extend(churn(&mut b, &mut stream, &monitors, ctx));
    ctx.push(format!(
        "cycle in-process: {n} cycles per case after {WARM_UP} of warm-up, setpoints \
         streamed, fake clock; reference: the same law's read → estimate → control → write \
         on the simulated plant without supervisor or IPC"
    ));
    Cycles {
        rows,
        scaling,
        allocs: b.allocs,
        cycles: b.counted_cycles,
    }
}

/// pid-ff with 1, 4 and 16 monitors, and 1 plus one that never reads.
fn scaling(b: &mut Bench, stream: &mut Stream, monitors: &mut Vec<Sub>, n: usize) -> Vec<Row> {
    stream.run_uncounted(b, monitors, WARM_UP);
    let one = p50_p99(stream.run(b, monitors, n));
    let mut rows = Vec::new();
    for count in [4, 16] {
        while monitors.len() < count {
            monitors.push(b.monitor());
        }
        stream.run_uncounted(b, monitors, WARM_UP);
        let many = p50_p99(stream.run(b, monitors, n));
        let case = format!("{count} monitors, in-process");
        rows.extend(pair_rows(&case, many, one, "1 monitor"));
    }
    monitors.truncate(1);
    let _stuck = b.monitor(); // connected, never read: it only loses its oldest samples
    stream.run_uncounted(b, monitors, WARM_UP);
    let stuck = p50_p99(stream.run(b, monitors, n));
    rows.extend(pair_rows(
        "+1 never-read monitor, in-process",
        stuck,
        one,
        "1 monitor",
    ));
    rows
}

/// The first cycle after a monitor connects, and after one leaves, against the steady
/// cycles around them (50 of each). Their allocations go to the context, not the count:
/// iceoryx2 (de)registers the port inside that `send`.
fn churn(b: &mut Bench, stream: &mut Stream, monitors: &[Sub], ctx: &mut Vec<String>) -> Vec<Row> {
    let (mut connect, mut disconnect, mut steady) = (Vec::new(), Vec::new(), Vec::new());
    let (mut connect_allocs, mut disconnect_allocs) = (0, 0);
    for _ in 0..50 {
        steady.extend(stream.run_uncounted(b, monitors, 20));
        let m = b.monitor();
        let (t, a) = b.cycle();
        connect.push(t);
        connect_allocs += a;
        steady.extend(stream.run_uncounted(b, monitors, 20));
        drop(m);
        let (t, a) = b.cycle();
        disconnect.push(t);
        disconnect_allocs += a;
    }
    ctx.push(format!(
        "cycle in-process: heap allocations in the 50 cycles during which a monitor \
         connected: {connect_allocs}, disconnected: {disconnect_allocs} (inside iceoryx2's \
         send; not steady state)"
    ));
    let steady = p50_p99(steady);
    let mut rows = Vec::new();
    for (case, v) in [
        ("a monitor connects", connect),
        ("a monitor disconnects", disconnect),
    ] {
        let [p50, _] = pair_rows(case, p50_p99(v), steady, "steady cycles around");
        rows.push(p50);
    }
    rows
}

/// The zero-allocation row: heap allocations per steady cycle over every measured cycle.
pub fn alloc_row(c: &Cycles) -> Row {
    Row {
        case: "cycle in-process, all cases".into(),
        metric: "heap allocations / cycle".into(),
        ours: format!("{} in {} cycles", c.allocs, c.cycles),
        reference: "0 (target)".into(),
        ratio: "—".into(),
        target: format!("= 0 {}", report::verdict(c.allocs == 0)),
    }
}
