//! What the node asks of the daemon: the Trigger services' commands, and trajectories
//! (control taken on the first one, kept until the node exits; its commands then carry
//! the token, as the daemon requires of the holder).

use crate::msgs::{JointTrajectory, TriggerResponse};
use crate::traj::{self, Refusal};
use armd_client::{check, command, command_text, mode_text, Connection, TrajectoryPublisher};
use armd_client::{release_control, take_control};
use armd_ipc_types::{text_str, CommandCode, Limits, Mode, Reply, State, TrajectoryPoint};
use std::time::Duration;

const READ_ONLY: &str = "arm-ros2 runs read-only: start it with --allow-commands";

/// What a trajectory sent: how many points, and when it ends (daemon time).
#[derive(Debug, Clone, Copy)]
pub struct Sent {
    pub points: usize,
    pub end_ns: u64,
}

pub struct Control<'a> {
    conn: &'a Connection,
    timeout: Duration,
    allowed: bool,
    limits: Limits,
    token: Option<u64>,
    seq: u64,
    points: Option<TrajectoryPublisher>,
}

impl<'a> Control<'a> {
    pub fn new(conn: &'a Connection, timeout: Duration, allowed: bool, limits: Limits) -> Self {
        Self {
            conn,
            timeout,
            allowed,
            limits,
            token: None,
            seq: 0,
            points: None,
        }
    }

    /// The daemon's answer to `code` as a Trigger response; refused without
    /// `--allow-commands` unless `always` (the e-stop).
    pub fn command(&self, code: CommandCode, always: bool) -> TriggerResponse {
        if !(always || self.allowed) {
            return refusal(READ_ONLY);
        }
        let mut cmd = command(code);
        cmd.token = self.token.unwrap_or(0);
        match self.conn.request(cmd, self.timeout) {
            Ok(reply) => match check(&reply) {
                Ok(r) => TriggerResponse {
                    success: true,
                    message: done_text(code, r),
                },
                Err(refused) => refusal(&refused.to_string()),
            },
            Err(e) => refusal(&e.to_string()),
        }
    }

    /// Sends `msg`'s points, the first replacing whatever runs, after the daemon's own
    /// checks of the whole path; what was sent, or why nothing was. The daemon checks again
    /// as it takes them: a refused point shows in `State.traj_rejected` and `armctl status`.
    pub fn trajectory(
        &mut self,
        msg: &JointTrajectory,
        now: &State,
        offset_ns: i128,
    ) -> Result<Sent, Refusal> {
        if !self.allowed {
            return Err(Refusal::Goal(READ_ONLY.into()));
        }
        if now.mode != Mode::Hold as u32 && now.mode != Mode::Tracking as u32 {
            return Err(Refusal::Goal(format!(
                "armd is {}: a trajectory needs it enabled and holding or tracking (~/enable, \
                 ~/reset after a fault or e-stop)",
                mode_text(now.mode)
            )));
        }
        let plan = traj::plan(msg, now, offset_ns)?;
        traj::check(&plan, now, &self.limits)?;
        let token = self.token().map_err(Refusal::Goal)?;
        let points = match &self.points {
            Some(p) => p,
            None => self.points.insert(
                self.conn
                    .trajectory_publisher()
                    .map_err(|e| Refusal::Goal(e.to_string()))?,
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
            points
                .send(point)
                .map_err(|e| Refusal::Goal(e.to_string()))?;
        }
        let last = plan[plan.len() - 1];
        Ok(Sent {
            points: plan.len(),
            end_ns: last.t_ns,
        })
    }

    /// Brings the arm to rest from the state commanded now, as the daemon stops a
    /// trajectory whose holder lets go (within `limits.qdd_stop_rad_s2`, on the soft limits
    /// at the furthest), by giving control back; the next trajectory takes it again.
    pub fn stop(&mut self) -> Result<(), String> {
        if !self.allowed {
            return Err(READ_ONLY.into());
        }
        self.release();
        Ok(())
    }

    /// Control of the arm, taken once.
    fn token(&mut self) -> Result<u64, String> {
        if let Some(t) = self.token {
            return Ok(t);
        }
        let reply = self
            .conn
            .request(take_control(), self.timeout)
            .map_err(|e| e.to_string())?;
        let r = check(&reply).map_err(|e| format!("take-control: {e}"))?;
        self.token = Some(r.token);
        Ok(r.token)
    }

    /// Gives control back (the arm holds where it is).
    pub fn release(&mut self) {
        if let Some(t) = self.token.take() {
            let _ = self.conn.request(release_control(t), self.timeout);
        }
    }
}

/// What an accepted command did: the daemon's words, else the command and the new mode.
fn done_text(code: CommandCode, r: &Reply) -> String {
    let said = text_str(&r.message);
    if said.is_empty() {
        format!(
            "{}: done, mode {}",
            command_text(code as u32),
            mode_text(r.mode)
        )
    } else {
        said.into_owned()
    }
}

fn refusal(message: &str) -> TriggerResponse {
    TriggerResponse {
        success: false,
        message: message.to_string(),
    }
}
