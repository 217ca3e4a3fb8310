//! The control step shared by the daemon's loop and the offline simulator.

use super::{saturate, AnyController, ControlInput, Controller, VelocityFilter};
use crate::model::ArmModel;
use crate::traj::Setpoint;
use crate::Joints;
use armd_config::{ControllerConfig, ControllerKind};

/// What one control step produced.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlOutput {
    /// Estimated joint speeds, rad/s.
    pub qd_est: Joints,
    /// Commanded torque after saturation, N·m.
    pub tau: Joints,
    /// Per joint: the law asked for more than the saturation allows.
    pub saturated: [bool; 3],
}

/// Measured angles in, saturated torque out: estimate velocity → control law → saturate.
#[derive(Debug, Clone)]
pub struct ControlCore {
    filter: VelocityFilter,
    controller: AnyController,
    tau_max: Joints,
    dt: f64,
}

impl ControlCore {
    /// A core at rest at `q0` running law `kind` at period `dt` seconds.
    pub fn new(
        kind: ControllerKind,
        cfg: &ControllerConfig,
        model: ArmModel,
        dt: f64,
        q0: Joints,
    ) -> Self {
        Self {
            filter: VelocityFilter::new(cfg.velocity_filter, dt, q0),
            controller: AnyController::new(kind, cfg, model),
            tau_max: Joints::from(cfg.tau_max_nm),
            dt,
        }
    }

    /// The active control law.
    pub fn controller(&self) -> &AnyController {
        &self.controller
    }

    /// Real-time: one control step for measured angles `q` and desired state `des`.
    pub fn step(&mut self, q: &Joints, des: &Setpoint) -> ControlOutput {
        let qd_est = self.filter.update(q);
        let input = ControlInput {
            q: *q,
            qd: qd_est,
            des: *des,
            dt: self.dt,
        };
        let raw = self.controller.update(&input);
        let tau = saturate(&raw, &self.tau_max);
        ControlOutput {
            qd_est,
            tau,
            saturated: [0, 1, 2].map(|i| raw[i] != tau[i]),
        }
    }
}
