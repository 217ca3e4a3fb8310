use super::*;
use crate::plant::SensorReading;
use armd_ipc_types::fault;

/// A plant that reads a fixed pose: enough to drive the daemon's fault handling.
struct Still(Joints);

impl Plant for Still {
    fn read(&mut self) -> Result<SensorReading, PlantError> {
        Ok(SensorReading {
            q: self.0,
            periods: None,
        })
    }
    fn write(&mut self, _: &Joints) -> Result<(), PlantError> {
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
