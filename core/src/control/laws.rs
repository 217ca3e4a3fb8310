//! The control laws beyond plain PID, and [`AnyController`], which selects one by name
//! without a heap allocation or a virtual call in the cycle.

use super::{ControlInput, Controller, GainLayout, Pid};
use crate::model::ArmModel;
use crate::Joints;
use armd_config::{ControllerConfig, ControllerKind};

/// Zero torque: the arm's natural response.
#[derive(Debug, Clone, Copy, Default)]
pub struct ZeroTorque;

impl Controller for ZeroTorque {
    fn name(&self) -> &'static str {
        "off"
    }
    fn reset(&mut self) {}
    fn update(&mut self, _: &ControlInput) -> Joints {
        Joints::zeros()
    }
}

/// PID plus J·θ̈d (report §3).
#[derive(Debug, Clone, Copy)]
pub struct PidFeedforward {
    /// The feedback law.
    pub pid: Pid,
    /// Feed-forward inertia per joint, kg·m².
    pub inertia: Joints,
}

impl Controller for PidFeedforward {
    fn name(&self) -> &'static str {
        "pid-ff"
    }
    fn reset(&mut self) {
        self.pid.reset();
    }
    fn update(&mut self, s: &ControlInput) -> Joints {
        self.pid.update(s) + self.inertia.component_mul(&s.des.qdd)
    }
}

/// PID plus the full model evaluated at the desired state: D θ̈d + C θ̇d + G + friction.
#[derive(Debug, Clone, Copy)]
pub struct ModelFeedforward {
    /// The feedback law.
    pub pid: Pid,
    /// The model whose inverse dynamics at the desired state is the feed-forward.
    pub model: ArmModel,
}

impl Controller for ModelFeedforward {
    fn name(&self) -> &'static str {
        "model-ff"
    }
    fn reset(&mut self) {
        self.pid.reset();
    }
    fn update(&mut self, s: &ControlInput) -> Joints {
        self.pid.update(s) + self.model.inverse(&s.des.q, &s.des.qd, &s.des.qdd)
    }
}

/// Computed torque: τ = D(θ)(θ̈d + Kp e + Kd ė) + C(θ, θ̇)θ̇ + G(θ) + friction(θ̇).
/// The gains are the outer loop's, in 1/s² and 1/s: each joint's error obeys
/// ë + Kd ė + Kp e = 0 when the model is exact.
#[derive(Debug, Clone, Copy)]
pub struct ComputedTorque {
    /// The model whose inverse dynamics at the measured state maps the demand to torque.
    pub model: ArmModel,
    /// Outer-loop stiffness per joint, 1/s².
    pub kp: Joints,
    /// Outer-loop damping per joint, 1/s.
    pub kd: Joints,
}

impl Controller for ComputedTorque {
    fn name(&self) -> &'static str {
        "ctc"
    }
    fn reset(&mut self) {}
    fn update(&mut self, s: &ControlInput) -> Joints {
        let e = s.des.q - s.q;
        let ed = s.des.qd - s.qd;
        let a = s.des.qdd + self.kp.component_mul(&e) + self.kd.component_mul(&ed);
        self.model.inverse(&s.q, &s.qd, &a)
    }
}

/// Any of the laws, chosen by [`ControllerKind`].
#[derive(Debug, Clone, Copy)]
pub enum AnyController {
    /// `off`: zero torque.
    Off(ZeroTorque),
    /// PD and PID share the implementation; PD has Ki = 0.
    Pid(Pid, ControllerKind),
    /// `pid-ff`: PID plus J θ̈d.
    PidFf(PidFeedforward),
    /// `model-ff`: PID plus the model at the desired state.
    ModelFf(ModelFeedforward),
    /// `ctc`: computed torque.
    Ctc(ComputedTorque),
}

impl AnyController {
    /// Builds the law `kind` with the gains of `cfg` and the model `model`.
    pub fn new(kind: ControllerKind, cfg: &ControllerConfig, model: ArmModel) -> Self {
        let mut gains = GainLayout::of(kind).read(cfg);
        // PD is the PID without its integral, from the same configured gains.
        if kind == ControllerKind::Pd {
            gains.ki = Joints::zeros();
        }
        let pid = Pid::new(gains, cfg.integral_threshold_rad);
        match kind {
            ControllerKind::Off => AnyController::Off(ZeroTorque),
            ControllerKind::Pd | ControllerKind::Pid => AnyController::Pid(pid, kind),
            ControllerKind::PidFf => AnyController::PidFf(PidFeedforward {
                pid,
                inertia: Joints::from(cfg.ff_inertia),
            }),
            ControllerKind::ModelFf => AnyController::ModelFf(ModelFeedforward { pid, model }),
            ControllerKind::Ctc => AnyController::Ctc(ComputedTorque {
                model,
                kp: gains.kp,
                kd: gains.kd,
            }),
        }
    }
}

impl Controller for AnyController {
    fn name(&self) -> &'static str {
        match self {
            AnyController::Pid(_, kind) => kind.name(),
            AnyController::Off(c) => c.name(),
            AnyController::PidFf(c) => c.name(),
            AnyController::ModelFf(c) => c.name(),
            AnyController::Ctc(c) => c.name(),
        }
    }
    // A match per call, not a `&mut dyn Controller`: the cycle's law is chosen by an
    // enum tag, each arm a static call the compiler can inline.
    fn reset(&mut self) {
        match self {
            AnyController::Off(c) => c.reset(),
            AnyController::Pid(c, _) => c.reset(),
            AnyController::PidFf(c) => c.reset(),
            AnyController::ModelFf(c) => c.reset(),
            AnyController::Ctc(c) => c.reset(),
        }
    }
    fn update(&mut self, s: &ControlInput) -> Joints {
        match self {
            AnyController::Off(c) => c.update(s),
            AnyController::Pid(c, _) => c.update(s),
            AnyController::PidFf(c) => c.update(s),
            AnyController::ModelFf(c) => c.update(s),
            AnyController::Ctc(c) => c.update(s),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::traj::Setpoint;

    #[test]
    fn every_kind_builds_and_reports_its_name() {
        for kind in ControllerKind::ALL {
            let c = AnyController::new(kind, &ControllerConfig::default(), ArmModel::default());
            assert_eq!(c.name(), kind.name());
        }
    }

    #[test]
    fn ctc_cancels_the_dynamics() {
        // With an exact state the commanded torque makes the model accelerate at the
        // outer-loop demand a = θ̈d + Kp e + Kd ė.
        let model = ArmModel::default();
        let mut ctc = AnyController::new(ControllerKind::Ctc, &ControllerConfig::default(), model);
        let s = ControlInput {
            q: Joints::new(0.1, 1.2, 0.3),
            qd: Joints::new(0.2, -0.4, 0.6),
            des: Setpoint {
                q: Joints::new(0.11, 1.19, 0.31),
                qd: Joints::new(0.25, -0.4, 0.5),
                qdd: Joints::new(1.0, -2.0, 0.5),
            },
            dt: 0.001,
        };
        let tau = ctc.update(&s);
        let acc = model.forward(&s.q, &s.qd, &tau);
        let e = s.des.q - s.q;
        let ed = s.des.qd - s.qd;
        let want = s.des.qdd + e * 1600.0 + ed * 80.0;
        assert!((acc - want).norm() < 1e-9, "{acc:?} vs {want:?}");
    }
}
