//! Move-to: the daemon interpolates from the current desired state to a target at rest.

use super::{Refusal, Supervisor};
use crate::traj::{Segment, Setpoint};
use crate::{Cartesian, Joints};
use armd_ipc_types::{EventKind, Mode};

/// Samples of a joint move checked against the Cartesian safe volume.
const SAFE_VOLUME_SAMPLES: usize = 64;

impl Supervisor {
    /// Starts a quintic move from `from` (the state being commanded now, so the move is
    /// bumpless) to rest at `target` over `duration_s`.
    pub fn move_joint(
        &mut self,
        now_ns: u64,
        from: &Setpoint,
        target: &Joints,
        duration_s: f64,
    ) -> Result<(), Refusal> {
        let seg = self.plan(now_ns, from, target, duration_s)?;
        self.start(now_ns, seg, target);
        Ok(())
    }

    /// As `move_joint` to the IK solution of `target_in`, refused unless the target and the
    /// tip's whole path stay inside the Cartesian safe volume.
    pub fn move_cartesian(
        &mut self,
        now_ns: u64,
        from: &Setpoint,
        target_in: &Cartesian,
        duration_s: f64,
    ) -> Result<(), Refusal> {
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
        let seg = self.plan(now_ns, from, &q, duration_s)?;
        // The safe-volume rule on the tip's path: the move may start outside (the arm
        // hanging at rest does) and enter.
        let t0 = now_ns as f64 * 1e-9;
        let tips = (0..=SAFE_VOLUME_SAMPLES).map(|k| {
            let t = t0 + duration_s * k as f64 / SAFE_VOLUME_SAMPLES as f64;
            self.kinematics.fk(&seg.eval(t).q)
        });
        if self.limits.first_exit_from_safe_volume(tips).is_some() {
            return Err(Refusal::PathLeavesSafeVolume);
        }
        self.start(now_ns, seg, &q);
        Ok(())
    }

    fn plan(
        &self,
        now_ns: u64,
        from: &Setpoint,
        target: &Joints,
        duration_s: f64,
    ) -> Result<Segment, Refusal> {
        self.refuse_if_latched()?;
        if !self.enabled() {
            return Err(Refusal::NotEnabled);
        }
        if !target.iter().all(|v| v.is_finite()) {
            return Err(Refusal::TargetNotFinite);
        }
        if !(duration_s.is_finite() && duration_s > 0.0 && duration_s <= self.limits.max_move_s) {
            return Err(Refusal::BadDuration);
        }
        if !self.limits.within_joint_limits(target) {
            return Err(Refusal::TargetOutsideJointLimits);
        }
        // A rest-to-rest quintic peaks at 1.875·Δq/T.
        if (0..3)
            .any(|i| 1.875 * (target[i] - from.q[i]).abs() / duration_s > self.limits.qd_max[i])
        {
            return Err(Refusal::TooFast);
        }
        self.path_within_limits(from, target, duration_s)?;
        Ok(Segment::to_rest(
            now_ns as f64 * 1e-9,
            from,
            *target,
            duration_s,
        ))
    }

    /// A move that starts in motion (from a stream or another move) can overshoot its
    /// target and run faster than the same move from rest. The quintic is the rest-to-rest move plus
    /// h(t) with h(0) = 0, ḣ(0) = q̇, ḧ(0) = q̈ and h = ḣ = ḧ = 0 at the end. Bernstein control
    /// points bound both: the path lies in the hull of q, q + c1, q + c2 and the target
    /// (c1 = q̇·T/5, c2 = 2q̇·T/5 + q̈·T²/20), and ḣ in the hull of q̇, q̇ + q̈·T/4 and
    /// −(2q̇ + q̈·T/4). From rest c1 = c2 = 0 and the checks above are already exact.
    fn path_within_limits(&self, from: &Setpoint, target: &Joints, t: f64) -> Result<(), Refusal> {
        let l = &self.limits;
        for i in 0..3 {
            let (q, qd, qdd) = (from.q[i], from.qd[i], from.qdd[i]);
            if qd == 0.0 && qdd == 0.0 {
                continue;
            }
            let (c1, c2) = (qd * t / 5.0, 2.0 * qd * t / 5.0 + qdd * t * t / 20.0);
            let hull = [q, q + c1, q + c2, target[i]];
            if hull.iter().any(|&p| !(p >= l.q_min[i] && p <= l.q_max[i])) {
                return Err(Refusal::WouldOvershoot);
            }
            let extra = [qd, qd + qdd * t / 4.0, 2.0 * qd + qdd * t / 4.0];
            let peak =
                1.875 * (target[i] - q).abs() / t + extra.iter().fold(0.0, |m, v| v.abs().max(m));
            if peak.is_nan() || peak > l.qd_max[i] {
                return Err(Refusal::WouldOverspeed);
            }
        }
        Ok(())
    }

    fn start(&mut self, now_ns: u64, seg: Segment, target: &Joints) {
        self.motion = Some(seg);
        self.hold = *target;
        self.set_mode(now_ns, Mode::Moving);
    }

    /// The move's setpoint now; at its end, the arm holds the target.
    pub(super) fn motion_setpoint(&mut self, now_ns: u64) -> Setpoint {
        let t = now_ns as f64 * 1e-9;
        match self.motion {
            Some(seg) if t < seg.t1() => seg.eval(t),
            _ => {
                self.motion = None;
                self.events
                    .push(now_ns, EventKind::MoveDone, Mode::Hold, self.faults, 0);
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
    use crate::traj::{Order, Waypoint};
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
    /// joint 1's limit (3 rad), was planned from that speed and overshot to 3.002 rad.
    #[test]
    fn a_move_started_in_motion_is_refused_when_it_would_overshoot_the_limits() {
        let q0 = Joints::new(0.0, 3.0, 1.5);
        let target = Joints::new(2.99, 3.0, 1.5);
        let mut s = enabled_at(q0);
        s.move_joint(0, &Setpoint::rest(q0), &target, 0.6).unwrap();
        let t_ns = 420_000_000;
        let from = s.desired(t_ns).unwrap();
        assert!(from.qd[0] > 2.0, "still moving fast: {from:?}");
        // Independently: the quintic from this state reaches beyond the limit.
        let t0 = t_ns as f64 * 1e-9;
        let a = Waypoint {
            t_s: t0,
            state: from,
        };
        let b = Waypoint {
            t_s: t0 + 1.0,
            state: Setpoint::rest(target),
        };
        let seg = Segment::new(Order::Quintic, &a, &b);
        let peak = (0..=1000)
            .map(|k| seg.eval(t0 + k as f64 * 1e-3).q[0])
            .fold(f64::MIN, f64::max);
        assert!(peak > 3.0, "peak {peak}");
        let r = s.move_joint(t_ns, &from, &target, 1.0);
        assert_eq!(r.unwrap_err().status(), ReplyStatus::OutsideLimits);
        // Refused, so the first move carries on.
        assert_eq!(s.mode(), Mode::Moving);
        assert_eq!(s.desired(t_ns + 1_000_000).unwrap().q[0], {
            let mut again = enabled_at(q0);
            again
                .move_joint(0, &Setpoint::rest(q0), &target, 0.6)
                .unwrap();
            again.desired(t_ns + 1_000_000).unwrap().q[0]
        });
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
}
