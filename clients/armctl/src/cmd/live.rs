//! Subcommands that command the running daemon: status, the mode changes, move, controller
//! and gains. A refusal by the daemon is bad input (exit 2); a daemon that cannot be
//! reached or does not answer is exit 1.

use super::input_error;
use super::timing::{
    link_detail_text, link_json, link_text, trajectory_json, trajectory_text, LoopTiming,
};
use crate::cli::{DaemonArgs, GainsArgs, MoveArgs};
use anyhow::{anyhow, bail};
use armd_client::{
    check, command, controller_text, event_text, fault_names, mode_text, move_cartesian,
    move_joint, outln, select_controller, set_gains, Connection, Gains, Link,
};
use armd_config::ControllerKind;
use armd_ipc_types::{
    flag, text_str, Command, CommandCode, ControllerCode, Diagnostics, EventKind, Limits, Mode,
    Reply,
};
use serde_json::json;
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
fn request(conn: &dyn Link, d: &DaemonArgs, what: &str, cmd: Command) -> anyhow::Result<Reply> {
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

pub fn status(d: &DaemonArgs, as_json: bool) -> anyhow::Result<()> {
    let conn = connect(d)?;
    // Subscribed first, so the daemon's last samples are on their way while the command
    // is (diagnostics have history 1: the latest arrives on connection).
    let states = conn.states(1)?;
    let diagnostics = conn.diagnostics()?;
    let reply = request(&*conn, d, "status", command(CommandCode::GetStatus))?;
    let s = states.fresh(timeout(d)).ok_or_else(|| {
        anyhow!(
            "armd answered but published no state within {} ms",
            d.timeout_ms
        )
    })?;
    let diag = diagnostics
        .latest()
        .or_else(|| diagnostics.next(timeout(d)));
    let timing = diag.as_ref().map(LoopTiming::of);
    let limits = conn.limits(timeout(d))?;
    let gains = Gains::from_values(&reply.gains);
    let holder = (reply.holder_pid != 0)
        .then(|| (text_str(&reply.holder_name).into_owned(), reply.holder_pid));
    let faults = fault_names(reply.faults);
    if as_json {
        let control = holder.map(|(name, pid)| json!({ "name": name, "pid": pid }));
        outln!(
            "{}",
            json!({
                "mode": mode_text(reply.mode),
                "controller": controller_text(reply.controller),
                "faults": faults,
                "control": control,
                "gains": { "kp": gains.kp, "kd": gains.kd, "ki": gains.ki },
                "seq": s.seq,
                "q": s.q,
                "q_des": s.q_des,
                "tau": s.tau,
                "tip_in": s.tip_in,
                "wake_latency_ns": s.wake_latency_ns,
                "cycle_ns": s.cycle_ns,
                "cycle_cpu_ns": s.cycle_cpu_ns,
                "overruns": s.overruns,
                "setpoints_rejected": s.setpoints_rejected,
                "traj_seq": s.traj_seq,
                "traj_buffered": s.traj_buffered,
                "traj_capacity": s.traj_capacity,
                "traj_rejected": s.traj_rejected,
                "timing": timing.as_ref().map(LoopTiming::json),
                "cycles": diag.map(|d| d.cycles),
                "trajectory": diag.as_ref().map(trajectory_json),
                "link_up": s.flags & flag::LINK_DOWN == 0,
                "link": diag.as_ref().map(|d| link_json(&d.link, &d.link_detail)),
                "ipc": diag.as_ref().map(ipc_json),
                "limits": limits.as_ref().map(limits_json),
            })
        )?;
        return Ok(());
    }
    let faults = if faults.is_empty() {
        "none".to_string()
    } else {
        faults.join(", ")
    };
    let control = holder.map_or("none".to_string(), |(name, pid)| {
        format!("{name} (pid {pid})")
    });
    let v = |a: [f64; 3]| format!("{:+.6} {:+.6} {:+.6}", a[0], a[1], a[2]);
    let g = |a: [f64; 3]| format!("{} {} {}", a[0], a[1], a[2]);
    outln!("mode        {}", mode_text(reply.mode))?;
    outln!("controller  {}", controller_text(reply.controller))?;
    outln!("faults      {faults}")?;
    outln!("control     {control}")?;
    outln!(
        "gains       kp {}  kd {}  ki {}",
        g(gains.kp),
        g(gains.kd),
        g(gains.ki)
    )?;
    outln!("q           {} rad", v(s.q))?;
    outln!("q_des       {} rad", v(s.q_des))?;
    outln!("tau         {} N·m", v(s.tau))?;
    outln!("tip         {} in", v(s.tip_in))?;
    outln!(
        "loop        latency {:.1} µs, cycle {:.1} µs wall, {:.1} µs CPU, overruns {}",
        s.wake_latency_ns as f64 / 1e3,
        s.cycle_ns as f64 / 1e3,
        f64::from(s.cycle_cpu_ns) / 1e3,
        s.overruns
    )?;
    match (&timing, &diag) {
        (Some(t), Some(dg)) => {
            outln!("timing      over {} cycles:", dg.cycles)?;
            for line in t.lines() {
                outln!("              {line}")?;
            }
        }
        _ => outln!("timing      no diagnostics within {} ms", d.timeout_ms)?,
    }
    outln!("setpoints   {} rejected", s.setpoints_rejected)?;
    outln!(
        "trajectory  {} of {} points buffered, last seq taken {}",
        s.traj_buffered,
        s.traj_capacity,
        s.traj_seq
    )?;
    if let Some(dg) = &diag {
        outln!("points      {}", trajectory_text(dg))?;
        // Always shown: all 0 on the simulated plant, which has no serial link.
        let up = if s.flags & flag::LINK_DOWN == 0 {
            "up"
        } else {
            "DOWN (reconnecting)"
        };
        outln!("link        {up}; {}", link_text(&dg.link))?;
        outln!("            {}", link_detail_text(&dg.link_detail))?;
        outln!(
            "ipc         commands {} ok, {} refused; setpoint queue full in {} cycles; \
             {} samples unpublished, {} events dropped",
            dg.commands_ok,
            dg.commands_refused,
            dg.setpoint_queue_full,
            dg.publish_failed,
            dg.events_dropped
        )?;
    }
    if let Some(l) = &limits {
        outln!(
            "limits      q {} .. {} rad; qd {} rad/s; tau {} N·m; tip box {} .. {} in",
            g(l.q_min_rad),
            g(l.q_max_rad),
            g(l.qd_max_rad_s),
            g(l.tau_max_nm),
            g(l.safe_min_in),
            g(l.safe_max_in)
        )?;
    }
    Ok(())
}

/// The limits the daemon runs with, named as in the configuration.
fn limits_json(l: &Limits) -> serde_json::Value {
    json!({
        "q_min_rad": l.q_min_rad,
        "q_max_rad": l.q_max_rad,
        "qd_max_rad_s": l.qd_max_rad_s,
        "qdd_stop_rad_s2": l.qdd_stop_rad_s2,
        "tau_max_nm": l.tau_max_nm,
        "safe_min_in": l.safe_min_in,
        "safe_max_in": l.safe_max_in,
        "joint_limit_margin_rad": l.joint_limit_margin_rad,
        "max_setpoint_jump_rad": l.max_setpoint_jump_rad,
        "max_step_rad": l.max_step_rad,
        "max_move_s": l.max_move_s,
        "setpoint_timeout_ms": l.setpoint_timeout_ms,
        "rate_hz": l.rate_hz,
    })
}

/// What the daemon could not pass on over shared memory, and its command counts.
fn ipc_json(d: &Diagnostics) -> serde_json::Value {
    json!({
        "commands_ok": d.commands_ok,
        "commands_refused": d.commands_refused,
        "setpoint_queue_full": d.setpoint_queue_full,
        "publish_failed": d.publish_failed,
        "events_dropped": d.events_dropped,
    })
}

pub fn move_to(args: &MoveArgs) -> anyhow::Result<()> {
    let d = &args.daemon;
    let cmd = match (args.joint, args.xyz) {
        (Some(q), None) => move_joint(q, args.duration),
        (None, Some(p)) => move_cartesian(p, args.duration),
        _ => unreachable!("clap requires exactly one of --joint and --xyz"),
    };
    let conn = connect(d)?;
    if !args.wait {
        request(&*conn, d, "move", cmd)?;
        outln!("ok")?;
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
    request(&*conn, d, "move", cmd)?;
    outln!("ok")?;
    let limit = Duration::from_secs_f64(args.duration + 2.0);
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
