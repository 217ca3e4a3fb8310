//! One cycle: the live daemon runs `armd_core::cycle::ControlLoop::cycle` over iceoryx2,
//! and the same cycle over the core's in-memory bus, given the same commands at the same
//! cycles and the same skipped deadlines, gives the same states. Only the timing is taken
//! from the live run (which cycle handled each command, the deadlines each cycle skipped);
//! everything else the in-memory loop computes itself.

use armd_client::{Connection, StateSubscriber};
use armd_core::cycle::{ControlLoop, FixedHost, MemoryBus, Tick};
use armd_core::model::ArmModel;
use armd_core::plant::SimPlant;
use armd_core::Joints;
use armd_ipc_types::{Command, CommandCode, ControllerCode, Mode, State, PROTOCOL_VERSION};
use armd_tests::daemon::Armd;
use armd_tests::{bin, scratch_dir};
use std::process::Command as Process;
use std::time::{Duration, Instant};

/// The move the live daemon is told to make (armctl) and the in-memory loop too.
const TARGET: [f64; 3] = [0.3, 2.6, 1.2];
const DURATION_S: f64 = 1.0;

fn command(code: CommandCode) -> Command {
    Command {
        protocol_version: PROTOCOL_VERSION,
        code: code.code(),
        ..Command::default()
    }
}

/// Every state of the live daemon from the subscription on, until `client` has exited
/// and `settle` more cycles have passed.
fn record(sub: &StateSubscriber, mut client: std::process::Child, settle: u64) -> Vec<State> {
    let mut states: Vec<State> = Vec::new();
    let deadline = Instant::now() + Duration::from_secs(60);
    let mut ended_at = None;
    loop {
        assert!(Instant::now() < deadline, "the session did not end");
        sub.drain(|s| states.push(*s));
        if ended_at.is_none() {
            if let Some(status) = client.try_wait().unwrap() {
                assert!(status.success(), "armctl: {status}");
                ended_at = states.last().map(|s| s.seq);
            }
        }
        if let (Some(end), Some(last)) = (ended_at, states.last()) {
            if last.seq >= end + settle {
                return states;
            }
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// The first state from which `cond` holds: the cycle that handled the command causing it.
fn first(states: &[State], what: &str, cond: impl Fn(&State) -> bool) -> u64 {
    states
        .iter()
        .find(|s| cond(s))
        .unwrap_or_else(|| panic!("no state with {what}"))
        .seq
}

#[test]
fn the_live_daemon_and_the_in_memory_cycle_give_the_same_states() {
    let config = scratch_dir("one_cycle").join("armd.toml");
    std::fs::write(&config, "# the defaults\n").unwrap();
    let armd = Armd::start("one_cycle", &["--config", config.to_str().unwrap()]);
    let conn = Connection::connect(&armd.prefix, "one-cycle-test").unwrap();
    // Subscribed before anything is commanded, so every commanded cycle is recorded.
    let sub = conn.state_subscriber_with_buffer(256).unwrap();
    let script = format!(
        "armctl enable --prefix {p} && armctl controller pid --prefix {p} && \
         armctl move --prefix {p} --joint {},{},{} --duration {DURATION_S} --wait",
        TARGET[0],
        TARGET[1],
        TARGET[2],
        p = armd.prefix
    );
    let path = bin("armctl").parent().unwrap().display().to_string();
    let client = Process::new("sh")
        .args(["-c", &script])
        .env("PATH", format!("{path}:{}", std::env::var("PATH").unwrap()))
        .spawn()
        .unwrap();
    let live = record(&sub, client, 300);
    assert!(
        live.windows(2).all(|w| w[1].seq == w[0].seq + 1),
        "states lost: the comparison needs every cycle"
    );
    let enabled = first(&live, "hold", |s| s.mode == Mode::Hold.code());
    let selected = first(&live, "pid", |s| s.controller == ControllerCode::Pid.code());
    let moved = first(&live, "moving", |s| s.mode == Mode::Moving.code());
    let last = live.last().unwrap();
    assert_eq!(last.mode, Mode::Hold.code(), "{last:?}");

    // The in-memory run: the same configuration, the same commands at the same cycles,
    // the live deadlines (the move is timed on them) and skipped deadlines.
    let cfg = armd_config::Config::from_file(&config).unwrap();
    let q0 = Joints::from(cfg.plant.initial_q_rad);
    let model = ArmModel::from_config(&cfg.model);
    let plant = SimPlant::new(model, &cfg.plant, cfg.period_s(), q0);
    let mut d = ControlLoop::new(&cfg, plant, q0, 1);
    let mut bus = MemoryBus::new();
    let period = cfg.period_ns();
    let start = live[0];
    for seq in 0..=last.seq {
        let tick = if seq < start.seq {
            Tick::on_time(seq + 1, period)
        } else {
            let s = live[(seq - start.seq) as usize];
            // Deadlines skipped before the first recorded cycle are skipped there too: the
            // arm hangs at rest until enabled, so where they fell changes nothing visible.
            let before = if seq == start.seq {
                0
            } else {
                live[(seq - start.seq - 1) as usize].overruns
            };
            Tick {
                deadline_ns: s.t_ns,
                woke_ns: s.t_ns,
                latency_ns: 0,
                missed: s.overruns - before,
            }
        };
        if seq == enabled {
            bus.send_command(command(CommandCode::Enable));
        }
        if seq == selected {
            let mut c = command(CommandCode::SelectController);
            c.arg = ControllerCode::Pid.code();
            bus.send_command(c);
        }
        if seq == moved {
            let mut c = command(CommandCode::MoveJoint);
            c.values[..3].copy_from_slice(&TARGET);
            c.values[3] = DURATION_S;
            bus.send_command(c);
        }
        d.cycle(&mut bus, &FixedHost::default(), &tick);
    }
    let offline = &bus.states[start.seq as usize..];
    assert_eq!(offline.len(), live.len());
    let mut worst: f64 = 0.0;
    for (a, b) in live.iter().zip(offline) {
        assert_eq!((a.seq, a.mode, a.controller), (b.seq, b.mode, b.controller));
        for (x, y) in [(a.q, b.q), (a.qd, b.qd), (a.q_des, b.q_des), (a.tau, b.tau)] {
            for j in 0..3 {
                worst = worst.max((x[j] - y[j]).abs());
            }
        }
    }
    eprintln!(
        "{} cycles compared (move from cycle {moved}); largest difference {worst:e}",
        live.len()
    );
    // The whole move and the hold after it, to rounding: the same cycle computed them.
    assert!(worst < 1e-9, "largest difference {worst:e}");
    assert!(
        live.len() as f64 > DURATION_S * 1000.0,
        "{} states",
        live.len()
    );
}
