//! Online trajectory generation: time-optimal, jerk-limited motion of the three joints,
//! time-synchronised (they start and arrive together), from any state within the limits.
//!
//! The generator is Ruckig (rsruckig, the pure-Rust port; its durations equal the reference
//! `ruckig` package's: tests/python/ruckig_reference.py). A [`Motion`] is planned once, when
//! it is commanded, and sampled each cycle by time, so a move is the same whatever the
//! cycle's timing. Planning into an existing [`Motion`] reuses its storage: after the
//! first plan, neither planning nor sampling allocates (the no-allocation test).

use super::Setpoint;
use crate::Joints;
use rsruckig::prelude::{
    ControlInterface, DataArrayOrVec, InputParameter, Ruckig, RuckigError, Synchronization,
    ThrowErrorHandler, Trajectory,
};
use thiserror::Error;

/// The kinematic limits a motion keeps, per joint: speed, acceleration and jerk.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionLimits {
    /// |q̇| bound, rad/s.
    pub qd: Joints,
    /// |q̈| bound, rad/s².
    pub qdd: Joints,
    /// |q⃛| bound, rad/s³.
    pub qddd: Joints,
}

impl MotionLimits {
    /// The limits of a motion `scale` times as fast (0 < scale ≤ 1): speed × s, acceleration
    /// × s², jerk × s³, so that a scaled move follows the same path in 1/s the time.
    pub fn scaled(&self, scale: f64) -> Self {
        Self {
            qd: self.qd * scale,
            qdd: self.qdd * scale.powi(2),
            qddd: self.qddd * scale.powi(3),
        }
    }

    /// These limits with every joint's speed at most `qd_max` (rad/s).
    pub fn capped(&self, qd_max: f64) -> Self {
        Self {
            qd: self.qd.map(|v| v.min(qd_max)),
            ..*self
        }
    }

    /// Whether every bound is finite and positive (the generator needs that).
    pub fn valid(&self) -> bool {
        [self.qd, self.qdd, self.qddd]
            .iter()
            .all(|v| v.iter().all(|x| x.is_finite() && *x > 0.0))
    }
}

/// Why a motion could not be planned.
#[derive(Debug, Error, Clone, Copy, PartialEq, Eq)]
pub enum PlanError {
    /// A state, target or limit is not finite, or a limit is not positive.
    #[error("the start state, target or limits are not finite and positive")]
    BadInput,
    /// The generator refused the input (a state it cannot bring within the limits).
    #[error(
        "the trajectory generator refused the input (a state it cannot bring within the limits)"
    )]
    Refused,
    /// The generator found no trajectory for a valid input.
    #[error("the trajectory generator found no motion")]
    NotFound,
}

/// A planned motion: the generator's trajectory and the time it starts.
#[derive(Debug, Clone)]
pub struct Motion {
    traj: Trajectory<3>,
    t0_s: f64,
    synchronised: bool,
}

impl Default for Motion {
    fn default() -> Self {
        Self {
            traj: Trajectory::new(None),
            t0_s: 0.0,
            synchronised: true,
        }
    }
}

impl Motion {
    /// Whether the joints start and arrive together (see [`Generator`]: false only for
    /// the velocity changes rsruckig 3.0.1 gets wrong, planned joint by joint instead).
    pub fn synchronised(&self) -> bool {
        self.synchronised
    }

    /// Whether every joint's profile keeps `jerk` (rad/s³), read off the profile's
    /// pieces: each is a constant jerk over its time.
    fn keeps_jerk(&self, jerk: &Joints) -> bool {
        self.traj.get_profiles().iter().all(|section| {
            (0..3).all(|i| {
                let (p, limit) = (&section[i], jerk[i] * (1.0 + 1e-9) + 1e-12);
                let ok = |t: &[f64], j: &[f64]| {
                    t.iter().zip(j).all(|(t, j)| *t <= 0.0 || j.abs() <= limit)
                };
                ok(&p.t, &p.j) && ok(&p.brake.t, &p.brake.j)
            })
        })
    }

    /// When the motion starts, s.
    pub fn t0(&self) -> f64 {
        self.t0_s
    }

    /// When it reaches its target (its target velocity, for a velocity motion), s.
    pub fn t1(&self) -> f64 {
        self.t0_s + self.traj.get_duration()
    }

    /// How long it takes, s.
    pub fn duration(&self) -> f64 {
        self.traj.get_duration()
    }

    /// The desired state at `t_s`: the start state before `t0`, the end state (at rest, or
    /// moving on at the target velocity) after `t1`.
    pub fn eval(&self, t_s: f64) -> Setpoint {
        self.eval_with_jerk(t_s).0
    }

    /// As [`Motion::eval`], with the jerk commanded at `t_s` (rad/s³).
    pub fn eval_with_jerk(&self, t_s: f64) -> (Setpoint, Joints) {
        let mut p = DataArrayOrVec::<f64, 3>::new(None, 0.0);
        let mut v = DataArrayOrVec::<f64, 3>::new(None, 0.0);
        let mut a = DataArrayOrVec::<f64, 3>::new(None, 0.0);
        let mut j = DataArrayOrVec::<f64, 3>::new(None, 0.0);
        let mut section = None;
        self.traj.at_time(
            (t_s - self.t0_s).max(0.0),
            &mut Some(&mut p),
            &mut Some(&mut v),
            &mut Some(&mut a),
            &mut Some(&mut j),
            &mut section,
        );
        let joints = |x: &DataArrayOrVec<f64, 3>| Joints::new(x[0], x[1], x[2]);
        let s = Setpoint {
            q: joints(&p),
            qd: joints(&v),
            qdd: joints(&a),
        };
        (s, joints(&j))
    }

    /// The lowest and highest angle each joint passes through, rad.
    pub fn position_range(&mut self) -> [(f64, f64); 3] {
        let b = self.traj.get_position_extrema();
        [0, 1, 2].map(|i| (b[i].min, b[i].max))
    }
}

/// The generator, with its input kept between plans so that planning does not allocate.
#[derive(Debug, Clone)]
pub struct Generator {
    otg: Ruckig<3, ThrowErrorHandler>,
    input: InputParameter<3>,
}

impl Generator {
    /// A generator for a loop of period `period_s`.
    pub fn new(period_s: f64) -> Self {
        Self {
            otg: Ruckig::new(None, period_s),
            input: InputParameter::new(None),
        }
    }

    /// Plans the time-optimal motion from `from` to rest at `target`, or one stretched to
    /// `min_duration_s` when that is longer, starting at `t0_s`.
    pub fn to_rest(
        &mut self,
        t0_s: f64,
        from: &Setpoint,
        target: &Joints,
        limits: &MotionLimits,
        min_duration_s: Option<f64>,
        out: &mut Motion,
    ) -> Result<(), PlanError> {
        let at = Setpoint::rest(*target);
        self.to_rest_at(t0_s, from, &at, limits, min_duration_s, out)
    }

    /// As [`Generator::to_rest`] to the state `target` (which may be moving: the start of a
    /// trajectory a lead-in joins).
    pub fn to_rest_at(
        &mut self,
        t0_s: f64,
        from: &Setpoint,
        target: &Setpoint,
        limits: &MotionLimits,
        min_duration_s: Option<f64>,
        out: &mut Motion,
    ) -> Result<(), PlanError> {
        let finite = [target.q, target.qd, target.qdd]
            .iter()
            .all(|v| v.iter().all(|x| x.is_finite()));
        if !finite || min_duration_s.is_some_and(|d| !(d.is_finite() && d >= 0.0)) {
            return Err(PlanError::BadInput);
        }
        self.set_common(from, limits)?;
        let inp = &mut self.input;
        inp.control_interface = ControlInterface::Position;
        for i in 0..3 {
            inp.target_position[i] = target.q[i];
            inp.target_velocity[i] = target.qd[i];
            inp.target_acceleration[i] = target.qdd[i];
        }
        inp.minimum_duration = min_duration_s;
        self.calculate(t0_s, out)
    }

    /// Plans the time-optimal, jerk-limited change from `from` to moving at `velocity`
    /// (zero acceleration), starting at `t0_s`: a stop when `velocity` is zero.
    pub fn to_velocity(
        &mut self,
        t0_s: f64,
        from: &Setpoint,
        velocity: &Joints,
        limits: &MotionLimits,
        out: &mut Motion,
    ) -> Result<(), PlanError> {
        if !velocity.iter().all(|x| x.is_finite()) {
            return Err(PlanError::BadInput);
        }
        self.set_common(from, limits)?;
        let inp = &mut self.input;
        inp.control_interface = ControlInterface::Velocity;
        for i in 0..3 {
            inp.target_velocity[i] = velocity[i];
            inp.target_acceleration[i] = 0.0;
        }
        inp.minimum_duration = None;
        self.calculate(t0_s, out)
    }

    fn set_common(&mut self, from: &Setpoint, limits: &MotionLimits) -> Result<(), PlanError> {
        let finite = [from.q, from.qd, from.qdd]
            .iter()
            .all(|v| v.iter().all(|x| x.is_finite()));
        if !finite || !limits.valid() {
            return Err(PlanError::BadInput);
        }
        let inp = &mut self.input;
        for i in 0..3 {
            inp.current_position[i] = from.q[i];
            inp.current_velocity[i] = from.qd[i];
            inp.current_acceleration[i] = from.qdd[i];
            inp.max_velocity[i] = limits.qd[i];
            inp.max_acceleration[i] = limits.qdd[i];
            inp.max_jerk[i] = limits.qddd[i];
        }
        Ok(())
    }

    /// rsruckig 3.0.1 accepts, for a velocity change synchronised to a longer joint's time,
    /// a profile whose jerk exceeds the limit (its `VelocityThirdOrderStep2::time_none`
    /// skips the reference's `|jf| < |jMax|` check: up to 574× the limit in 15 of 260
    /// random stops, tests/tests/motion_reference.rs). Such a plan is made again joint by
    /// joint (each joint's own time-optimal change, the slowest joint's time unchanged):
    /// within the limits, though the other joints then arrive earlier.
    fn calculate(&mut self, t0_s: f64, out: &mut Motion) -> Result<(), PlanError> {
        self.run(out)?;
        out.synchronised = true;
        let jerk = Joints::new(
            self.input.max_jerk[0],
            self.input.max_jerk[1],
            self.input.max_jerk[2],
        );
        if !out.keeps_jerk(&jerk) {
            self.input.synchronization = Synchronization::None;
            let again = self.run(out);
            self.input.synchronization = Synchronization::Time;
            again?;
            out.synchronised = false;
            if !out.keeps_jerk(&jerk) {
                return Err(PlanError::NotFound);
            }
        }
        out.t0_s = t0_s;
        Ok(())
    }

    fn run(&mut self, out: &mut Motion) -> Result<(), PlanError> {
        // Only the error path allocates (the generator formats its message, dropped here:
        // a Copy error crosses the cycle); the inputs are checked above so that it is not
        // taken for anything a client can send.
        self.otg
            .calculate(&self.input, &mut out.traj)
            .map(|_| ())
            .map_err(|e| match e {
                RuckigError::ValidationError(_) => PlanError::Refused,
                RuckigError::CalculatorError(_) => PlanError::NotFound,
            })
    }
}

#[cfg(test)]
mod tests;
