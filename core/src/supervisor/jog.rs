//! Jogging: the arm moves at a commanded joint velocity for as long as the client keeps
//! sending `jog` (each one the keep-alive), through the generator's velocity interface,
//! so every change of speed (start, new velocity, stop) is jerk-limited and bumpless.
//!
//! Two watches run every cycle of a jog, both real-time safe (one velocity-interface plan
//! and one FK, no allocation):
//! - the keep-alive: no `jog` for `Limits::jog_timeout_cycles` cycles stops the arm
//!   (jerk-limited), with a `JogTimeout` event, then Hold;
//! - the look-ahead: the jerk-limited stop from *next* cycle's desired state is planned;
//!   when it would cross a soft joint limit, the stop starts now and ends on the limit
//!   (this cycle's stop was checked inside the limits the cycle before); when its end puts
//!   the tip outside the Cartesian safe volume after the jog had entered it, the stop
//!   starts now (the end points of these stops are checked, not each stop's whole path).

use super::motion::MotionKind;
use super::{Refusal, Supervisor, TipInVolume};
use crate::traj::Setpoint;
use crate::Joints;
use armd_ipc_types::{EventKind, Mode};

/// What the look-ahead found.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Block {
    /// The stop would cross a soft joint limit; the stop's end with the crossing joints
    /// clamped onto their limits.
    JointLimit(Joints),
    /// The stop's end is outside the safe volume after the jog entered it.
    SafeVolume,
    /// The generator found no stop (not expected from a state within the limits).
    NoStop,
}

impl Supervisor {
    /// Jogs at joint velocity `velocity` (rad/s) from the state commanded now: in Hold or
    /// Moving (replacing a move or a jog under way), ramping within the motion limits
    /// scaled by `speed_scale` (0 for 1). Each call restarts the keep-alive. A zero
    /// velocity stops (jerk-limited) and holds, as `hold` does.
    pub fn jog(
        &mut self,
        now_ns: u64,
        from: &Setpoint,
        velocity: &Joints,
        speed_scale: f64,
    ) -> Result<(), Refusal> {
        self.refuse_if_latched()?;
        if !self.enabled() {
            return Err(Refusal::NotEnabled);
        }
        if !matches!(self.mode, Mode::Hold | Mode::Moving) {
            return Err(Refusal::JogNeedsHoldOrMoving);
        }
        if !velocity.iter().all(|v| v.is_finite()) {
            return Err(Refusal::JogNotFinite);
        }
        let scale = if speed_scale == 0.0 { 1.0 } else { speed_scale };
        if !(scale.is_finite() && scale > 0.0 && scale <= 1.0) {
            return Err(Refusal::BadSpeedScale);
        }
        let limits = self.limits.motion.scaled(scale);
        if (0..3).any(|i| velocity[i].abs() > limits.qd[i]) {
            return Err(Refusal::JogTooFast);
        }
        let t0 = now_ns as f64 * 1e-9;
        // The motion under way sampled now, not the previous cycle's desired state, so that
        // a keep-alive re-plans without a one-period stall.
        let from = match self.motion_kind {
            Some(_) if self.mode == Mode::Moving => self.motion.eval(t0),
            _ => *from,
        };
        if velocity.iter().all(|v| *v == 0.0) {
            self.stop_here(now_ns, &from);
            return Ok(());
        }
        self.gen
            .to_velocity(t0, &from, velocity, &limits, &mut self.scratch)
            .map_err(|_| Refusal::CannotPlan)?;
        let entered = self.limits.within_safe_volume(&self.kinematics.fk(&from.q));
        let ahead = self.scratch.eval(t0 + self.limits.period_s);
        match self.jog_blocked(t0 + self.limits.period_s, &ahead, entered) {
            Ok(entered) => self.jog_entered = entered,
            Err(Block::JointLimit(_)) => return Err(Refusal::JogAtLimit),
            Err(Block::SafeVolume) => return Err(Refusal::JogLeavesSafeVolume),
            Err(Block::NoStop) => return Err(Refusal::CannotPlan),
        }
        std::mem::swap(&mut self.motion, &mut self.scratch);
        self.motion_kind = Some(MotionKind::Jog);
        self.jog_age = 0;
        self.hold = from.q;
        self.set_mode(now_ns, Mode::Moving);
        Ok(())
    }

    /// The jog's setpoint this cycle, after its two watches (module documentation).
    pub(super) fn jog_setpoint(&mut self, now_ns: u64) -> Setpoint {
        let t = now_ns as f64 * 1e-9;
        let now = self.motion.eval(t);
        // `jog_age` is 0 in the cycle that accepted the last `jog`, as a setpoint's age is.
        let stale = self.jog_age > self.limits.jog_timeout_cycles;
        self.jog_age += 1;
        if stale {
            self.events
                .push(now_ns, EventKind::JogTimeout, self.mode, self.faults, 0);
            self.stop_here(now_ns, &now);
            return now;
        }
        let next = t + self.limits.period_s;
        let ahead = self.motion.eval(next);
        match self.jog_blocked(next, &ahead, self.jog_entered) {
            Ok(entered) => self.jog_entered = entered,
            Err(Block::JointLimit(target)) => self.stop_onto(now_ns, &now, &target),
            Err(Block::SafeVolume | Block::NoStop) => self.stop_here(now_ns, &now),
        }
        now
    }

    /// Ends a jog under way (control changed hands): the jerk-limited stop, then Hold.
    pub(super) fn end_jog(&mut self, now_ns: u64) {
        if self.motion_kind == Some(MotionKind::Jog) {
            let from = self.motion.eval(now_ns as f64 * 1e-9);
            self.stop_here(now_ns, &from);
        }
    }

    /// Hold where `from` comes to rest: at once when at rest, else after the stop.
    pub(super) fn stop_here(&mut self, now_ns: u64, from: &Setpoint) {
        self.motion_kind = None;
        if !self.stop_motion(now_ns, from) {
            self.hold = from.q;
            self.set_mode(now_ns, Mode::Hold);
        }
    }

    /// The stop from `from` to rest at `target` (a crossing joint's limit); the plain stop
    /// when that one would leave the limits itself.
    fn stop_onto(&mut self, now_ns: u64, from: &Setpoint, target: &Joints) {
        let t0 = now_ns as f64 * 1e-9;
        let l = self.limits.motion;
        let ok = self
            .gen
            .to_rest(t0, from, target, &l, None, &mut self.scratch)
            .is_ok()
            && {
                let range = self.scratch.position_range();
                let (lo, hi) = (self.limits.q_min, self.limits.q_max);
                (0..3).all(|i| range[i].0 >= lo[i] - 1e-12 && range[i].1 <= hi[i] + 1e-12)
            };
        if !ok {
            self.stop_here(now_ns, from);
            return;
        }
        std::mem::swap(&mut self.motion, &mut self.scratch);
        self.motion_kind = Some(MotionKind::Stop);
        self.hold = *target;
        self.set_mode(now_ns, Mode::Moving);
    }

    /// The look-ahead: plans the stop from `ahead` (the jog's state at `t_s`) into `probe`;
    /// `Ok` with whether the jog has entered the safe volume, or why it must stop now.
    fn jog_blocked(&mut self, t_s: f64, ahead: &Setpoint, entered: bool) -> Result<bool, Block> {
        let l = self.limits.motion;
        self.gen
            .to_velocity(t_s, ahead, &Joints::zeros(), &l, &mut self.probe)
            .map_err(|_| Block::NoStop)?;
        let range = self.probe.position_range();
        let end = self.probe.eval(self.probe.t1()).q;
        let (lo, hi) = (self.limits.q_min, self.limits.q_max);
        if (0..3).any(|i| range[i].0 < lo[i] || range[i].1 > hi[i]) {
            return Err(Block::JointLimit(Joints::from_fn(|i, _| {
                end[i].clamp(lo[i], hi[i])
            })));
        }
        let mut watch = self.limits.safe_volume_watch_after(entered);
        match watch.next(&self.kinematics.fk(&end)) {
            TipInVolume::Left => Err(Block::SafeVolume),
            TipInVolume::Inside => Ok(true),
            TipInVolume::NotEntered => Ok(entered),
        }
    }
}

#[cfg(test)]
mod tests;
