//! The offline simulator: the daemon's own cycle ([`ControlLoop::cycle`]) against the
//! simulated plant, over the in-memory bus, in lockstep and as fast as the CPU allows.
//! Deterministic: the same inputs give the same samples. The controller uses `[model]`;
//! the plant integrates `[plant.truth]` when there is one.
//!
//! A client session as the daemon sees one: the first cycle (t = 0) enables the arm and
//! takes control; with the law `off` the daemon stays disabled instead (the natural
//! response, which the daemon does not supervise). A trajectory that stays put
//! ([`Trajectory::duration`] 0, e.g. [`crate::traj::Hold`]) is the daemon's hold, reached
//! from the start pose by its `step` commands (a step response); any other is streamed,
//! one setpoint per period. What the daemon refuses or faults on ends the simulation with
//! its reason ([`SimError`]), as it would end the live run.
//!
//! Sample k holds the state at t = k·period (the plant before cycle k) and what cycle k
//! commanded for [t, t + period): sample 0 is the start pose. A step's steps are commands
//! of the first cycle, so its torque acts from t = 0; a streamed trajectory starts at rest
//! at `q0`, held in the first cycle, and is streamed from the second.

use crate::control::ControlOutput;
use crate::cycle::{ControlLoop, FixedHost, MemoryBus, Tick};
use crate::model::{ArmModel, Kinematics};
use crate::plant::SimPlant;
use crate::traj::{Setpoint, TrajError, Trajectory};
use crate::Joints;
use armd_config::{Config, ControllerKind};
use armd_ipc_types::{
    fault, Command, CommandCode, Mode, ReplyStatus, SetpointRejection, PROTOCOL_VERSION,
};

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

/// Why a simulation stopped early: what would end the live run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// The trajectory cannot be sampled.
    #[error(transparent)]
    Trajectory(#[from] TrajError),
    /// The daemon refused a command of the session's start (a step too large, …).
    #[error("armd refuses `{command}`: {reason}")]
    Refused {
        /// The command.
        command: &'static str,
        /// The daemon's reason.
        reason: String,
    },
    /// The daemon rejected a streamed setpoint (a jump, a limit).
    #[error("at t = {t_s:.3} s armd rejects the setpoint: {why}")]
    Rejected {
        /// Time of the setpoint, s.
        t_s: f64,
        /// The daemon's reason.
        why: SetpointRejection,
    },
    /// The daemon faulted (a measured angle or speed beyond its limit).
    #[error("at t = {t_s:.3} s armd faults ({}): zero torque", names(*.faults))]
    Faulted {
        /// Time of the period, s.
        t_s: f64,
        /// The fault bits.
        faults: u32,
    },
}

fn names(bits: u32) -> String {
    let set: Vec<&str> = fault::NAMES
        .iter()
        .filter(|(b, _)| bits & b != 0)
        .map(|(_, n)| *n)
        .collect();
    set.join(", ")
}

/// The control token the in-memory daemon grants first (its token seed).
const TOKEN_SEED: u64 = 1;

/// The daemon's cycle, the simulated plant and a trajectory stepped together.
pub struct Simulation<T> {
    cycle: ControlLoop<SimPlant>,
    bus: MemoryBus,
    traj: T,
    /// Streamed (a setpoint per period), or the daemon's hold after the start's steps.
    stream: bool,
    /// The law `off`: no session, the daemon stays disabled.
    off: bool,
    /// Where the arm starts, at rest.
    q0: Joints,
    token: u64,
    kinematics: Kinematics,
    dt: f64,
    period_ns: u64,
    k: u64,
}

impl<T: Trajectory> Simulation<T> {
    /// A simulation of `cfg`'s arm at rest at `q0`, controlled by `kind` along `traj`: the
    /// daemon's cycle gets `cfg` with `kind` as its law, the plant `cfg.plant` (its truth,
    /// delay and quantisation included). The session's commands (enable, take control, and
    /// for a trajectory that stays put the steps to it) go with the first period; if the
    /// daemon refuses one of them, the first [`Simulation::step`] says so.
    pub fn new(cfg: &Config, kind: ControllerKind, traj: T, q0: Joints) -> Self {
        let mut cfg = cfg.clone();
        // The law from the start, not selected by a command: a selection while enabled is
        // a bumpless transfer, which a session started in this law never has.
        cfg.controller.kind = kind;
        let model = ArmModel::from_config(&cfg.model);
        let dt = cfg.period_s();
        let plant = SimPlant::new(model, &cfg.plant, dt, q0);
        let mut bus = MemoryBus::new();
        // Room for what one cycle publishes, so that steady cycles allocate nothing.
        bus.states.reserve(4);
        bus.events.reserve(64);
        bus.diagnostics.reserve(4);
        bus.replies.reserve(8);
        // `off` is the natural response: the daemon disabled (zero torque, ENABLE clear, and
        // no limit faults: a disabled arm may be moved by hand), nothing streamed.
        let off = kind == ControllerKind::Off;
        let stream = !off && traj.duration() > 0.0;
        Self {
            cycle: ControlLoop::new(&cfg, plant, q0, TOKEN_SEED),
            bus,
            traj,
            stream,
            off,
            q0,
            token: 0,
            kinematics: Kinematics::new(cfg.model.link_length_in),
            dt,
            period_ns: cfg.period_ns(),
            k: 0,
        }
    }

    /// The session's commands, sent in the first period: enable, take control, and the
    /// steps to a target that stays put. Allocates (once, before the steady periods).
    fn session_script(&self) -> Result<Vec<(&'static str, Command)>, SimError> {
        let mut script = vec![
            ("enable", command(CommandCode::Enable, 0)),
            ("take-control", take_control()),
        ];
        if !self.stream {
            let target = self.traj.sample(0.0)?.q;
            for j in 0..3 {
                let size = target[j] - self.q0[j];
                if size != 0.0 {
                    // Take-control runs first in this cycle and grants the seed's token.
                    let mut c = command(CommandCode::Step, TOKEN_SEED);
                    c.values[0] = (j + 1) as f64;
                    c.values[1] = size;
                    script.push(("step", c));
                }
            }
        }
        Ok(script)
    }

    /// The daemon's replies to the session's commands: the first refusal, else the token.
    fn check_session(&mut self, script: &[(&'static str, Command)]) -> Result<(), SimError> {
        for ((name, _), reply) in script.iter().zip(&self.bus.replies) {
            if reply.status != ReplyStatus::Ok.code() {
                return Err(SimError::Refused {
                    command: name,
                    reason: armd_ipc_types::text_str(&reply.message).into_owned(),
                });
            }
        }
        self.token = self.bus.replies[1].token;
        Ok(())
    }

    /// Kinematics of the configured arm (`model.link_length_in`).
    pub fn kinematics(&self) -> &Kinematics {
        &self.kinematics
    }

    /// The simulated plant, for its true state ([`SimPlant::q`], [`SimPlant::qd`]).
    pub fn plant(&self) -> &SimPlant {
        self.cycle.plant()
    }

    /// One control period: the cycle's input for it (the session's commands in the first,
    /// else the trajectory's setpoint when streamed) through the daemon's cycle (read →
    /// estimate → supervise → control → write; the plant advances). The sample holds the
    /// state at the period's start and the torque applied over it. Real-time safe:
    /// allocates nothing once the first period has run.
    pub fn step(&mut self) -> Result<Sample, SimError> {
        let t_s = self.k as f64 * self.dt;
        let q = self.plant().q();
        let rejected_before = self.cycle.supervisor().counters.setpoints_rejected;
        let script = if self.k == 0 && !self.off {
            let script = self.session_script()?;
            for (_, c) in &script {
                self.bus.send_command(*c);
            }
            Some(script)
        } else {
            None
        };
        // The first period holds the start pose (the daemon takes setpoints only from the
        // holder, which the session becomes in that period); a trajectory starts at rest
        // there, so the stream begins with the second.
        if self.stream && self.k > 0 {
            let des = self.traj.sample(t_s)?;
            self.bus.send_setpoint(armd_ipc_types::Setpoint {
                token: self.token,
                seq: self.k,
                q: des.q.into(),
                qd: des.qd.into(),
                qdd: des.qdd.into(),
            });
        }
        let tick = Tick::on_time(self.k + 1, self.period_ns);
        self.cycle
            .cycle(&mut self.bus, &FixedHost::default(), &tick);
        if let Some(script) = script {
            if let Err(e) = self.check_session(&script) {
                self.drain();
                return Err(e);
            }
        }
        let q_meas = self.bus.states.last().map_or(q, |s| Joints::from(s.q));
        self.drain();
        // A fault first: it also rejects the setpoints that follow it (wrong mode).
        let sup = self.cycle.supervisor();
        if matches!(sup.mode(), Mode::Faulted | Mode::EStopped) {
            let faults = sup.faults();
            return Err(SimError::Faulted { t_s, faults });
        }
        let counts = sup.counters.setpoints_rejected;
        if let Some(i) = (0..counts.len()).find(|&i| counts[i] > rejected_before[i]) {
            let why = SetpointRejection::ALL[i];
            return Err(SimError::Rejected { t_s, why });
        }
        self.k += 1;
        Ok(Sample {
            t_s,
            q,
            q_meas,
            out: *self.cycle.output(),
            des: *self.cycle.desired(),
        })
    }

    /// Runs `periods` periods, handing each sample to `sink`.
    pub fn run(&mut self, periods: u64, mut sink: impl FnMut(&Sample)) -> Result<(), SimError> {
        for _ in 0..periods {
            sink(&self.step()?);
        }
        Ok(())
    }

    /// Forgets what the cycle published (keeping the buffers' room).
    fn drain(&mut self) {
        self.bus.states.clear();
        self.bus.events.clear();
        self.bus.diagnostics.clear();
        self.bus.replies.clear();
    }
}

/// The session's take-control, as a client in this process sends it.
fn take_control() -> Command {
    Command {
        pid: std::process::id(),
        ..command(CommandCode::TakeControl, 0)
    }
}

/// A command of the simulator's session.
fn command(code: CommandCode, token: u64) -> Command {
    Command {
        protocol_version: PROTOCOL_VERSION,
        code: code.code(),
        token,
        ..Command::default()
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
