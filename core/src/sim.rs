//! The offline simulator: the daemon's control step against the simulated plant in
//! lockstep, as fast as the CPU allows. Deterministic: the same inputs give the same samples.
//! The controller uses `[model]`; the plant integrates `[plant.truth]` when there is one.

use crate::control::{ControlCore, ControlOutput};
use crate::model::{ArmModel, Kinematics};
use crate::plant::{Plant, SimPlant};
use crate::traj::{Setpoint, TrajError, Trajectory};
use crate::Joints;
use armd_config::{Config, ControllerKind};

/// One control period of a simulation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Time of the period's start, s.
    pub t_s: f64,
    /// True joint angles at `t_s`, rad.
    pub q: Joints,
    /// Angles the controller measured, rad.
    pub q_meas: Joints,
    /// The controller's output for the period.
    pub out: ControlOutput,
    /// Desired state at `t_s`.
    pub des: Setpoint,
}

/// A plant, a control core and a trajectory stepped together.
pub struct Simulation<T> {
    plant: SimPlant,
    core: ControlCore,
    traj: T,
    kinematics: Kinematics,
    dt: f64,
    k: u64,
}

impl<T: Trajectory> Simulation<T> {
    /// A simulation of `cfg`'s arm at rest at `q0`, controlled by `kind` along `traj`: the
    /// control core gets `cfg.model`, the plant `cfg.plant` (its truth, delay and
    /// quantisation included).
    pub fn new(cfg: &Config, kind: ControllerKind, traj: T, q0: Joints) -> Self {
        let model = ArmModel::from_config(&cfg.model);
        let dt = cfg.period_s();
        Self {
            plant: SimPlant::new(model, &cfg.plant, dt, q0),
            core: ControlCore::new(kind, &cfg.controller, model, dt, q0),
            traj,
            kinematics: Kinematics::new(cfg.model.link_length_in),
            dt,
            k: 0,
        }
    }

    /// Kinematics of the configured arm (`model.link_length_in`).
    pub fn kinematics(&self) -> &Kinematics {
        &self.kinematics
    }

    /// The simulated plant, for its true state ([`SimPlant::q`], [`SimPlant::qd`]).
    pub fn plant(&self) -> &SimPlant {
        &self.plant
    }

    /// One control period: read → sample the trajectory → control → write (the plant
    /// advances). Real-time safe: allocates nothing.
    pub fn step(&mut self) -> Result<Sample, TrajError> {
        let t_s = self.k as f64 * self.dt;
        let q = self.plant.q();
        let q_meas = self.plant.read().map_or(q, |r| r.q);
        let des = self.traj.sample(t_s)?;
        let out = self.core.step(&q_meas, &des);
        // The simulated plant cannot fail; a serial plant would fault the loop here.
        let _ = self.plant.write(&out.tau, true);
        self.k += 1;
        Ok(Sample {
            t_s,
            q,
            q_meas,
            out,
            des,
        })
    }

    /// Runs `periods` periods, handing each sample to `sink`.
    pub fn run(&mut self, periods: u64, mut sink: impl FnMut(&Sample)) -> Result<(), TrajError> {
        for _ in 0..periods {
            sink(&self.step()?);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::traj::Hold;
    use std::f64::consts::FRAC_PI_2;

    #[test]
    fn pd_steady_state_error_is_the_gravity_offset() {
        // At rest, Kp e = −G(θ) (the velocity term vanishes): e2 = −p4 g sin θ2 / Kp,
        // e3 = −p5 g cos θ3 / Kp, evaluated at the settled pose.
        let cfg = Config::default();
        let target = Joints::new(0.3, FRAC_PI_2, 0.0);
        let mut sim = Simulation::new(&cfg, ControllerKind::Pd, Hold(target), target);
        sim.run(10_000, |_| {}).unwrap();
        let q = sim.plant().q();
        let (p4, p5, g, kp) = (0.0753, 0.0298, 9.81, 60.0);
        let e = target - q;
        assert!((e[1] - (-p4 * g * q[1].sin() / kp)).abs() < 1e-6, "{e:?}");
        assert!((e[2] - (-p5 * g * q[2].cos() / kp)).abs() < 1e-6, "{e:?}");
        assert!(e[0].abs() < 1e-9);
        assert!(e[1].abs() > 0.01, "the offset is real: {e:?}");
    }

    #[test]
    fn pd_settles_at_the_truths_gravity_offset_not_the_models() {
        // The plant's links are heavier than the controller believes: the offset is the
        // truth's, p4' g sin θ2 / Kp, with the model's controller unchanged.
        let text = "[plant.truth]\np = [0.0330, 0.01408, 0.00836, 0.0900, 0.0350]\n";
        let cfg = Config::from_toml_str(text, "truth.toml").unwrap();
        let target = Joints::new(0.3, FRAC_PI_2, 0.0);
        let mut sim = Simulation::new(&cfg, ControllerKind::Pd, Hold(target), target);
        sim.run(10_000, |_| {}).unwrap();
        let q = sim.plant().q();
        let e = target - q;
        let (p4, p5, g, kp) = (0.0900, 0.0350, 9.81, 60.0);
        assert!((e[1] - (-p4 * g * q[1].sin() / kp)).abs() < 1e-6, "{e:?}");
        assert!((e[2] - (-p5 * g * q[2].cos() / kp)).abs() < 1e-6, "{e:?}");
        // The model's offset would be 0.0753 g / 60 ≈ 0.0123 rad; the truth's is ≈ 0.0147.
        assert!(
            (e[1] - (-0.0753 * g * q[1].sin() / kp)).abs() > 1e-3,
            "{e:?}"
        );
    }

    #[test]
    fn a_truth_equal_to_the_model_changes_nothing() {
        let plain = Config::default();
        let text = "[plant.truth]\ng = 9.81\np = [0.0300, 0.0128, 0.0076, 0.0753, 0.0298]\n\
                    j1_kg_m2 = 0.0167\nviscous_friction = [0.04, 0.04, 0.037]\n\
                    coulomb_friction_nm = [0.0, 0.0, 0.0]\n";
        let same = Config::from_toml_str(text, "same.toml").unwrap();
        let q0 = Joints::new(0.0, FRAC_PI_2, 0.0);
        let target = Joints::new(0.2, 1.8, 0.3);
        let mut a = Simulation::new(&plain, ControllerKind::Pid, Hold(target), q0);
        let mut b = Simulation::new(&same, ControllerKind::Pid, Hold(target), q0);
        for _ in 0..3000 {
            assert_eq!(a.step().unwrap(), b.step().unwrap());
        }
    }

    #[test]
    fn pid_removes_the_gravity_offset() {
        let cfg = Config::default();
        let target = Joints::new(0.0, FRAC_PI_2, 0.0);
        let mut sim = Simulation::new(&cfg, ControllerKind::Pid, Hold(target), target);
        sim.run(30_000, |_| {}).unwrap();
        let e = (sim.plant().q() - target).amax();
        // The PD offset here is 0.0123 rad; Ki = 10 integrates it away on a ~6 s scale.
        assert!(e < 0.0123 * 0.02, "{e}");
    }
}
