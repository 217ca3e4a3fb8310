//! Buffered trajectories: accepting time-stamped points from the client in control, and
//! following them in the loop. Every check runs when a point is accepted, not when it is
//! due, so a refused point never changes the motion; an empty buffer before the last point
//! brings the arm to rest along its path.

use super::buffer::{Point, Sample, CAPACITY};
use super::{Limits, Supervisor, Violation};
use crate::traj::Setpoint;
use crate::Joints;
use armd_ipc_types::{point_flag, EventKind, Mode, PointRejection, TrajectoryPoint};

/// Shortest interval between two `PointRejected` events of the same reason.
const REJECTION_REPORT_NS: u64 = 1_000_000_000;
/// A last point is at rest when every |q̇| and |q̈| is below these (clients compute the end
/// of a smooth path in floating point).
const REST_QD: f64 = 1e-6;
const REST_QDD: f64 = 1e-4;

/// Counters of the trajectory buffer, published in diagnostics.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct TrajCounters {
    /// Points accepted into the buffer.
    pub accepted: u64,
    /// Points refused, element `i` for `PointRejection` code `i`.
    pub rejected: [u64; PointRejection::COUNT],
    /// Points of the holder missing by seq (dropped before the supervisor was offered them).
    pub lost: u64,
    /// Times the buffer ran dry before a last point (the arm stopped along its path).
    pub underruns: u64,
    /// Trajectories followed to their last point.
    pub completed: u64,
}

impl TrajCounters {
    /// Points refused, all reasons.
    pub fn rejected_total(&self) -> u64 {
        self.rejected.iter().sum()
    }
}

/// Where a trajectory stands, for the state stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TrajStatus {
    /// Seq of the newest point taken from the holder.
    pub seq: u64,
    /// Points waiting in the buffer (accepted, their time not yet reached).
    pub buffered: u32,
    /// Capacity of the buffer, points.
    pub capacity: u32,
}

impl Supervisor {
    /// Real-time: validates a trajectory point and, if valid, appends it to the buffer. The
    /// first valid point in `Hold` starts `Tracking` from the held pose at `now_ns`.
    pub fn offer_point(&mut self, now_ns: u64, p: &TrajectoryPoint) -> Result<(), PointRejection> {
        let from_holder = self.holder.map(|h| h.token) == Some(p.token);
        if from_holder && p.seq > self.point_seq_seen {
            if self.point_seq_seen > 0 {
                self.traj.lost += p.seq - self.point_seq_seen - 1;
            }
            self.point_seq_seen = p.seq;
        }
        let point = Point {
            t_ns: p.t_ns,
            seq: p.seq,
            state: Setpoint {
                q: p.q.into(),
                qd: p.qd.into(),
                qdd: p.qdd.into(),
            },
            last: p.flags & point_flag::LAST != 0,
        };
        let replace = p.flags & point_flag::REPLACE != 0;
        let r = self
            .validate_point(now_ns, p.token, &point, replace)
            .and_then(|anchor| self.check_stop_from(&point).map(|_| anchor));
        match r {
            Ok(anchor) => {
                if let Some(a) = anchor {
                    self.buffer.start(a);
                    self.stopping = false;
                }
                self.buffer.push(point);
                self.point_seq_accepted = point.seq;
                self.traj.accepted += 1;
                if self.mode == Mode::Hold {
                    self.set_mode(now_ns, Mode::Tracking);
                }
            }
            Err(why) => {
                self.traj.rejected[why as usize] += 1;
                self.report_point_rejection(now_ns, why);
            }
        }
        r.map(|_| ())
    }

    /// Ok with the anchor to start from when the point starts a trajectory.
    fn validate_point(
        &self,
        now_ns: u64,
        token: u64,
        p: &Point,
        replace: bool,
    ) -> Result<Option<Point>, PointRejection> {
        let at_now = |state| Point {
            t_ns: now_ns,
            seq: 0,
            state,
            last: false,
        };
        let tracking = self.buffer.active() && !self.stopping;
        let anchor = match self.mode {
            Mode::Hold => Some(at_now(Setpoint::rest(self.hold))),
            // A replacement starts where the trajectory stands now: its points not yet
            // reached go, the path from here to `p` is continuous to the second derivative.
            Mode::Tracking if tracking && replace => self.buffer.state_at(now_ns).map(at_now),
            Mode::Tracking if tracking => None,
            // A stop under way (an underrun, a holder that let go) is a trajectory too: a
            // replacement takes over from where the stop stands, as a new goal takes over
            // a decelerating one in joint_trajectory_controller.
            Mode::Tracking if replace && self.stopping => {
                Some(at_now(self.stop.eval(now_ns as f64 * 1e-9)))
            }
            _ => return Err(PointRejection::WrongMode),
        };
        if self.holder.map(|h| h.token) != Some(token) {
            return Err(PointRejection::NotInControl);
        }
        let s = &p.state;
        if Limits::check_finite(s).is_err() {
            return Err(PointRejection::NonFinite);
        }
        if p.seq <= self.point_seq_accepted {
            return Err(PointRejection::OutOfOrder);
        }
        if p.t_ns <= now_ns {
            return Err(PointRejection::Late);
        }
        let Some(back) = anchor.as_ref().or(self.buffer.back()) else {
            return Err(PointRejection::WrongMode);
        };
        if p.t_ns <= back.t_ns {
            return Err(PointRejection::TimeOrder);
        }
        if self.buffer.is_full() && anchor.is_none() {
            return Err(PointRejection::BufferFull);
        }
        let l = &self.limits;
        match l.check_within(s) {
            Err(Violation::OutsideJointLimits { .. }) => {
                return Err(PointRejection::OutsideJointLimits)
            }
            Err(Violation::OverSpeed { .. }) => return Err(PointRejection::OverSpeed),
            Err(Violation::NonFinite { .. }) => return Err(PointRejection::NonFinite),
            Ok(()) => {}
        }
        if p.last && !(s.qd.amax() <= REST_QD && s.qdd.amax() <= REST_QDD) {
            return Err(PointRejection::LastNotAtRest);
        }
        if !path_within_limits(l, back, p) {
            return Err(PointRejection::Jump);
        }
        // The safe-volume rule, as for a Cartesian move, on the segment from the point
        // before: every accepted point kept it, so the one before is inside unless the
        // trajectory has not entered yet.
        let tips = [&back.state.q, &s.q].map(|q| self.kinematics.fk(q));
        if l.first_exit_from_safe_volume(tips).is_some() {
            return Err(PointRejection::OutsideSafeVolume);
        }
        Ok(anchor)
    }

    fn report_point_rejection(&mut self, now_ns: u64, why: PointRejection) {
        let last = &mut self.point_rejection_reported_ns[why as usize];
        if last.is_some_and(|t| now_ns.saturating_sub(t) < REJECTION_REPORT_NS) {
            return;
        }
        *last = Some(now_ns);
        self.events.push(
            now_ns,
            EventKind::PointRejected,
            self.mode,
            self.faults,
            why.code(),
        );
    }

    /// Real-time: the buffered trajectory's setpoint at `now_ns`, or `None` when none is
    /// under way (the servo stream is followed then).
    pub(super) fn buffered_setpoint(&mut self, now_ns: u64) -> Option<Setpoint> {
        if self.stopping {
            let stop = &self.stop;
            if now_ns as f64 * 1e-9 < stop.t1() {
                return Some(stop.eval(now_ns as f64 * 1e-9));
            }
            let end = stop.eval(stop.t1());
            self.hold = end.q;
            self.set_mode(now_ns, Mode::Hold);
            return Some(Setpoint::rest(end.q));
        }
        match self.buffer.sample(now_ns)? {
            Sample::Follow(s) => Some(s),
            Sample::Done(p) => {
                self.traj.completed += 1;
                self.hold = p.state.q;
                self.events.push(
                    now_ns,
                    EventKind::TrajectoryDone,
                    Mode::Hold,
                    self.faults,
                    0,
                );
                self.set_mode(now_ns, Mode::Hold);
                Some(Setpoint::rest(p.state.q))
            }
            Sample::Dry(p) => {
                self.traj.underruns += 1;
                self.events.push(
                    now_ns,
                    EventKind::TrajectoryUnderrun,
                    Mode::Tracking,
                    self.faults,
                    p.seq as u32,
                );
                self.begin_stop(p.t_ns, &p.state);
                self.buffered_setpoint(now_ns)
            }
        }
    }

    /// Drops the points ahead and brings the arm to rest from `from` (the state commanded
    /// at `t_ns`), along its direction of motion, jerk-limited at the motion limits
    /// (`plan_stop`); `Hold` follows at rest. Should the generator find no stop (it is
    /// given only finite states within the limits), the arm holds `from`'s pose at once.
    pub(super) fn begin_stop(&mut self, t_ns: u64, from: &Setpoint) {
        self.buffer.clear();
        if self.plan_stop(t_ns, from) {
            std::mem::swap(&mut self.stop, &mut self.scratch);
            self.stopping = true;
        } else {
            self.hold = from.q;
            self.set_mode(t_ns, Mode::Hold);
        }
    }

    /// The look-ahead check: should the buffer run dry at `p`, the stop from its state must
    /// stay within the soft joint limits.
    fn check_stop_from(&mut self, p: &Point) -> Result<(), PointRejection> {
        let (lo, hi) = (self.limits.q_min, self.limits.q_max);
        let l = self.limits.motion;
        let ok = self
            .gen
            .to_velocity(0.0, &p.state, &Joints::zeros(), &l, &mut self.scratch)
            .is_ok_and(|_| {
                let r = self.scratch.position_range();
                (0..3).all(|i| r[i].0 >= lo[i] && r[i].1 <= hi[i])
            });
        if ok {
            Ok(())
        } else {
            Err(PointRejection::OutsideJointLimits)
        }
    }

    /// Counters of the trajectory buffer since start.
    pub fn traj_counters(&self) -> &TrajCounters {
        &self.traj
    }

    /// Where the trajectory stands now.
    pub fn traj_status(&self) -> TrajStatus {
        TrajStatus {
            seq: self.point_seq_seen,
            buffered: self.buffer.len() as u32,
            capacity: CAPACITY as u32,
        }
    }
}

/// Whether the quintic from `a` to `b` stays inside the soft joint limits and the speed
/// limits. A quintic lies in the convex hull of its Bernstein control points (q0, q0 +
/// q̇0·T/5, q0 + 2q̇0·T/5 + q̈0·T²/20 and the mirror images at the end), and its derivative in
/// the hull of `5·(P[k+1] − P[k])/T`: checking those bounds the whole path, conservatively by
/// O(q̈·T) only, so a client may send points as sparse as it likes.
pub fn path_within_limits(l: &Limits, a: &Point, b: &Point) -> bool {
    let t = (b.t_ns - a.t_ns) as f64 * 1e-9;
    (0..3).all(|i| {
        let (q0, v0, a0) = (a.state.q[i], a.state.qd[i], a.state.qdd[i]);
        let (q1, v1, a1) = (b.state.q[i], b.state.qd[i], b.state.qdd[i]);
        let p = [
            q0,
            q0 + v0 * t / 5.0,
            q0 + 2.0 * v0 * t / 5.0 + a0 * t * t / 20.0,
            q1 - 2.0 * v1 * t / 5.0 + a1 * t * t / 20.0,
            q1 - v1 * t / 5.0,
            q1,
        ];
        let inside = p.iter().all(|&x| x >= l.q_min[i] && x <= l.q_max[i]);
        let slow = p
            .windows(2)
            .all(|w| (5.0 * (w[1] - w[0]) / t).abs() <= l.qd_max[i]);
        inside && slow
    })
}

#[cfg(test)]
mod tests;
