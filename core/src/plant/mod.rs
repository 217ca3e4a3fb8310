//! What the control loop drives: one trait, and the simulated plant. The serial link's
//! plant is the daemon's (`armd::plant::SerialPlant`): it does I/O.
//!
//! Both methods run in the real-time cycle: implementations must not allocate, and block only
//! on their own device I/O.

mod sim;

pub use sim::SimPlant;

use crate::Joints;

/// One reading of the arm's sensors.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorReading {
    /// Measured joint angles, rad.
    pub q: Joints,
    /// The time from the previous measurement to this one, in control periods (fractional),
    /// when the plant has its own clock: the serial device stamps each sample with its
    /// microsecond counter, so this is device time, whenever the frame arrived. 0 when
    /// nothing new was measured (a late serial frame: `q` is the previous reading again).
    /// `None`: one per period the loop ran or skipped (the simulated plant measures on the
    /// loop's own grid).
    ///
    /// In periods rather than seconds so that a plant on the loop's grid and one with its
    /// own clock share one field and one estimator path (`ControlCore::estimate_over`).
    pub periods: Option<f64>,
}

/// Why a plant could not be read or written.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum PlantError {
    /// The link to the device is closed or lost (or being re-established after a timeout).
    #[error("the plant link is down")]
    LinkDown,
    /// No new sensor reading arrived within the link timeout.
    #[error("no sensor reading within the link timeout")]
    Timeout,
    /// The device reports a fault (its status bits).
    #[error("the device reports a fault (status {0:#04x})")]
    Device(u8),
    /// The device's amplifiers do not follow ENABLE (its status bits, `ENABLED` clear).
    #[error("the device's amplifiers do not follow ENABLE (status {0:#04x})")]
    NotEnabled(u8),
    /// The device's hardware e-stop input is active.
    #[error("the hardware e-stop is pressed")]
    HardwareEStop,
}

impl PlantError {
    /// The daemon's fault bits for this error (`armd_ipc_types::fault`).
    pub fn fault_bits(&self) -> u32 {
        use armd_ipc_types::fault;
        match self {
            PlantError::LinkDown | PlantError::Timeout => fault::LINK,
            PlantError::Device(_) | PlantError::NotEnabled(_) => fault::DEVICE,
            PlantError::HardwareEStop => fault::ESTOP,
        }
    }
}

/// A plant in the loop's read → update → write cycle.
pub trait Plant {
    /// Real-time: the newest sensor reading.
    fn read(&mut self) -> Result<SensorReading, PlantError>;
    /// Real-time: apply `tau_nm` for the coming period. `enable`: the amplifiers are on and
    /// apply it (the loop controls the arm: the supervisor's mode commands torque, even when
    /// that torque is exactly zero, as in Hold at an equilibrium); `false`: zero torque,
    /// amplifiers off (disabled, faulted, e-stopped), whatever `tau_nm` says.
    fn write(&mut self, tau_nm: &Joints, enable: bool) -> Result<(), PlantError>;
    /// Real-time: `periods` control periods passed without a cycle (missed deadlines) with
    /// the last torque held. Real hardware moves on by itself; a simulation must catch up
    /// so that it keeps real time.
    fn elapse(&mut self, periods: u64) {
        let _ = periods;
    }
    /// Real-time: whether the link to the arm works (`flag::LINK_DOWN` when not); an
    /// in-process plant has no link to lose.
    fn link_up(&self) -> bool {
        true
    }
    /// Real-time: the link's counters for diagnostics (none for an in-process plant).
    fn link_counters(&self) -> armd_ipc_types::LinkCounters {
        armd_ipc_types::LinkCounters::default()
    }
    /// Real-time: the link's other counters for diagnostics (none for an in-process plant).
    fn link_detail(&self) -> armd_ipc_types::LinkDetail {
        armd_ipc_types::LinkDetail::default()
    }
}

#[cfg(test)]
mod tests {
    use super::PlantError;
    use armd_ipc_types::fault;

    #[test]
    fn each_plant_error_has_its_fault_bit() {
        assert_eq!(PlantError::LinkDown.fault_bits(), fault::LINK);
        assert_eq!(PlantError::Timeout.fault_bits(), fault::LINK);
        assert_eq!(PlantError::Device(0x01).fault_bits(), fault::DEVICE);
        assert_eq!(PlantError::HardwareEStop.fault_bits(), fault::ESTOP);
    }
}
