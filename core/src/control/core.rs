//! The control step shared by the daemon's loop and the offline simulator, with bumpless
//! transfer when the law or its gains change.

use super::{
    saturate, AnyController, ControlInput, Controller, GainLayout, PidGains, VelocityFilter,
};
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
///
/// A new law or new gains take effect at the next control step. The step evaluates old and
/// new law on the same input and carries their difference as an offset that decays with
/// time constant `bumpless_s`, so the torque does not jump.
#[derive(Debug, Clone)]
pub struct ControlCore {
    filter: VelocityFilter,
    controller: AnyController,
    pending: Option<AnyController>,
    cfg: ControllerConfig,
    kind: ControllerKind,
    model: ArmModel,
    tau_max: Joints,
    offset: Joints,
    decay: f64,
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
            pending: None,
            cfg: cfg.clone(),
            kind,
            model,
            tau_max: Joints::from(cfg.tau_max_nm),
            offset: Joints::zeros(),
            decay: 0.0,
            dt,
        }
    }

    /// Sets the bumpless-transfer time constant (0: switch at once).
    pub fn with_bumpless(mut self, bumpless_s: f64) -> Self {
        self.decay = if bumpless_s > 0.0 {
            (-self.dt / bumpless_s).exp()
        } else {
            0.0
        };
        self
    }

    /// The active control law.
    pub fn controller(&self) -> &AnyController {
        &self.controller
    }

    /// The selected law (the pending one, if a switch is under way).
    pub fn kind(&self) -> ControllerKind {
        self.kind
    }

    /// The gains in effect: (Kp, Kd, Ki) where the selected law's [`GainLayout`] keeps
    /// them (the outer loop's for ctc, Ki zero).
    pub fn gains(&self) -> (Joints, Joints, Joints) {
        let g = GainLayout::of(self.kind).read(&self.cfg);
        (g.kp, g.kd, g.ki)
    }

    /// Real-time: selects another law from the next step on, bumplessly.
    pub fn select(&mut self, kind: ControllerKind) {
        self.kind = kind;
        self.pending = Some(AnyController::new(kind, &self.cfg, self.model));
    }

    /// Real-time: new gains for the selected law from the next step on, bumplessly,
    /// where its [`GainLayout`] keeps them (`ki` is dropped for a law without an integral).
    pub fn set_gains(&mut self, kp: Joints, kd: Joints, ki: Joints) {
        GainLayout::of(self.kind).write(&mut self.cfg, &PidGains { kp, kd, ki });
        self.select(self.kind);
    }

    /// Real-time: forgets integrators and any transfer offset (on enable, after zero torque).
    pub fn reset(&mut self) {
        if let Some(new) = self.pending.take() {
            self.controller = new;
        }
        self.controller.reset();
        self.offset = Joints::zeros();
    }

    /// Real-time: the velocity estimate after measuring `q`.
    pub fn estimate(&mut self, q: &Joints) -> Joints {
        self.filter.update(q)
    }

    /// Real-time: the velocity estimate when `periods` periods (fractional: a serial
    /// device's clock) passed since the last measurement.
    pub fn estimate_over(&mut self, q: &Joints, periods: f64) -> Joints {
        self.filter.update_over(q, periods)
    }

    /// Real-time: the saturated torque for measured `q`, estimated `qd` and desired `des`.
    pub fn control(&mut self, q: &Joints, qd_est: &Joints, des: &Setpoint) -> ControlOutput {
        let input = ControlInput {
            q: *q,
            qd: *qd_est,
            des: *des,
            dt: self.dt,
        };
        if let Some(mut new) = self.pending.take() {
            let old = self.controller.update(&input);
            let fresh = new.update(&input);
            // Output old + previous offset this cycle; the new law takes over as it decays.
            self.offset += old - fresh;
            self.controller = new;
            let raw = fresh + self.offset;
            self.offset *= self.decay;
            return self.finish(*qd_est, raw);
        }
        let raw = self.controller.update(&input) + self.offset;
        self.offset *= self.decay;
        self.finish(*qd_est, raw)
    }

    fn finish(&self, qd_est: Joints, raw: Joints) -> ControlOutput {
        let tau = saturate(&raw, &self.tau_max);
        ControlOutput {
            qd_est,
            tau,
            saturated: [0, 1, 2].map(|i| raw[i] != tau[i]),
        }
    }

    /// Real-time: [`estimate`](Self::estimate) over one period, then
    /// [`control`](Self::control): a whole step for a measurement that arrives on the
    /// period, as the unit tests drive the core. The loop itself (`ControlLoop::cycle`,
    /// which the daemon and the offline simulator both run) calls
    /// [`estimate_over`](Self::estimate_over) and `control` apart: a serial device's
    /// measurement may come late or not at all, and torque is computed only while enabled.
    pub fn step(&mut self, q: &Joints, des: &Setpoint) -> ControlOutput {
        let qd_est = self.estimate(q);
        self.control(q, &qd_est, des)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn switching_laws_does_not_jump_and_then_converges_to_the_new_law() {
        let cfg = ControllerConfig::default();
        let model = ArmModel::default();
        let q = Joints::new(0.0, 1.0, 0.3);
        let des = Setpoint::rest(q + Joints::repeat(0.05));
        let mut core =
            ControlCore::new(ControllerKind::Pd, &cfg, model, 0.001, q).with_bumpless(0.1);
        let mut reference = core.clone();
        let before = core.step(&q, &des).tau;
        reference.step(&q, &des);
        core.select(ControllerKind::ModelFf);
        let at_switch = core.step(&q, &des).tau;
        // The PD output continues through the switch cycle (same input, PD has no state
        // beyond the filter): no torque jump.
        assert!((at_switch - reference.step(&q, &des).tau).norm() < 1e-12);
        assert!((at_switch - before).norm() < 1e-12);
        // After many time constants the output is the new law's.
        let mut fresh = ControlCore::new(ControllerKind::ModelFf, &cfg, model, 0.001, q);
        for _ in 0..2000 {
            fresh.step(&q, &des);
        }
        let mut last = Joints::zeros();
        for _ in 0..2000 {
            last = core.step(&q, &des).tau;
        }
        let want = fresh.step(&q, &des).tau;
        assert!((last - want).norm() < 1e-6, "{last:?} vs {want:?}");
    }

    #[test]
    fn new_gains_apply_at_the_next_step_without_a_jump() {
        let cfg = ControllerConfig::default();
        let q = Joints::zeros();
        let des = Setpoint::rest(Joints::repeat(0.01));
        let mut core = ControlCore::new(ControllerKind::Pd, &cfg, ArmModel::default(), 0.001, q);
        let before = core.step(&q, &des).tau;
        core.set_gains(Joints::repeat(120.0), Joints::repeat(2.0), Joints::zeros());
        assert_eq!(core.gains().0, Joints::repeat(120.0));
        let after = core.step(&q, &des).tau;
        assert!((after - before).norm() < 1e-12, "bumpless");
        // Without bumpless transfer the doubled Kp shows from the step after the switch.
        let next = core.step(&q, &des).tau;
        assert!((next[0] - 1.2).abs() < 1e-9, "{next:?}");
    }
}
