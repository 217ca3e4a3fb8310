//! What the node asks of the daemon: the Trigger services' commands, and trajectories
//! (control taken on the first one, kept until the node exits; its commands then carry
//! the token, as the daemon requires of the holder).

use crate::msgs::{JointTrajectory, TriggerResponse};
use crate::traj;
use armd_client::{check, command, command_text, mode_text, Connection, TrajectoryPublisher};
use armd_client::{release_control, take_control};
use armd_ipc_types::{text_str, CommandCode, Limits, Reply, State, TrajectoryPoint};
use std::time::Duration;

const READ_ONLY: &str = "arm-ros2 runs read-only: start it with --allow-commands";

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

    /// Sends `msg`'s points (the first replacing whatever runs); what was sent, or why not.
    /// The daemon's own checks come after: a refused point shows in `State.traj_rejected`
    /// and `armctl status`.
    pub fn trajectory(
        &mut self,
        msg: &JointTrajectory,
        now: &State,
        offset_ns: i128,
    ) -> Result<String, String> {
        if !self.allowed {
            return Err(READ_ONLY.into());
        }
        let plan = traj::plan(msg, now, offset_ns, &self.limits)?;
        let token = self.token()?;
        let points = match &self.points {
            Some(p) => p,
            None => self.points.insert(
                self.conn
                    .trajectory_publisher()
                    .map_err(|e| e.to_string())?,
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
            points.send(point).map_err(|e| e.to_string())?;
        }
        let end = plan.last().map_or(0, |p| p.t_ns.saturating_sub(now.t_ns));
        Ok(format!(
            "{} points sent, replacing what ran, ending {:.3} s from now",
            plan.len(),
            end as f64 * 1e-9
        ))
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
