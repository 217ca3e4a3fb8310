//! Subcommands that command the running daemon: the mode changes, move, controller and
//! gains, and the connection and request `status` uses too. A refusal by the daemon is bad
//! input (exit 2); a daemon that cannot be reached or does not answer is exit 1.

use super::input_error;
use crate::cli::{DaemonArgs, GainsArgs, MoveArgs};
use anyhow::{anyhow, bail};
use armd_client::{
    at_speed_scale, check, command, event_text, fault_names, mode_text, move_cartesian,
    move_duration_s, move_joint, outln, select_controller, set_gains, Connection, Gains, Link,
};
use armd_config::ControllerKind;
use armd_ipc_types::{Command, CommandCode, ControllerCode, EventKind, Mode, Reply};
use std::time::{Duration, Instant};

/// The iceoryx2 node name, and the name the daemon logs commands under.
const CLIENT_NAME: &str = "armctl";

/// `--remote` and its options, set once from the command line before a subcommand runs
/// (they are global flags, not in every subcommand's [`DaemonArgs`]).
#[cfg(feature = "remote")]
pub(super) static REMOTE: std::sync::OnceLock<armd_remote::RemoteArgs> = std::sync::OnceLock::new();

/// The daemon on this machine, or (`--remote`) through arm-zenoh.
pub(super) fn connect(d: &DaemonArgs) -> anyhow::Result<Box<dyn Link>> {
    #[cfg(feature = "remote")]
    if let Some(r) = REMOTE.get().filter(|r| r.remote.is_some()) {
        return Ok(armd_remote::connect_link(r, CLIENT_NAME)?);
    }
    Ok(Box::new(Connection::connect(&d.prefix, CLIENT_NAME)?))
}

pub(super) fn timeout(d: &DaemonArgs) -> Duration {
    Duration::from_millis(d.timeout_ms)
}

/// Sends `cmd`; a refusal becomes "`what` refused: <status>: <message>".
pub(super) fn request(
    conn: &dyn Link,
    d: &DaemonArgs,
    what: &str,
    cmd: Command,
) -> anyhow::Result<Reply> {
    let reply = conn.request(cmd, timeout(d))?;
    check(&reply).map_err(|r| input_error(format!("{what} refused: {r}")))?;
    Ok(reply)
}

/// enable, disable, estop, reset and hold.
pub fn simple(d: &DaemonArgs, code: CommandCode) -> anyhow::Result<()> {
    let conn = connect(d)?;
    request(&*conn, d, code.text(), command(code))?;
    outln!("ok")?;
    Ok(())
}

pub fn move_to(args: &MoveArgs) -> anyhow::Result<()> {
    let d = &args.daemon;
    // Duration 0 asks for the time-optimal move.
    let duration = args.duration.unwrap_or(0.0);
    let cmd = match (args.joint, args.xyz) {
        (Some(q), None) => move_joint(q, duration),
        (None, Some(p)) => move_cartesian(p, duration),
        _ => unreachable!("clap requires exactly one of --joint and --xyz"),
    };
    let cmd = at_speed_scale(cmd, args.speed_scale);
    let conn = connect(d)?;
    if !args.wait {
        let reply = request(&*conn, d, "move", cmd)?;
        outln!("ok: the move takes {:.3} s", move_duration_s(&reply))?;
        return Ok(());
    }
    let events = conn.events()?;
    // Events carry the daemon's cycle time: those not newer than the state published before
    // the command are history from earlier moves, not the end of this one.
    let states = conn.states(1)?;
    let before = states
        .fresh(timeout(d))
        .ok_or_else(|| anyhow!("armd published no state within {} ms", d.timeout_ms))?
        .t_ns;
    drop(states);
    let t0 = Instant::now();
    let reply = request(&*conn, d, "move", cmd)?;
    let took = move_duration_s(&reply);
    outln!("ok: the move takes {took:.3} s")?;
    let limit = Duration::from_secs_f64(took + 2.0);
    let deadline = t0 + limit;
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() {
            bail!(
                "the move did not finish within {:.1} s",
                limit.as_secs_f64()
            );
        }
        for e in events.wait(left).iter().filter(|e| e.t_ns > before) {
            match EventKind::from_code(e.kind) {
                Some(EventKind::MoveDone) => {
                    outln!("done in {:.2} s", t0.elapsed().as_secs_f64())?;
                    return Ok(());
                }
                Some(EventKind::Fault) => {
                    let raised = if e.detail != 0 { e.detail } else { e.faults };
                    bail!(
                        "the move ended in a fault: {}",
                        fault_names(raised).join(", ")
                    )
                }
                Some(EventKind::ModeChanged) if e.mode != Mode::Moving.code() => {
                    bail!(
                        "the move was interrupted: armd is now {}",
                        mode_text(e.mode)
                    )
                }
                Some(EventKind::ShuttingDown) => {
                    bail!("the move was interrupted: {}", event_text(e.kind))
                }
                _ => {}
            }
        }
    }
}

pub fn controller(d: &DaemonArgs, kind: ControllerKind) -> anyhow::Result<()> {
    let code = ControllerCode::from(kind);
    let conn = connect(d)?;
    request(&*conn, d, "controller", select_controller(code))?;
    outln!("ok")?;
    Ok(())
}

pub fn gains(args: &GainsArgs) -> anyhow::Result<()> {
    let d = &args.daemon;
    let conn = connect(d)?;
    let current = request(&*conn, d, "status", command(CommandCode::GetStatus))?;
    let g = args.gains.over(Gains::from_values(&current.gains));
    request(&*conn, d, "gains", set_gains(&g))?;
    outln!("ok")?;
    Ok(())
}
