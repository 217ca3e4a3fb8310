//! Sends a planned trajectory into the daemon's buffer: control taken with the first one
//! and kept (the points carry its token) until a stop gives it back.

use crate::ros::msgs::JointTrajectory;
use crate::ros::plan::{self, Refusal};
use armd_client::TrajectoryPublisher;
use armd_client::{
    check, mode_text, release_control, take_control, Connection, Refused, RequestError,
};
use armd_ipc_types::{Limits, Mode, State, TrajectoryPoint};
use std::time::Duration;

/// Why control could not be taken for a trajectory (told to the ROS client as a goal refusal).
#[derive(Debug, thiserror::Error)]
enum TakeError {
    /// The request went unanswered or could not be sent.
    #[error(transparent)]
    Request(#[from] RequestError),
    /// The daemon refused it (another client holds control, the arm is not enabled, …).
    #[error("take-control: {0}")]
    Refused(#[source] Refused),
}

/// What a trajectory sent: how many points, and when it ends (daemon time).
#[derive(Debug, Clone, Copy)]
pub struct Sent {
    /// Points sent.
    pub points: usize,
    /// When the last one is due, daemon time, ns.
    pub end_ns: u64,
}

/// Sends planned trajectories into one daemon's buffer, holding control between them.
pub struct Sender<'a> {
    conn: &'a Connection,
    timeout: Duration,
    limits: Limits,
    token: Option<u64>,
    seq: u64,
    points: Option<TrajectoryPublisher>,
}

impl<'a> Sender<'a> {
    /// A sender on `conn`, checking plans by `limits` (the daemon's published ones).
    pub fn new(conn: &'a Connection, timeout: Duration, limits: Limits) -> Self {
        Self {
            conn,
            timeout,
            limits,
            token: None,
            seq: 0,
            points: None,
        }
    }

    /// The control token while this sender holds control.
    pub fn token(&self) -> Option<u64> {
        self.token
    }

    /// Sends `msg`'s points, the first replacing whatever runs, after the daemon's own
    /// checks of the whole path; what was sent, or why nothing was. The daemon checks again
    /// as it takes them: a refused point shows in `State.traj_rejected` and `armctl status`.
    pub fn send(
        &mut self,
        msg: &JointTrajectory,
        now: &State,
        offset_ns: i128,
    ) -> Result<Sent, Refusal> {
        if now.mode != Mode::Hold as u32 && now.mode != Mode::Tracking as u32 {
            return Err(Refusal::Goal(format!(
                "armd is {}: a trajectory needs it enabled and holding or tracking (enable \
                 it; reset it after a fault or e-stop)",
                mode_text(now.mode)
            )));
        }
        let plan = plan::plan(msg, now, offset_ns)?;
        plan::check(&plan, now, &self.limits)?;
        let token = self.take().map_err(|e| Refusal::Goal(e.to_string()))?;
        let goal = |e: String| Refusal::Goal(e);
        let points = match &self.points {
            Some(p) => p,
            None => self.points.insert(
                self.conn
                    .trajectory_publisher()
                    .map_err(|e| goal(e.to_string()))?,
            ),
        };
        for p in &plan {
            self.seq += 1;
            let point = TrajectoryPoint {
                token,
                seq: self.seq,
                t_ns: p.t_ns,
                q: p.q,
                qd: p.qd,
                qdd: p.qdd,
                flags: p.flags,
                reserved: 0,
            };
            points.send(point).map_err(|e| goal(e.to_string()))?;
        }
        Ok(Sent {
            points: plan.len(),
            end_ns: plan[plan.len() - 1].t_ns,
        })
    }

    /// Control of the arm, taken once.
    fn take(&mut self) -> Result<u64, TakeError> {
        if let Some(t) = self.token {
            return Ok(t);
        }
        let reply = self.conn.request(take_control(), self.timeout)?;
        let r = check(&reply).map_err(TakeError::Refused)?;
        self.token = Some(r.token);
        Ok(r.token)
    }

    /// Brings the arm to rest from the state commanded now, as the daemon stops a
    /// trajectory whose holder lets go (jerk-limited within `limits.qdd_max_rad_s2`, on the soft limits
    /// at the furthest), by giving control back; the next trajectory takes it again and
    /// may take over the stop under way.
    pub fn stop(&mut self) {
        if let Some(t) = self.token.take() {
            let _ = self.conn.request(release_control(t), self.timeout);
        }
    }
}
