//! Move-to: the daemon interpolates from the current desired state to a target at rest.

use super::{Refusal, Supervisor};
use crate::traj::{Order, Segment, Setpoint, Waypoint};
use crate::{Cartesian, Joints};
use armd_ipc_types::{EventKind, Mode, ReplyStatus};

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
            return Err((ReplyStatus::BadValue, "target is not finite"));
        }
        let q = self
            .kinematics
            .ik(target_in)
            .map_err(|_| (ReplyStatus::Unreachable, "target is out of the arm's reach"))?;
        if !self.limits.within_safe_volume(target_in) {
            return Err((
                ReplyStatus::OutsideLimits,
                "target is outside the Cartesian safe volume",
            ));
        }
        let seg = self.plan(now_ns, from, &q, duration_s)?;
        // A move may start outside the volume (the arm hanging at rest does), but once the
        // tip is inside it must stay inside.
        let t0 = now_ns as f64 * 1e-9;
        let inside = (0..=SAFE_VOLUME_SAMPLES).map(|k| {
            let t = t0 + duration_s * k as f64 / SAFE_VOLUME_SAMPLES as f64;
            self.limits
                .within_safe_volume(&self.kinematics.fk(&seg.eval(t).q))
        });
        let leaves = inside.skip_while(|&inside| !inside).any(|inside| !inside);
        if leaves {
            return Err((
                ReplyStatus::OutsideLimits,
                "the move's path leaves the Cartesian safe volume",
            ));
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
            return Err((ReplyStatus::WrongMode, "not enabled"));
        }
        if !target.iter().all(|v| v.is_finite()) {
            return Err((ReplyStatus::BadValue, "target is not finite"));
        }
        if !(duration_s.is_finite() && duration_s > 0.0 && duration_s <= self.limits.max_move_s) {
            return Err((
                ReplyStatus::BadValue,
                "duration must be > 0 s and at most daemon.max_move_s",
            ));
        }
        if !self.limits.within_joint_limits(target) {
            return Err((
                ReplyStatus::OutsideLimits,
                "target is outside the soft joint limits",
            ));
        }
        // A rest-to-rest quintic peaks at 1.875·Δq/T.
        if (0..3)
            .any(|i| 1.875 * (target[i] - from.q[i]).abs() / duration_s > self.limits.qd_max[i])
        {
            return Err((
                ReplyStatus::OutsideLimits,
                "too fast for the joint speed limits: give a longer duration",
            ));
        }
        let t0 = now_ns as f64 * 1e-9;
        let a = Waypoint {
            t_s: t0,
            state: *from,
        };
        let b = Waypoint {
            t_s: t0 + duration_s,
            state: Setpoint::rest(*target),
        };
        Ok(Segment::new(Order::Quintic, &a, &b))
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
            return Err((ReplyStatus::WrongMode, "a step needs the daemon in hold"));
        }
        let index = [1.0, 2.0, 3.0]
            .iter()
            .position(|&j| j == joint)
            .ok_or((ReplyStatus::BadValue, "joint must be 1, 2 or 3"))?;
        if !size_rad.is_finite() {
            return Err((ReplyStatus::BadValue, "step size is not finite"));
        }
        if size_rad.abs() > self.limits.max_step_rad {
            return Err((
                ReplyStatus::OutsideLimits,
                "step size beyond daemon.max_step_rad",
            ));
        }
        let mut target = self.hold;
        target[index] += size_rad;
        if !self.limits.within_joint_limits(&target) {
            return Err((
                ReplyStatus::OutsideLimits,
                "the step leaves the soft joint limits",
            ));
        }
        self.hold = target;
        Ok(())
    }
}
