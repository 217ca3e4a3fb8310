use super::commands::changes_the_arm;
use super::*;
use crate::plant::SensorReading;
use armd_ipc_types::{fault, Command, CommandCode, ControllerCode, ReplyStatus, State};

/// A plant that reads a fixed pose: enough to drive the daemon's fault handling.
struct Still(Joints);

impl Plant for Still {
    fn read(&mut self) -> Result<SensorReading, PlantError> {
        Ok(SensorReading {
            q: self.0,
            periods: None,
        })
    }
    fn write(&mut self, _: &Joints, _: bool) -> Result<(), PlantError> {
        Ok(())
    }
}

fn daemon() -> ControlLoop<Still> {
    let cfg = Config::default();
    let q0 = Joints::from(cfg.plant.initial_q_rad);
    ControlLoop::new(&cfg, Still(q0), q0, 1)
}

#[test]
fn a_device_fault_faults_with_its_own_bit() {
    let mut d = daemon();
    d.plant_failed(0, PlantError::Device(0x01));
    assert_eq!(d.supervisor().mode(), Mode::Faulted);
    assert_eq!(d.supervisor().faults(), fault::DEVICE);
}

#[test]
fn a_hardware_estop_latches_the_estop() {
    let mut d = daemon();
    d.plant_failed(0, PlantError::HardwareEStop);
    assert_eq!(d.supervisor().mode(), Mode::EStopped);
    assert_eq!(d.supervisor().faults() & fault::ESTOP, fault::ESTOP);
    // Repeated frames with the input still pressed do not pile up events.
    let before = d.sup.events.dropped;
    for t in 1..100 {
        d.plant_failed(t, PlantError::HardwareEStop);
    }
    assert_eq!(d.sup.events.dropped, before);
}

#[test]
fn a_link_timeout_faults_the_link() {
    let mut d = daemon();
    d.plant_failed(0, PlantError::Timeout);
    assert_eq!(d.supervisor().faults(), fault::LINK);
}

fn command(code: CommandCode, token: u64) -> Command {
    let mut cmd = Command {
        code: code.code(),
        token,
        pid: std::process::id(),
        ..Command::default()
    };
    if code == CommandCode::SelectController {
        cmd.arg = ControllerCode::Pd.code();
    }
    cmd
}

#[test]
fn while_a_client_holds_control_only_its_token_changes_the_arm_and_e_stop_is_anyones() {
    let mut d = daemon();
    d.dispatch(&command(CommandCode::Enable, 0), 1, &FixedHost::default());
    let take = d.dispatch(
        &command(CommandCode::TakeControl, 0),
        2,
        &FixedHost::default(),
    );
    assert_eq!(take.status, ReplyStatus::Ok.code());
    let mut token = take.token;
    let held = ReplyStatus::ControlHeld.code();
    for &code in CommandCode::ALL {
        let before = (d.supervisor().mode(), d.core.kind(), d.core.gains());
        // Another process (pid 1 is always alive) without the token.
        let stranger = Command {
            pid: 1,
            ..command(code, token ^ 2)
        };
        let reply = d.dispatch(&stranger, 3, &FixedHost::default());
        let refused = reply.status == held;
        // take-control is refused for its own reason: a live client holds it.
        let expected = changes_the_arm(code) || code == CommandCode::TakeControl;
        assert_eq!(refused, expected, "{code:?} without the token");
        if refused {
            assert_eq!(
                reply.holder_pid,
                std::process::id(),
                "the refusal names the holder"
            );
            assert_eq!(
                before,
                (d.supervisor().mode(), d.core.kind(), d.core.gains())
            );
        }
        if code == CommandCode::EStop {
            assert_eq!(reply.status, ReplyStatus::Ok.code());
            assert_eq!(d.supervisor().mode(), Mode::EStopped);
            let reset = d.dispatch(
                &command(CommandCode::Reset, token),
                4,
                &FixedHost::default(),
            );
            assert_eq!(reset.status, ReplyStatus::Ok.code());
            d.dispatch(
                &command(CommandCode::Enable, token),
                5,
                &FixedHost::default(),
            );
        }
    }
    for &code in CommandCode::ALL
        .iter()
        .filter(|&&c| c != CommandCode::ReleaseControl)
    {
        let reply = d.dispatch(&command(code, token), 6, &FixedHost::default());
        assert_ne!(reply.status, held, "{code:?} with the holder's token");
        if code == CommandCode::TakeControl {
            // The holder taking control again gets a new token; the old one is void.
            token = reply.token;
        }
    }
}

/// A plant with its own clock that reports a scripted interval per read.
struct Clocked<I>(Joints, I);

impl<I: Iterator<Item = Option<f64>>> Plant for Clocked<I> {
    fn read(&mut self) -> Result<SensorReading, PlantError> {
        Ok(SensorReading {
            q: self.0,
            periods: self.1.next().flatten(),
        })
    }
    fn write(&mut self, _: &Joints, _: bool) -> Result<(), PlantError> {
        Ok(())
    }
}

#[test]
fn a_measurement_off_the_period_grid_is_flagged_in_the_state() {
    use armd_ipc_types::flag::SAMPLE_OFF_GRID;
    let cfg = Config::default();
    let q0 = Joints::from(cfg.plant.initial_q_rad);
    // On the grid: the loop's own (None), one device period, its µs jitter. Off: a late
    // frame (nothing new), the one after it (three periods of motion), 20 % off.
    let script = [None, Some(1.0), Some(1.05), Some(0.0), Some(3.0), Some(0.8)];
    let want = [false, false, false, true, true, true];
    let mut d = ControlLoop::new(&cfg, Clocked(q0, script.into_iter()), q0, 1);
    for (k, off) in want.into_iter().enumerate() {
        let tick = Tick {
            deadline_ns: (k as u64 + 1) * 1_000_000,
            woke_ns: (k as u64 + 1) * 1_000_000,
            latency_ns: 0,
            missed: 0,
        };
        d.sense(&tick);
        let flags = d.state(&tick).flags;
        assert_eq!(
            flags & SAMPLE_OFF_GRID != 0,
            off,
            "read {k}: {:?}",
            script[k]
        );
    }
    // A skipped deadline on the loop's own grid: the row is two periods after the last.
    let late = Tick {
        deadline_ns: 9_000_000,
        woke_ns: 9_000_000,
        latency_ns: 0,
        missed: 1,
    };
    d.sense(&late);
    assert_ne!(d.state(&late).flags & SAMPLE_OFF_GRID, 0);
}

/// A client session through the in-memory bus: enable, take control, select ctc, a joint
/// move, then a streamed 1 − cos wave from the held pose; every state the cycles publish.
fn scripted_session(cfg: &Config) -> (Vec<State>, Vec<armd_ipc_types::Reply>) {
    use crate::plant::SimPlant;
    let q0 = Joints::from(cfg.plant.initial_q_rad);
    let model = crate::model::ArmModel::from_config(&cfg.model);
    let plant = SimPlant::new(model, &cfg.plant, cfg.period_s(), q0);
    let mut d = ControlLoop::new(cfg, plant, q0, 1);
    let mut bus = MemoryBus::new();
    let host = FixedHost::default();
    let period = cfg.period_ns();
    let (a, w) = (0.05, std::f64::consts::PI);
    let mut token = 0;
    let mut hold = [0.0; 3];
    for k in 1..=3000u64 {
        match k {
            10 => bus.send_command(command(CommandCode::Enable, 0)),
            20 => bus.send_command(command(CommandCode::TakeControl, 0)),
            30 => {
                token = bus.replies.last().map_or(0, |r| r.token);
                let mut c = command(CommandCode::SelectController, token);
                c.arg = ControllerCode::Ctc.code();
                bus.send_command(c);
            }
            40 => {
                let mut c = command(CommandCode::MoveJoint, token);
                c.values[..4].copy_from_slice(&[0.3, 2.6, 1.2, 1.0]);
                bus.send_command(c);
            }
            1400 => hold = bus.states.last().unwrap().q_des,
            1500..=2999 => {
                let t = (k - 1500) as f64 * cfg.period_s();
                let mut sp = armd_ipc_types::Setpoint {
                    token,
                    seq: k,
                    ..Default::default()
                };
                sp.q = hold.map(|h| h + a * (1.0 - (w * t).cos()));
                sp.qd = [a * w * (w * t).sin(); 3];
                sp.qdd = [a * w * w * (w * t).cos(); 3];
                bus.send_setpoint(sp);
            }
            _ => {}
        }
        d.cycle(&mut bus, &host, &Tick::on_time(k, period));
    }
    (bus.states, bus.replies)
}

#[test]
fn the_same_script_through_the_memory_bus_gives_bit_identical_states_twice() {
    let mut cfg = Config::default();
    // Seeded sensor noise and encoder counts: reproducible too.
    cfg.plant.sensor_noise_rad = 1e-5;
    cfg.plant.encoder_counts_per_rev = 1 << 20;
    let (first, replies) = scripted_session(&cfg);
    let (second, _) = scripted_session(&cfg);
    assert_eq!(first.len(), 3000);
    // Every command was accepted, and the session did what it says: moved, then tracked.
    assert!(
        replies.iter().all(|r| r.status == ReplyStatus::Ok.code()),
        "{replies:?}"
    );
    let modes: Vec<u32> = first.iter().map(|s| s.mode).collect();
    assert!(modes.contains(&Mode::Moving.code()));
    assert_eq!(first[2990].mode, Mode::Tracking.code());
    assert_eq!(first[2990].controller, ControllerCode::Ctc.code());
    assert!((first[1400].q[1] - 2.6).abs() < 0.01, "{:?}", first[1400].q);
    // Bit for bit: Debug prints each f64 so that it reads back to the same bits.
    for (a, b) in first.iter().zip(&second) {
        assert_eq!(format!("{a:?}"), format!("{b:?}"));
    }
}

#[test]
fn take_control_under_pid_0_or_a_dead_pid_is_refused_and_leaves_control_free() {
    // The README's raw-client example without `pid` used to lock everyone out while every
    // reply said `holder_pid = 0`.
    let mut d = daemon();
    let host = FixedHost { dead: vec![4242] };
    for pid in [0, 4242] {
        let take = Command {
            pid,
            ..command(CommandCode::TakeControl, 0)
        };
        let reply = d.dispatch(&take, 1, &host);
        assert_eq!(reply.status, ReplyStatus::BadValue.code(), "pid {pid}");
        let why = armd_ipc_types::text_str(&reply.message);
        assert!(why.contains("pid"), "pid {pid}: {why}");
        assert!(d.supervisor().holder().is_none(), "pid {pid}");
    }
    // Anyone may still take control.
    let reply = d.dispatch(&command(CommandCode::TakeControl, 0), 2, &host);
    assert_eq!(reply.status, ReplyStatus::Ok.code());
    // The holder's own command without its token is told that the token is missing.
    let reply = d.dispatch(&command(CommandCode::Enable, 0), 3, &host);
    assert_eq!(reply.status, ReplyStatus::NotInControl.code());
    let why = armd_ipc_types::text_str(&reply.message);
    assert!(why.contains("no token"), "{why}");
}
