//! Taking and giving up control of the arm, for every client that commands it as the one
//! holder (arm-traj's stream, `armctl report --live`): one wording of a refusal.

use crate::{check, release_control, take_control, Link, Refused, RequestError};
use armd_ipc_types::{text_str, ReplyStatus};
use std::time::Duration;

/// Why control was not taken or given up.
#[derive(Debug, thiserror::Error)]
pub enum ControlError {
    /// Another client holds the arm: named, so the operator knows what to stop.
    #[error("control is held by {name} (pid {pid}): wait for it to finish, or stop it")]
    Held {
        /// The holder's name.
        name: String,
        /// The holder's process id.
        pid: u32,
    },
    /// The daemon refused the command.
    #[error("{what} refused: {refused}")]
    Refused {
        /// The command.
        what: &'static str,
        /// The daemon's refusal.
        #[source]
        refused: Refused,
    },
    /// The request failed.
    #[error(transparent)]
    Request(#[from] RequestError),
}

impl ControlError {
    /// Whether the daemon said no (bad input for the caller), rather than not answering.
    pub fn is_refusal(&self) -> bool {
        !matches!(self, ControlError::Request(_))
    }
}

/// Takes control. Returns the token and the cycle that granted it.
pub fn take(conn: &dyn Link, timeout: Duration) -> Result<(u64, u64), ControlError> {
    let reply = conn.request(take_control(), timeout)?;
    if reply.status == ReplyStatus::ControlHeld.code() {
        return Err(ControlError::Held {
            name: text_str(&reply.holder_name).into_owned(),
            pid: reply.holder_pid,
        });
    }
    check(&reply).map_err(|refused| ControlError::Refused {
        what: "take-control",
        refused,
    })?;
    Ok((reply.token, reply.seq))
}

/// Gives control up; the daemon then holds the last setpoint's pose.
pub fn release(conn: &dyn Link, token: u64, timeout: Duration) -> Result<(), ControlError> {
    let reply = conn.request(release_control(token), timeout)?;
    check(&reply).map_err(|refused| ControlError::Refused {
        what: "release-control",
        refused,
    })?;
    Ok(())
}
