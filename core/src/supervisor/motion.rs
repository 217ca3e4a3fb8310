//! The daemon's own motion: moves to a target, and the jerk-limited stop of `hold` while
//! moving. Each is planned once, when commanded, by the generator (traj::otg): time-optimal
//! within the motion limits, or stretched to a given duration, from whatever state the
//! arm is commanded in, so a move or a stop is always bumpless.

use super::{Refusal, Supervisor};
use crate::traj::Setpoint;
use crate::{Cartesian, Joints};
use armd_ipc_types::{EventKind, Mode};

/// Samples of a joint move checked against the Cartesian safe volume.
const SAFE_VOLUME_SAMPLES: usize = 64;
/// A commanded state counts as at rest (so `hold` needs no stop) below these.
const REST_QD: f64 = 1e-9;
const REST_QDD: f64 = 1e-9;

/// How fast a move goes: time-optimal within the limits scaled by `speed_scale`, or
/// stretched to `duration_s` when that is given (refused when shorter than the optimum).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pace {
    /// The move's duration, s; `None` for the time-optimal move.
    pub duration_s: Option<f64>,
    /// Speed × s, acceleration × s², jerk × s³ (the same path in 1/s the time), in (0, 1].
    pub speed_scale: f64,
}

impl Pace {
    /// The time-optimal move within the motion limits.
    pub fn optimal() -> Self {
        Self {
            duration_s: None,
            speed_scale: 1.0,
        }
    }

    /// The move stretched to `duration_s`.
    pub fn lasting(duration_s: f64) -> Self {
        Self {
            duration_s: Some(duration_s),
            ..Self::optimal()
        }
    }

    /// From a command's values: duration (0 for time-optimal) and speed scale (0 for 1).
    pub fn from_wire(duration_s: f64, speed_scale: f64) -> Self {
        Self {
            duration_s: (duration_s != 0.0).then_some(duration_s),
            speed_scale: if speed_scale == 0.0 { 1.0 } else { speed_scale },
        }
    }
}

impl From<f64> for Pace {
    fn from(duration_s: f64) -> Self {
        Self::lasting(duration_s)
    }
}

/// What the daemon's own motion is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum MotionKind {
    /// A move to a target at rest: `MoveDone` at its end.
    Move,
    /// Coming to rest where the motion takes it (`hold` while moving, a jog's end).
    Stop,
    /// Moving at a velocity while the keep-alive lasts (jog.rs).
    Jog,
}

impl Supervisor {
    /// Starts the move from `from` (the state being commanded now, so the move is bumpless)
    /// to rest at `target`; returns its duration, s.
    pub fn move_joint(
        &mut self,
        now_ns: u64,
        from: &Setpoint,
        target: &Joints,
        pace: impl Into<Pace>,
    ) -> Result<f64, Refusal> {
        self.plan(now_ns, from, target, pace.into())?;
        Ok(self.start(now_ns, target))
    }

    /// As `move_joint` to the IK solution of `target_in`, refused unless the target and the
    /// tip's whole path stay inside the Cartesian safe volume.
    pub fn move_cartesian(
        &mut self,
        now_ns: u64,
        from: &Setpoint,
        target_in: &Cartesian,
        pace: impl Into<Pace>,
    ) -> Result<f64, Refusal> {
        self.refuse_if_latched()?;
        if !target_in.iter().all(|v| v.is_finite()) {
            return Err(Refusal::TargetNotFinite);
        }
        let q = self
            .kinematics
            .ik(target_in)
            .map_err(|_| Refusal::Unreachable)?;
        if !self.limits.within_safe_volume(target_in) {
            return Err(Refusal::TargetOutsideSafeVolume);
        }
        self.plan(now_ns, from, &q, pace.into())?;
        // The safe-volume rule on the tip's path: the move may start outside (the arm
        // hanging at rest does) and enter.
        let (t0, t1) = (self.scratch.t0(), self.scratch.t1());
        let tips = (0..=SAFE_VOLUME_SAMPLES).map(|k| {
            let t = t0 + (t1 - t0) * k as f64 / SAFE_VOLUME_SAMPLES as f64;
            self.kinematics.fk(&self.scratch.eval(t).q)
        });
        if self.limits.first_exit_from_safe_volume(tips).is_some() {
            return Err(Refusal::PathLeavesSafeVolume);
        }
        Ok(self.start(now_ns, &q))
    }

    /// The duration of the time-optimal move of the last move refused as shorter than it, s.
    pub fn optimum_s(&self) -> f64 {
        self.optimum_s
    }

    /// Plans into `scratch`, leaving the motion under way untouched until it is accepted.
    fn plan(
        &mut self,
        now_ns: u64,
        from: &Setpoint,
        target: &Joints,
        pace: Pace,
    ) -> Result<(), Refusal> {
        self.refuse_if_latched()?;
        if !self.enabled() {
            return Err(Refusal::NotEnabled);
        }
        if !target.iter().all(|v| v.is_finite()) {
            return Err(Refusal::TargetNotFinite);
        }
        let max = self.limits.max_move_s;
        if pace
            .duration_s
            .is_some_and(|d| !(d.is_finite() && d > 0.0 && d <= max))
        {
            return Err(Refusal::BadDuration);
        }
        let scale = pace.speed_scale;
        if !(scale.is_finite() && scale > 0.0 && scale <= 1.0) {
            return Err(Refusal::BadSpeedScale);
        }
        if !self.limits.within_joint_limits(target) {
            return Err(Refusal::TargetOutsideJointLimits);
        }
        let limits = self.limits.motion.scaled(scale);
        let t0 = self.start_ns(now_ns, from) as f64 * 1e-9;
        self.gen
            .to_rest(
                t0,
                from,
                target,
                &limits,
                pace.duration_s,
                &mut self.scratch,
            )
            .map_err(|_| Refusal::CannotPlan)?;
        let took = self.scratch.duration();
        if let Some(d) = pace.duration_s {
            // The generator stretches to at least `d`; longer means `d` is below the optimum.
            if took > d * (1.0 + 1e-9) + 1e-9 {
                self.optimum_s = took;
                return Err(Refusal::ShorterThanOptimum);
            }
        }
        if took > max {
            return Err(Refusal::MoveTooLong);
        }
        // Started in motion toward a limit, the move may have to pass its target.
        let range = self.scratch.position_range();
        let l = &self.limits;
        if (0..3).any(|i| range[i].0 < l.q_min[i] || range[i].1 > l.q_max[i]) {
            return Err(Refusal::WouldOvershoot);
        }
        Ok(())
    }

    /// Makes the planned move the motion under way; returns its duration, s.
    fn start(&mut self, now_ns: u64, target: &Joints) -> f64 {
        std::mem::swap(&mut self.motion, &mut self.scratch);
        self.motion_kind = Some(MotionKind::Move);
        self.hold = *target;
        self.set_mode(now_ns, Mode::Moving);
        self.motion.duration()
    }

    /// `hold` while the commanded state moves: a jerk-limited stop from `from`, then Hold
    /// where it ends. False when the generator cannot plan it (the caller holds at once).
    pub(super) fn stop_motion(&mut self, now_ns: u64, from: &Setpoint) -> bool {
        if from.qd.amax() <= REST_QD && from.qdd.amax() <= REST_QDD {
            return false;
        }
        if !self.plan_stop(now_ns, from) {
            return false;
        }
        std::mem::swap(&mut self.motion, &mut self.scratch);
        self.motion_kind = Some(MotionKind::Stop);
        self.hold = self.motion.eval(self.motion.t1()).q;
        self.set_mode(now_ns, Mode::Moving);
        true
    }

    /// The jerk-limited stop from `from` into `scratch`: along the motion, at the motion
    /// limits; one that would cross a soft limit ends on it instead (the generator's
    /// fastest way to rest there).
    pub(super) fn plan_stop(&mut self, now_ns: u64, from: &Setpoint) -> bool {
        let t0 = self.start_ns(now_ns, from) as f64 * 1e-9;
        let l = self.limits.motion;
        if self
            .gen
            .to_velocity(t0, from, &Joints::zeros(), &l, &mut self.scratch)
            .is_err()
        {
            return false;
        }
        let range = self.scratch.position_range();
        let (lo, hi) = (self.limits.q_min, self.limits.q_max);
        if (0..3).all(|i| range[i].0 >= lo[i] && range[i].1 <= hi[i]) {
            return true;
        }
        let end = self.scratch.eval(self.scratch.t1()).q;
        let target = Joints::from_fn(|i, _| end[i].clamp(lo[i], hi[i]));
        self.gen
            .to_rest(t0, from, &target, &l, None, &mut self.scratch)
            .is_ok()
    }

    /// The motion's setpoint now; at its end, the arm holds where it ends.
    pub(super) fn motion_setpoint(&mut self, now_ns: u64) -> Setpoint {
        let t = now_ns as f64 * 1e-9;
        match self.motion_kind {
            // A jog goes on at its velocity past the end of its ramp.
            Some(MotionKind::Jog) => self.jog_setpoint(now_ns),
            Some(_) if t < self.motion.t1() => self.motion.eval(t),
            kind => {
                if kind == Some(MotionKind::Move) {
                    self.events
                        .push(now_ns, EventKind::MoveDone, Mode::Hold, self.faults, 0);
                }
                self.motion_kind = None;
                self.set_mode(now_ns, Mode::Hold);
                Setpoint::rest(self.hold)
            }
        }
    }
}

impl Supervisor {
    /// A step input: the held pose of `joint` (1..=3) jumps by `size_rad`. Only from Hold,
    /// so it never interrupts a stream or a move; bounded by `daemon.max_step_rad`.
    pub fn step(&mut self, joint: f64, size_rad: f64) -> Result<(), Refusal> {
        self.refuse_if_latched()?;
        if self.mode != Mode::Hold {
            return Err(Refusal::StepNeedsHold);
        }
        let index = [1.0, 2.0, 3.0]
            .iter()
            .position(|&j| j == joint)
            .ok_or(Refusal::BadJoint)?;
        if !size_rad.is_finite() {
            return Err(Refusal::StepNotFinite);
        }
        if size_rad.abs() > self.limits.max_step_rad {
            return Err(Refusal::StepTooLarge);
        }
        let mut target = self.hold;
        target[index] += size_rad;
        if !self.limits.within_joint_limits(&target) {
            return Err(Refusal::StepLeavesLimits);
        }
        self.hold = target;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Kinematics;
    use crate::supervisor::Limits;
    use armd_config::Config;
    use armd_ipc_types::ReplyStatus;

    fn enabled_at(q0: Joints) -> Supervisor {
        let cfg = Config::default();
        let mut s = Supervisor::new(Limits::from_config(&cfg), Kinematics::default(), q0, 7);
        s.enable(0, &q0).unwrap();
        s
    }

    /// Found with the fuzz invariant "the reference never leaves the soft limits"
    /// (core/fuzz): a second move, requested while the first still runs fast toward
    /// joint 1's limit (3 rad), would have to pass the limit to come back to its target.
    #[test]
    fn a_move_started_in_motion_is_refused_when_it_would_overshoot_the_limits() {
        let q0 = Joints::new(0.0, 3.0, 1.5);
        let target = Joints::new(2.99, 3.0, 1.5);
        let mut s = enabled_at(q0);
        s.move_joint(0, &Setpoint::rest(q0), &target, Pace::optimal())
            .unwrap();
        let t1 = s.motion.t1();
        // Half way, at full speed toward 3 rad. The first move itself stops in time; a
        // second one at half the speed scale (a quarter of the acceleration) cannot.
        let t_ns = (t1 * 0.5 * 1e9) as u64;
        let from = s.desired(t_ns).unwrap();
        let slow = Pace {
            speed_scale: 0.5,
            ..Pace::optimal()
        };
        // Independently: v²/2a is the shortest stopping distance within acceleration a,
        // whatever the jerk, and it ends past the limit.
        let a = Limits::from_config(&Config::default()).motion.qdd[0] * 0.25;
        let nearest_stop = from.q[0] + from.qd[0].powi(2) / (2.0 * a);
        assert!(nearest_stop > 3.0 && from.qd[0] > 0.0, "{from:?}");
        let r = s.move_joint(t_ns, &from, &target, slow);
        assert_eq!(r.unwrap_err().status(), ReplyStatus::OutsideLimits);
        // Refused, so the first move carries on.
        assert_eq!(s.mode(), Mode::Moving);
        let mut again = enabled_at(q0);
        again
            .move_joint(0, &Setpoint::rest(q0), &target, Pace::optimal())
            .unwrap();
        let later = t_ns + 1_000_000;
        assert_eq!(s.desired(later), again.desired(later));
    }

    #[test]
    fn a_move_started_in_slow_motion_away_from_the_limits_is_accepted() {
        let q0 = Joints::new(0.0, 3.0, 1.5);
        let mut s = enabled_at(q0);
        let from = Setpoint {
            q: q0,
            qd: Joints::new(0.05, 0.0, 0.0),
            qdd: Joints::zeros(),
        };
        s.move_joint(0, &from, &(q0 + Joints::new(0.5, 0.0, 0.0)), 1.0)
            .unwrap();
        assert_eq!(s.mode(), Mode::Moving);
    }

    #[test]
    fn a_duration_below_the_optimum_is_refused_naming_the_optimum() {
        let q0 = Joints::new(0.0, 3.0, 1.5);
        let target = q0 + Joints::new(2.0, -1.0, 0.5);
        let mut s = enabled_at(q0);
        let from = Setpoint::rest(q0);
        let mut probe = enabled_at(q0);
        let optimum = probe
            .move_joint(0, &from, &target, Pace::optimal())
            .unwrap();
        let r = s.move_joint(0, &from, &target, optimum * 0.9);
        assert_eq!(r, Err(Refusal::ShorterThanOptimum));
        assert!((s.optimum_s() - optimum).abs() < 1e-9);
        assert_eq!(s.mode(), Mode::Hold);
        // At the optimum and longer it is accepted; a speed scale of s takes 1/s the time.
        assert_eq!(
            s.move_joint(0, &from, &target, optimum * 1.5),
            Ok(optimum * 1.5)
        );
        let mut half = enabled_at(q0);
        let pace = Pace {
            speed_scale: 0.5,
            ..Pace::optimal()
        };
        let took = half.move_joint(0, &from, &target, pace).unwrap();
        assert!((took - 2.0 * optimum).abs() < 1e-9);
        for bad in [0.0, -0.5, 1.5, f64::NAN] {
            let pace = Pace {
                speed_scale: bad,
                ..Pace::optimal()
            };
            let r = enabled_at(q0).move_joint(0, &from, &target, pace);
            assert_eq!(r, Err(Refusal::BadSpeedScale), "{bad}");
        }
    }

    #[test]
    fn hold_while_moving_stops_jerk_limited_then_holds_where_the_stop_ends() {
        let q0 = Joints::new(0.0, 3.0, 1.5);
        let mut s = enabled_at(q0);
        let target = q0 + Joints::new(2.0, -1.0, 0.5);
        s.move_joint(0, &Setpoint::rest(q0), &target, Pace::optimal())
            .unwrap();
        let t_ns = (s.motion.t1() * 0.5 * 1e9) as u64;
        let from = s.desired(t_ns).unwrap();
        s.hold(t_ns, &from).unwrap();
        assert_eq!(s.mode(), Mode::Moving, "stopping");
        let l = s.limits().motion;
        let (mut prev, mut ms) = (from, 1);
        while s.mode() == Mode::Moving {
            let d = s.desired(t_ns + ms * 1_000_000).unwrap();
            for i in 0..3 {
                let jerk = (d.qdd[i] - prev.qdd[i]) / 1e-3;
                assert!(jerk.abs() <= l.qddd[i] * 1.001, "joint {i} jerk {jerk}");
                assert!(d.qdd[i].abs() <= l.qdd[i] * 1.001);
                // Along the motion: no joint reverses.
                assert!(d.qd[i] * from.qd[i] >= -1e-12, "joint {i} reversed");
            }
            prev = d;
            ms += 1;
            assert!(ms < 5000, "never stopped");
        }
        assert_eq!(s.mode(), Mode::Hold);
        let held = s.desired(t_ns + (ms + 1) * 1_000_000).unwrap();
        assert_eq!(held, Setpoint::rest(prev.q));
        assert!(
            (held.q - target).amax() > 0.01,
            "stopped short of the target"
        );
    }
}
