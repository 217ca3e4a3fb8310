//! The daemon's cycle in-process with its real iceoryx2 services (a fake clock runs cycles
//! back to back): compute time per controller, with 1 and 16 monitors, and the cost of a
//! monitor connecting or disconnecting (iceoryx2 connects new subscribers inside the
//! publisher's next `send`). Prints a table of medians and p99s measured in one run.
//! Run: `cargo bench -p armd --bench loop_cycle`.

use armd::model::ArmModel;
use armd::plant::SimPlant;
use armd::rt::{now_ns, Tick};
use armd::runloop::Daemon;
use armd::services::Services;
use armd::Joints;
use armd_config::{Config, ControllerKind};
use armd_ipc_types::{service, text, Command, CommandCode, ControllerCode, Reply, Setpoint, State};
use iceoryx2::prelude::*;

type Sub = iceoryx2::port::subscriber::Subscriber<ipc::Service, State, ()>;

struct Bench {
    daemon: Daemon<SimPlant>,
    services: Services,
    node: Node<ipc::Service>,
    prefix: String,
    k: u64,
}

impl Bench {
    fn new(prefix: &str) -> Self {
        let cfg = Config::default();
        let q0 = Joints::from(cfg.plant.initial_q_rad);
        let plant = SimPlant::new(ArmModel::default(), &cfg.plant, cfg.period_s(), q0);
        Self {
            daemon: Daemon::new(&cfg, plant, q0, 1),
            services: Services::create(prefix).unwrap(),
            node: NodeBuilder::new().create::<ipc::Service>().unwrap(),
            prefix: prefix.to_string(),
            k: 0,
        }
    }

    /// One cycle; returns its compute time in ns.
    fn cycle(&mut self) -> u64 {
        self.k += 1;
        let tick = Tick {
            deadline_ns: self.k * 1_000_000,
            woke_ns: self.k * 1_000_000,
            latency_ns: 0,
            missed: 0,
        };
        let start = now_ns();
        self.daemon.cycle(&self.services, &tick, now_ns);
        now_ns() - start
    }

    fn name(&self, s: &str) -> ServiceName {
        ServiceName::new(&service::name(&self.prefix, s)).unwrap()
    }

    fn monitor(&self) -> Sub {
        let svc = self
            .node
            .service_builder(&self.name(service::STATE))
            .publish_subscribe::<State>()
            .open()
            .unwrap();
        svc.subscriber_builder().buffer_size(256).create().unwrap()
    }

    fn command(&mut self, cmd: Command) -> Reply {
        let svc = self
            .node
            .service_builder(&self.name(service::COMMAND))
            .request_response::<Command, Reply>()
            .open()
            .unwrap();
        let client = svc.client_builder().create().unwrap();
        let pending = client.send_copy(cmd).unwrap();
        loop {
            self.cycle();
            if let Some(r) = pending.receive().unwrap() {
                return *r.payload();
            }
        }
    }
}

fn cmd(code: CommandCode, arg: u32) -> Command {
    Command {
        code: code.code(),
        arg,
        pid: std::process::id(),
        name: text("bench"),
        ..Command::default()
    }
}

fn percentile(v: &mut [u64], p: f64) -> u64 {
    v.sort_unstable();
    v[((v.len() - 1) as f64 * p).round() as usize]
}

fn row(label: &str, v: &mut [u64]) -> (u64, u64) {
    let (p50, p99) = (percentile(v, 0.5), percentile(v, 0.99));
    println!(
        "{label:<34} {:>9.2} {:>9.2} {:>9.2}",
        p50 as f64 / 1e3,
        p99 as f64 / 1e3,
        *v.last().unwrap() as f64 / 1e3
    );
    (p50, p99)
}

fn main() {
    let mut b = Bench::new(&format!("bench_cycle_{}/", std::process::id()));
    b.command(cmd(CommandCode::Enable, 0));
    let token = b.command(cmd(CommandCode::TakeControl, 0)).token;
    let setpoints = b
        .node
        .service_builder(&b.name(service::SETPOINT))
        .publish_subscribe::<Setpoint>()
        .open()
        .unwrap()
        .publisher_builder()
        .create()
        .unwrap();
    let mut monitors = vec![b.monitor()];
    println!("armd cycle compute time (read → control → write → publish), µs; 5000 cycles each");
    println!("{:<34} {:>9} {:>9} {:>9}", "case", "p50", "p99", "max");
    let q0 = Joints::from(Config::default().plant.initial_q_rad);
    let mut seq = 0u64;
    let mut run = |b: &mut Bench, monitors: &[Sub], n: usize| -> Vec<u64> {
        (0..n)
            .map(|i| {
                seq += 1;
                let a = 0.02 * (i as f64 * 0.003).sin();
                let sp = Setpoint {
                    token,
                    seq,
                    q: (q0 + Joints::repeat(a)).into(),
                    ..Setpoint::default()
                };
                setpoints.send_copy(sp).unwrap();
                let t = b.cycle();
                for m in monitors {
                    while m.receive().unwrap().is_some() {}
                }
                t
            })
            .collect()
    };
    let mut p99_one = 0;
    for kind in ControllerKind::ALL {
        let code = ControllerCode::ALL
            .iter()
            .find(|c| c.text() == kind.name())
            .unwrap()
            .code();
        b.command(cmd(CommandCode::SelectController, code));
        run(&mut b, &monitors, 200);
        let (_, p99) = row(
            &format!("{kind}, 1 monitor"),
            &mut run(&mut b, &monitors, 5000),
        );
        if kind == ControllerKind::PidFf {
            p99_one = p99;
        }
    }
    b.command(cmd(
        CommandCode::SelectController,
        ControllerCode::PidFf.code(),
    ));
    while monitors.len() < 16 {
        monitors.push(b.monitor());
    }
    run(&mut b, &monitors, 200);
    let (_, p99_16) = row("pid-ff, 16 monitors", &mut run(&mut b, &monitors, 5000));
    let idle = b.monitor(); // connected, never reads: it only loses its oldest samples
    run(&mut b, &monitors, 200);
    row(
        "pid-ff, 16 + 1 that never reads",
        &mut run(&mut b, &monitors, 5000),
    );
    drop(idle);
    // Connect / disconnect cost: the first cycle after a subscriber appears or goes.
    let (mut connect, mut disconnect, mut steady) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..50 {
        steady.extend(run(&mut b, &monitors, 20));
        let m = b.monitor();
        connect.push(b.cycle());
        steady.extend(run(&mut b, &monitors, 20));
        drop(m);
        disconnect.push(b.cycle());
    }
    row("cycle with a monitor connecting", &mut connect);
    row("cycle with a monitor disconnecting", &mut disconnect);
    row("steady cycles around them", &mut steady);
    println!(
        "p99 with 16 monitors / with 1: {:.2}",
        p99_16 as f64 / p99_one as f64
    );
}
