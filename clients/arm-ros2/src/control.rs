//! What the node asks of the daemon: the Trigger services' commands, and trajectories
//! (armd_plan::ros's `Sender`: control taken with the first one and kept until a stop;
//! the commands carry its token meanwhile, as the daemon requires of the holder).

use crate::msgs::{JointTrajectory, TriggerResponse};
use armd_client::{check, command, command_text, mode_text, Connection};
use armd_ipc_types::{text_str, CommandCode, Limits, Reply, State};
use armd_plan::ros::{Refusal, Sender, Sent};
use std::time::Duration;

const READ_ONLY: &str = "arm-ros2 runs read-only: start it with --allow-commands";

pub struct Control<'a> {
    conn: &'a Connection,
    timeout: Duration,
    allowed: bool,
    sender: Sender<'a>,
}

impl<'a> Control<'a> {
    pub fn new(conn: &'a Connection, timeout: Duration, allowed: bool, limits: Limits) -> Self {
        Self {
            conn,
            timeout,
            allowed,
            sender: Sender::new(conn, timeout, limits),
        }
    }

    /// The daemon's answer to `code` as a Trigger response; refused without
    /// `--allow-commands` unless `always` (the e-stop).
    pub fn command(&self, code: CommandCode, always: bool) -> TriggerResponse {
        if !(always || self.allowed) {
            return refusal(READ_ONLY);
        }
        let mut cmd = command(code);
        cmd.token = self.sender.token().unwrap_or(0);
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

    /// Sends `msg`'s points (armd_plan::ros's rules), or why nothing was sent.
    pub fn trajectory(
        &mut self,
        msg: &JointTrajectory,
        now: &State,
        offset_ns: i128,
    ) -> Result<Sent, Refusal> {
        if !self.allowed {
            return Err(Refusal::Goal(READ_ONLY.into()));
        }
        self.sender.send(msg, now, offset_ns)
    }

    /// Brings the arm to rest by the daemon's own stop and holds (control given back);
    /// read-only, the node never holds control, so there is nothing to stop.
    pub fn stop(&mut self) -> Result<(), String> {
        if !self.allowed {
            return Err(READ_ONLY.into());
        }
        self.sender.stop();
        Ok(())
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
