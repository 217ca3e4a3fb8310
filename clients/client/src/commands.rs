//! Building commands and reading replies, states and events into words.

use armd_ipc_types::{
    fault, text_str, Command, CommandCode, ControllerCode, EventKind, Mode, Reply, ReplyStatus,
};

/// A command with no arguments (the protocol version is the client's; the connection fills
/// in pid and name when sending).
pub fn command(code: CommandCode) -> Command {
    Command {
        code: code.code(),
        ..Command::default()
    }
}

/// `cmd` with its leading `values` set from `values` (the rest unchanged).
///
/// # Panics
/// If `values` has more than 9 elements.
pub fn with_values(mut cmd: Command, values: &[f64]) -> Command {
    cmd.values[..values.len()].copy_from_slice(values);
    cmd
}

/// Move the joints to `q` (rad) in `duration_s` (0: the time-optimal move within the
/// daemon's motion limits). The reply's `token` is the move's duration, ns.
pub fn move_joint(q: [f64; 3], duration_s: f64) -> Command {
    with_values(
        command(CommandCode::MoveJoint),
        &[q[0], q[1], q[2], duration_s],
    )
}

/// Move the tip to `p` (inches) in `duration_s` (0: time-optimal), joint-interpolated.
pub fn move_cartesian(p: [f64; 3], duration_s: f64) -> Command {
    with_values(
        command(CommandCode::MoveCartesian),
        &[p[0], p[1], p[2], duration_s],
    )
}

/// A move command at `speed_scale` (0, 1] of the motion limits: speed × s, acceleration ×
/// s², jerk × s³, the same path in 1/s the time.
pub fn at_speed_scale(mut move_cmd: Command, speed_scale: f64) -> Command {
    move_cmd.values[4] = speed_scale;
    move_cmd
}

/// The duration of a move the daemon accepted, s (its reply's `token`).
pub fn move_duration_s(reply: &Reply) -> f64 {
    reply.token as f64 * 1e-9
}

/// `jog`: move at joint velocity `v` (rad/s) with the ramps' limits scaled by
/// `speed_scale` (0 for 1); send it again at least every `daemon.jog_timeout_ms` (the
/// keep-alive), or the daemon stops the arm.
pub fn jog(v: [f64; 3], speed_scale: f64) -> Command {
    with_values(command(CommandCode::Jog), &[v[0], v[1], v[2], speed_scale])
}

/// `select-controller`: the control law the daemon runs from the next cycle.
pub fn select_controller(controller: ControllerCode) -> Command {
    Command {
        arg: controller.code(),
        ..command(CommandCode::SelectController)
    }
}

/// `set-gains`: Kp, Kd, Ki per joint for the running law.
pub fn set_gains(gains: &Gains) -> Command {
    with_values(command(CommandCode::SetGains), &gains.to_values())
}

/// `take-control`: the reply's token makes this client the holder of the arm.
pub fn take_control() -> Command {
    command(CommandCode::TakeControl)
}

/// `release-control` by the holder of `token`.
pub fn release_control(token: u64) -> Command {
    Command {
        token,
        ..command(CommandCode::ReleaseControl)
    }
}

/// Per-joint gains, in the order `SetGains` and `Reply::gains` carry them (the wire's
/// layout, defined in ipc-types).
pub use armd_ipc_types::Gains;

/// A command the daemon refused; the state is unchanged.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{}", refusal_text(&self.status, &self.message))]
pub struct Refused {
    /// The status code's text (see [`ReplyStatus::text`]).
    pub status: String,
    /// [`ReplyStatus`] code.
    pub code: u32,
    /// The daemon's explanation.
    pub message: String,
}

/// The status, then the daemon's words (which add to the status, never repeat it).
fn refusal_text(status: &str, message: &str) -> String {
    if message.is_empty() {
        status.to_string()
    } else {
        format!("{status}: {message}")
    }
}

/// `Ok(reply)` when its status is `ok`, else the refusal.
pub fn check(reply: &Reply) -> Result<&Reply, Refused> {
    if reply.status == ReplyStatus::Ok.code() {
        return Ok(reply);
    }
    let mut message = text_str(&reply.message).into_owned();
    if reply.status == ReplyStatus::ControlHeld.code() && reply.holder_pid != 0 {
        // The refusal names who holds the arm, so the operator knows what to stop.
        message = format!(
            "{message}; held by {} (pid {})",
            text_str(&reply.holder_name),
            reply.holder_pid
        );
    }
    if reply.token != 0 {
        // Only a move refused as shorter than the optimum carries a value: the optimum, ns.
        let optimum = reply.token as f64 * 1e-9;
        message = format!("{message}: the time-optimal move takes {optimum:.3} s");
    }
    Err(Refused {
        status: status_text(reply.status),
        code: reply.status,
        message,
    })
}

/// The name of a code, or the raw number for a code newer than this client.
fn code_text(name: Option<&'static str>, what: &str, code: u32) -> String {
    name.map_or_else(|| format!("{what} {code}"), str::to_string)
}

/// The name of a mode code.
pub fn mode_text(code: u32) -> String {
    code_text(Mode::from_code(code).map(Mode::text), "mode", code)
}

/// The name of a controller code.
pub fn controller_text(code: u32) -> String {
    code_text(
        ControllerCode::from_code(code).map(ControllerCode::text),
        "controller",
        code,
    )
}

/// The name of a reply status code.
pub fn status_text(code: u32) -> String {
    code_text(
        ReplyStatus::from_code(code).map(ReplyStatus::text),
        "status",
        code,
    )
}

/// The name of a command code.
pub fn command_text(code: u32) -> String {
    code_text(
        CommandCode::from_code(code).map(CommandCode::text),
        "command",
        code,
    )
}

/// The name of an event code.
pub fn event_text(code: u32) -> String {
    code_text(
        EventKind::from_code(code).map(EventKind::text),
        "event",
        code,
    )
}

/// Names of the fault bits, in the order of [`fault_names`] (ipc-types' table).
pub const FAULT_NAMES: [(u32, &str); 6] = fault::NAMES;

/// The names of the set fault bits (`bit N` for bits this client does not know).
pub fn fault_names(bits: u32) -> Vec<String> {
    let known = FAULT_NAMES.iter().fold(0, |acc, (b, _)| acc | b);
    let mut out: Vec<String> = FAULT_NAMES
        .iter()
        .filter(|(b, _)| bits & b != 0)
        .map(|(_, n)| n.to_string())
        .collect();
    out.extend(
        (0..32)
            .filter(|i| bits & !known & (1 << i) != 0)
            .map(|i| format!("bit {i}")),
    );
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use armd_ipc_types::text;

    #[test]
    fn builders_place_arguments_where_the_daemon_reads_them() {
        let c = move_joint([0.1, 0.2, 0.3], 2.0);
        assert_eq!(c.code, CommandCode::MoveJoint.code());
        assert_eq!(&c.values[..4], &[0.1, 0.2, 0.3, 2.0]);
        assert_eq!(
            select_controller(ControllerCode::Ctc).arg,
            ControllerCode::Ctc.code()
        );
        let g = Gains {
            kp: [1.0, 2.0, 3.0],
            kd: [4.0, 5.0, 6.0],
            ki: [7.0, 8.0, 9.0],
        };
        let c = set_gains(&g);
        assert_eq!(c.values, [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]);
        assert_eq!(Gains::from_values(&c.values), g);
        assert_eq!(release_control(42).token, 42);
        let c = jog([0.1, -0.2, 0.3], 0.5);
        assert_eq!(c.code, CommandCode::Jog.code());
        assert_eq!(&c.values[..5], &[0.1, -0.2, 0.3, 0.5, 0.0]);
    }

    #[test]
    fn check_turns_a_refusal_into_status_and_message() {
        let mut r = Reply::default();
        assert!(check(&r).is_ok());
        r.status = ReplyStatus::WrongMode.code();
        r.message = text("already enabled");
        assert_eq!(
            check(&r).unwrap_err().to_string(),
            "not allowed in this mode: already enabled"
        );
        r.message = [0; 96];
        r.status = 77;
        assert_eq!(check(&r).unwrap_err().to_string(), "status 77");
    }

    #[test]
    fn faults_are_named_and_unknown_bits_kept() {
        assert!(fault_names(0).is_empty());
        assert_eq!(
            fault_names(fault::LINK | fault::ESTOP | (1 << 20)),
            ["link", "estop", "bit 20"]
        );
        assert_eq!(mode_text(Mode::EStopped.code()), "e-stopped");
        assert_eq!(mode_text(99), "mode 99");
    }
}
