use super::commands::changes_the_arm;
use super::*;
use crate::plant::SensorReading;
use armd_ipc_types::{fault, Command, CommandCode, ControllerCode, ReplyStatus};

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

fn daemon() -> Daemon<Still> {
    let cfg = Config::default();
    let q0 = Joints::from(cfg.plant.initial_q_rad);
    Daemon::new(&cfg, Still(q0), q0, 1)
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
    d.dispatch(&command(CommandCode::Enable, 0), 1);
    let take = d.dispatch(&command(CommandCode::TakeControl, 0), 2);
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
        let reply = d.dispatch(&stranger, 3);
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
            let reset = d.dispatch(&command(CommandCode::Reset, token), 4);
            assert_eq!(reset.status, ReplyStatus::Ok.code());
            d.dispatch(&command(CommandCode::Enable, token), 5);
        }
    }
    for &code in CommandCode::ALL
        .iter()
        .filter(|&&c| c != CommandCode::ReleaseControl)
    {
        let reply = d.dispatch(&command(code, token), 6);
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
    let mut d = Daemon::new(&cfg, Clocked(q0, script.into_iter()), q0, 1);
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
