//! The loop tells the plant whether the amplifiers are on: from the supervisor's mode,
//! never from the torque's value (docs/serial-protocol.md §5, ENABLE).

use super::*;
use crate::plant::SensorReading;
use armd_config::ControllerKind;

/// A plant that reads a fixed pose and records what it was told to write.
struct Recording {
    q: Joints,
    last: Option<(Joints, bool)>,
}

impl Plant for Recording {
    fn read(&mut self) -> Result<SensorReading, PlantError> {
        Ok(SensorReading {
            q: self.q,
            periods: None,
        })
    }
    fn write(&mut self, tau_nm: &Joints, enable: bool) -> Result<(), PlantError> {
        self.last = Some((*tau_nm, enable));
        Ok(())
    }
}

fn daemon(kind: ControllerKind) -> ControlLoop<Recording> {
    let mut cfg = Config::default();
    cfg.controller.kind = kind;
    let q0 = Joints::from(cfg.plant.initial_q_rad);
    ControlLoop::new(&cfg, Recording { q: q0, last: None }, q0, 1)
}

#[test]
fn hold_with_exactly_zero_torque_still_enables_the_amplifiers() {
    // The `off` controller commands exactly zero: Hold at an equilibrium.
    let mut d = daemon(ControllerKind::Off);
    d.actuate(1);
    assert_eq!(d.plant.last, Some((Joints::zeros(), false)), "disabled");
    let q = d.q;
    d.sup.enable(2, &q).unwrap();
    assert_eq!(d.sup.mode(), Mode::Hold);
    d.actuate(3);
    assert_eq!(d.plant.last, Some((Joints::zeros(), true)), "hold");
    d.sup.estop(4);
    d.actuate(5);
    assert_eq!(d.plant.last, Some((Joints::zeros(), false)), "e-stopped");
}

#[test]
fn a_fault_writes_zero_with_enable_clear() {
    let mut d = daemon(ControllerKind::Pd);
    let q = d.q;
    d.sup.enable(1, &q).unwrap();
    d.actuate(2);
    assert_eq!(d.plant.last.map(|l| l.1), Some(true));
    d.plant_failed(3, PlantError::Timeout);
    d.actuate(4);
    assert_eq!(d.plant.last, Some((Joints::zeros(), false)), "faulted");
}
