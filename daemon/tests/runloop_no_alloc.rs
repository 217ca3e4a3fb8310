//! The daemon's real cycle, with its real iceoryx2 services and a client streaming
//! setpoints and a monitor subscribed, allocates nothing in steady state. A counting
//! allocator counts only while a cycle runs on this thread; the client's own work between
//! cycles is not counted.

use armd::rt::SystemHost;
use armd::services::Services;
use armd_config::{Config, ControllerKind};
use armd_core::cycle::ControlLoop;
use armd_core::cycle::Tick;
use armd_core::model::ArmModel;
use armd_core::plant::SimPlant;
use armd_core::Joints;
use armd_ipc_types::{
    point_flag, service, text, Command, CommandCode, ControllerCode, Mode, Reply, ReplyStatus,
    Setpoint, State, TrajectoryPoint,
};
use iceoryx2::prelude::*;

use armd_alloc_count::counted;

fn tick(k: u64) -> Tick {
    Tick {
        deadline_ns: k * 1_000_000,
        woke_ns: k * 1_000_000,
        latency_ns: 0,
        missed: 0,
    }
}

type Client = iceoryx2::port::client::Client<ipc::Service, Command, (), Reply, ()>;

struct Harness {
    daemon: ControlLoop<SimPlant>,
    services: Services,
    k: u64,
}

impl Harness {
    /// A daemon on the simulated plant with its services on a prefix of `name`; returns
    /// the initial pose and the prefix.
    fn start(name: &str) -> (Self, Joints, String) {
        let prefix = format!("{name}_{}/", std::process::id());
        let mut cfg = Config::default();
        // The plant's delay line and torque quantisation run in the measured cycles too.
        cfg.plant.actuation_delay_periods = 3;
        cfg.plant.torque_quantum_nm = cfg.serial.torque_nm_per_count;
        let q0 = Joints::from(cfg.plant.initial_q_rad);
        let plant = SimPlant::new(ArmModel::default(), &cfg.plant, cfg.period_s(), q0);
        let h = Self {
            daemon: ControlLoop::new(&cfg, plant, q0, 1),
            services: Services::create(&prefix).unwrap(),
            k: 0,
        };
        (h, q0, prefix)
    }

    fn cycle(&mut self) -> Joints {
        self.k += 1;
        self.daemon
            .cycle(&mut self.services, &SystemHost, &tick(self.k))
    }

    /// Sends a command and runs (uncounted) cycles until its reply arrives: the command
    /// relay's thread takes it up within its poll interval, so cycles run until then, a
    /// period apart as in the daemon.
    fn command(&mut self, client: &Client, cmd: Command) -> Reply {
        let pending = client.send_copy(cmd).unwrap();
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(5);
        while std::time::Instant::now() < deadline {
            self.cycle();
            if let Some(r) = pending.receive().unwrap() {
                return *r.payload();
            }
            std::thread::sleep(std::time::Duration::from_millis(1));
        }
        panic!("no reply to {:?}", cmd.code);
    }
}

fn command_client(node: &Node<ipc::Service>, name: &ServiceName) -> Client {
    node.service_builder(name)
        .request_response::<Command, Reply>()
        .open()
        .unwrap()
        .client_builder()
        .create()
        .unwrap()
}

fn command(code: CommandCode) -> Command {
    Command {
        code: code.code(),
        pid: std::process::id(),
        name: text("no-alloc-test"),
        ..Command::default()
    }
}

#[test]
fn runloop_allocates_nothing() {
    let (mut h, q0, prefix) = Harness::start("t_noalloc");
    let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
    let open = |s: &str| ServiceName::new(&service::name(&prefix, s)).unwrap();
    let client = command_client(&node, &open(service::COMMAND));
    let monitor = node
        .service_builder(&open(service::STATE))
        .publish_subscribe::<State>()
        .open()
        .unwrap()
        .subscriber_builder()
        .buffer_size(256)
        .create()
        .unwrap();
    let setpoints = node
        .service_builder(&open(service::SETPOINT))
        .publish_subscribe::<Setpoint>()
        .open()
        .unwrap()
        .publisher_builder()
        .create()
        .unwrap();

    assert_eq!(
        h.command(&client, command(CommandCode::Enable)).status,
        ReplyStatus::Ok.code()
    );
    let token = h.command(&client, command(CommandCode::TakeControl)).token;
    assert_ne!(token, 0);
    let mut seq = 0;
    for kind in ControllerKind::ALL {
        // While this client holds control, only commands with its token change the arm.
        let mut select = command(CommandCode::SelectController);
        select.token = token;
        select.arg = ControllerCode::from(kind).code();
        assert_eq!(h.command(&client, select).status, ReplyStatus::Ok.code());
        let mut worst = 0;
        let mut last = Joints::zeros();
        for i in 0..2000 {
            seq += 1;
            let a = 0.02 * (i as f64 * 0.003).sin();
            let sp = Setpoint {
                token,
                seq,
                q: (q0 + Joints::repeat(a)).into(),
                ..Setpoint::default()
            };
            setpoints.send_copy(sp).unwrap();
            // Warm-up cycles connect the new ports inside iceoryx2 (allocating once).
            let (tau, n) = counted(|| h.cycle());
            if i > 10 {
                worst = worst.max(n);
            }
            last = tau;
            while monitor.receive().unwrap().is_some() {}
        }
        assert_eq!(worst, 0, "{kind}: a steady-state cycle allocated");
        assert_eq!(h.daemon.supervisor().mode(), Mode::Tracking, "{kind}");
        if kind != ControllerKind::Off {
            assert!(last.norm() > 0.0, "{kind} commands torque");
        }
    }
    assert_eq!(h.daemon.supervisor().counters.setpoints_rejected_total(), 0);
    // The counter itself works on this thread.
    let (v, n) = counted(|| std::hint::black_box(vec![1u8; 16]));
    assert!(n > 0 && v.len() == 16);
}

/// The trajectory buffer's whole life inside the real cycle: points accepted in bursts,
/// the buffer sampled and its segments rebuilt, a trajectory that runs dry and stops the
/// arm, and one that ends at its last point. None of it allocates.
#[test]
fn a_buffered_trajectory_allocates_nothing() {
    let (mut h, q0, prefix) = Harness::start("t_noalloc_traj");
    let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
    let open = |s: &str| ServiceName::new(&service::name(&prefix, s)).unwrap();
    let client = command_client(&node, &open(service::COMMAND));
    let points = node
        .service_builder(&open(service::TRAJECTORY))
        .publish_subscribe::<TrajectoryPoint>()
        .open()
        .unwrap()
        .publisher_builder()
        .create()
        .unwrap();
    assert_eq!(
        h.command(&client, command(CommandCode::Enable)).status,
        ReplyStatus::Ok.code()
    );
    let token = h.command(&client, command(CommandCode::TakeControl)).token;
    let mut seq = 0;
    let mut worst = 0;
    for last in [false, true] {
        // 1.5 s of joint 1 swinging out by 0.1 rad and back, a point every 10 ms, starting
        // 50 ms ahead; without a last point it runs dry at its end and stops.
        let start_ms = h.k + 50;
        let n = 150;
        let mut sent = 0;
        for cycle in 0..2500 {
            while sent <= n && sent < (cycle + 1) * 20 {
                seq += 1;
                let u = sent as f64 / n as f64;
                let w = std::f64::consts::PI * 2.0;
                let q = q0 + Joints::new(0.1 * (1.0 - (w * u).cos()) / 2.0, 0.0, 0.0);
                let qd = Joints::new(0.1 * w * (w * u).sin() / 2.0 / 1.5, 0.0, 0.0);
                let end = last && sent == n;
                points
                    .send_copy(TrajectoryPoint {
                        token,
                        seq,
                        t_ns: (start_ms + 10 * sent) * 1_000_000,
                        q: q.into(),
                        qd: if end { [0.0; 3] } else { qd.into() },
                        qdd: [0.0; 3],
                        flags: if end { point_flag::LAST } else { 0 },
                        reserved: 0,
                    })
                    .unwrap();
                sent += 1;
            }
            let (_, allocs) = counted(|| h.cycle());
            if cycle > 10 {
                worst = worst.max(allocs);
            }
        }
        assert_eq!(
            h.daemon.supervisor().mode(),
            Mode::Hold,
            "last point: {last}"
        );
    }
    let t = h.daemon.supervisor().traj_counters();
    assert_eq!(
        (t.underruns, t.completed, t.rejected_total()),
        (1, 1, 0),
        "{t:?}"
    );
    assert_eq!(t.accepted, 2 * 151);
    assert_eq!(worst, 0, "a steady-state cycle allocated");
}

/// A cycle that handles a command allocates nothing either: the command relay's thread
/// receives the request (iceoryx2 allocates there) and the cycle takes it from a queue.
#[test]
fn command_cycles_allocate_nothing() {
    let (mut h, _q0, prefix) = Harness::start("t_noalloc_cmd");
    let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
    let name = ServiceName::new(&service::name(&prefix, service::COMMAND)).unwrap();
    let client = command_client(&node, &name);
    // The first command connects everything; the counted ones come after.
    h.command(&client, command(CommandCode::GetStatus));
    for code in [
        CommandCode::Enable,
        CommandCode::GetStatus,
        CommandCode::Hold,
    ] {
        let pending = client.send_copy(command(code)).unwrap();
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(5);
        let mut allocations = 0;
        let reply = loop {
            assert!(std::time::Instant::now() < deadline, "no reply to {code:?}");
            let (_, n) = counted(|| h.cycle());
            allocations += n;
            if let Some(r) = pending.receive().unwrap() {
                break *r.payload();
            }
            std::thread::sleep(std::time::Duration::from_millis(1));
        };
        assert_eq!(reply.status, ReplyStatus::Ok.code(), "{code:?}");
        assert_eq!(
            allocations, 0,
            "{code:?}: the cycles until its reply allocated"
        );
    }
}

/// A jog's whole life inside the real cycle, its commands handled in the counted cycles:
/// the start and its ramp, keep-alives re-planning it, the keep-alive lapsing into a
/// jerk-limited stop, and a jog at full speed toward joint 1's soft limit that the
/// daemon's look-ahead stops on the limit (the keep-alives after it refused). None of it
/// allocates.
#[test]
fn jogging_allocates_nothing() {
    let (mut h, _q0, prefix) = Harness::start("t_noalloc_jog");
    let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
    let name = ServiceName::new(&service::name(&prefix, service::COMMAND)).unwrap();
    let client = command_client(&node, &name);
    assert_eq!(
        h.command(&client, command(CommandCode::Enable)).status,
        ReplyStatus::Ok.code()
    );
    let token = h.command(&client, command(CommandCode::TakeControl)).token;
    let limits = *h.daemon.supervisor().limits();
    let jog = |v: f64| {
        let mut c = command(CommandCode::Jog);
        c.token = token;
        c.values[0] = v;
        c
    };
    let mut statuses = Vec::with_capacity(1000);
    let mut worst = 0;
    // (joint 1's speed, cycles, a keep-alive every so many cycles; 0: none).
    let phases = [
        (1.0, 500, 50),
        (0.0, 400, 0),
        (limits.motion.qd[0], 2500, 20),
    ];
    let mut modes = Vec::new();
    for (v, cycles, every) in phases {
        let mut pending = None;
        for c in 0..cycles {
            if every > 0 && c % every == 0 && pending.is_none() {
                pending = Some(client.send_copy(jog(v)).unwrap());
            }
            let (_, n) = counted(|| h.cycle());
            worst = worst.max(n);
            if let Some(r) = pending.as_ref().and_then(|p| p.receive().unwrap()) {
                statuses.push(r.payload().status);
                pending = None;
            }
            std::thread::sleep(std::time::Duration::from_millis(1));
        }
        modes.push(h.daemon.supervisor().mode());
    }
    assert_eq!(modes, [Mode::Moving, Mode::Hold, Mode::Hold]);
    let q1 = h.daemon.desired().q[0];
    assert!((q1 - limits.q_max[0]).abs() < 1e-9, "stopped at {q1}");
    let ok = statuses
        .iter()
        .filter(|s| **s == ReplyStatus::Ok.code())
        .count();
    let at_limit = statuses.len() - ok;
    assert!(ok >= 10 && at_limit >= 1, "{statuses:?}");
    assert!(statuses
        .iter()
        .all(|s| [ReplyStatus::Ok.code(), ReplyStatus::OutsideLimits.code()].contains(s)));
    assert_eq!(worst, 0, "a jogging cycle allocated");
}

/// Sends `cmd` and counts the allocations of every cycle until its reply.
fn counted_command(h: &mut Harness, client: &Client, cmd: Command) -> (Reply, u64) {
    let pending = client.send_copy(cmd).unwrap();
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(5);
    let mut allocations = 0;
    loop {
        assert!(std::time::Instant::now() < deadline, "no reply");
        let (_, n) = counted(|| h.cycle());
        allocations += n;
        if let Some(r) = pending.receive().unwrap() {
            return (*r.payload(), allocations);
        }
        std::thread::sleep(std::time::Duration::from_millis(1));
    }
}

/// The generator in the real cycle: planning a time-optimal move (and refusing one shorter
/// than the optimum), following it, a `hold` mid-move that plans the jerk-limited stop,
/// following the stop into Hold. None of it allocates.
#[test]
fn moves_and_their_stops_allocate_nothing() {
    let (mut h, q0, prefix) = Harness::start("t_noalloc_move");
    let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
    let name = ServiceName::new(&service::name(&prefix, service::COMMAND)).unwrap();
    let client = command_client(&node, &name);
    assert_eq!(
        h.command(&client, command(CommandCode::Enable)).status,
        ReplyStatus::Ok.code()
    );
    let token = h.command(&client, command(CommandCode::TakeControl)).token;
    let with = |code: CommandCode, values: &[f64]| {
        let mut c = command(code);
        c.token = token;
        c.values[..values.len()].copy_from_slice(values);
        c
    };
    let target = q0 + Joints::new(1.0, -0.8, 0.6);
    let move_to = |d: f64| {
        with(
            CommandCode::MoveJoint,
            &[target[0], target[1], target[2], d],
        )
    };
    let mut worst = 0;
    for round in 0..2 {
        // A duration far below the optimum: refused, naming it, without allocating.
        let (r, n) = counted_command(&mut h, &client, move_to(1e-3));
        assert_eq!(r.status, ReplyStatus::OutsideLimits.code(), "{r:?}");
        assert!(
            r.token > 1_000_000,
            "the optimum in the reply: {} ns",
            r.token
        );
        worst = worst.max(n);
        let (r, n) = counted_command(&mut h, &client, move_to(0.0));
        assert_eq!(r.status, ReplyStatus::Ok.code(), "{r:?}");
        worst = worst.max(n);
        // A tenth of the way, then hold: the stop is planned in the cycle.
        for _ in 0..r.token / 10_000_000 {
            let (_, n) = counted(|| h.cycle());
            worst = worst.max(n);
        }
        assert_eq!(h.daemon.supervisor().mode(), Mode::Moving);
        let (r, n) = counted_command(&mut h, &client, with(CommandCode::Hold, &[]));
        assert_eq!(r.status, ReplyStatus::Ok.code(), "{r:?}");
        worst = worst.max(n);
        let mut cycles = 0;
        while h.daemon.supervisor().mode() == Mode::Moving {
            let (_, n) = counted(|| h.cycle());
            worst = worst.max(n);
            cycles += 1;
            assert!(cycles < 5000, "round {round}: never stopped");
        }
        assert_eq!(h.daemon.supervisor().mode(), Mode::Hold, "round {round}");
        assert!(cycles > 1, "round {round}: the stop took {cycles} cycles");
        // Back to the start for the next round (uncounted: the rounds are alike).
        let back = with(CommandCode::MoveJoint, &[q0[0], q0[1], q0[2], 0.0]);
        assert_eq!(h.command(&client, back).status, ReplyStatus::Ok.code());
        while h.daemon.supervisor().mode() == Mode::Moving {
            h.cycle();
        }
    }
    assert_eq!(worst, 0, "a cycle of a move or its stop allocated");
}
