//! `armctl status`: the daemon's reply to get-status, its latest state, diagnostics and
//! limits, as text or one JSON object.

use super::live::{connect, request, timeout};
use super::timing::{
    link_detail_text, link_json, link_text, trajectory_json, trajectory_text, LoopTiming,
};
use crate::cli::DaemonArgs;
use anyhow::anyhow;
use armd_client::{command, controller_text, fault_names, mode_text, outln, Gains};
use armd_ipc_types::{flag, text_str, CommandCode, Diagnostics, Limits, Reply, State};
use serde_json::json;

/// What `status` shows, gathered before anything is printed.
struct Status {
    reply: Reply,
    /// The latest state sample.
    s: State,
    /// The latest diagnostics, if any arrived within the timeout.
    diag: Option<Diagnostics>,
    timing: Option<LoopTiming>,
    limits: Option<Limits>,
    gains: Gains,
    /// The holder's name and pid.
    holder: Option<(String, u32)>,
    faults: Vec<String>,
}

pub fn run(d: &DaemonArgs, as_json: bool) -> anyhow::Result<()> {
    let st = fetch(d)?;
    if as_json {
        outln!("{}", json(&st))?;
        return Ok(());
    }
    print_identity(&st)?;
    print_state(&st, d.timeout_ms)?;
    if let Some(dg) = &st.diag {
        print_diagnostics(&st.s, dg)?;
    }
    if let Some(l) = &st.limits {
        print_limits(l)?;
    }
    Ok(())
}

fn fetch(d: &DaemonArgs) -> anyhow::Result<Status> {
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
    let limits = conn.limits(timeout(d))?;
    Ok(Status {
        timing: diag.as_ref().map(LoopTiming::of),
        gains: Gains::from_values(&reply.gains),
        holder: (reply.holder_pid != 0)
            .then(|| (text_str(&reply.holder_name).into_owned(), reply.holder_pid)),
        faults: fault_names(reply.faults),
        reply,
        s,
        diag,
        limits,
    })
}

fn json(st: &Status) -> serde_json::Value {
    let (reply, s, diag, gains) = (&st.reply, &st.s, &st.diag, &st.gains);
    let control = st
        .holder
        .as_ref()
        .map(|(name, pid)| json!({ "name": name, "pid": pid }));
    json!({
        "mode": mode_text(reply.mode),
        "controller": controller_text(reply.controller),
        "faults": st.faults,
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
        "timing": st.timing.as_ref().map(LoopTiming::json),
        "cycles": diag.map(|d| d.cycles),
        "trajectory": diag.as_ref().map(trajectory_json),
        "link_up": s.flags & flag::LINK_DOWN == 0,
        "link": diag.as_ref().map(|d| link_json(&d.link, &d.link_detail)),
        "ipc": diag.as_ref().map(ipc_json),
        "limits": st.limits.as_ref().map(limits_json),
    })
}

/// Three values, signed, for angles, torques and positions.
fn v(a: [f64; 3]) -> String {
    format!("{:+.6} {:+.6} {:+.6}", a[0], a[1], a[2])
}

/// Three values as given, for gains and limits.
fn g(a: [f64; 3]) -> String {
    format!("{} {} {}", a[0], a[1], a[2])
}

/// Mode, controller, faults, who holds control and the gains.
fn print_identity(st: &Status) -> anyhow::Result<()> {
    let faults = if st.faults.is_empty() {
        "none".to_string()
    } else {
        st.faults.join(", ")
    };
    let control = st
        .holder
        .as_ref()
        .map_or("none".to_string(), |(name, pid)| {
            format!("{name} (pid {pid})")
        });
    let gains = &st.gains;
    outln!("mode        {}", mode_text(st.reply.mode))?;
    outln!("controller  {}", controller_text(st.reply.controller))?;
    outln!("faults      {faults}")?;
    outln!("control     {control}")?;
    outln!(
        "gains       kp {}  kd {}  ki {}",
        g(gains.kp),
        g(gains.kd),
        g(gains.ki)
    )?;
    Ok(())
}

/// The state sample: the arm, the loop's timing and the trajectory buffer.
fn print_state(st: &Status, timeout_ms: u64) -> anyhow::Result<()> {
    let s = &st.s;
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
    match (&st.timing, &st.diag) {
        (Some(t), Some(dg)) => {
            outln!("timing      over {} cycles:", dg.cycles)?;
            for line in t.lines() {
                outln!("              {line}")?;
            }
        }
        _ => outln!("timing      no diagnostics within {timeout_ms} ms")?,
    }
    outln!("setpoints   {} rejected", s.setpoints_rejected)?;
    outln!(
        "trajectory  {} of {} points buffered, last seq taken {}",
        s.traj_buffered,
        s.traj_capacity,
        s.traj_seq
    )?;
    Ok(())
}

/// The buffered points, the serial link and the shared-memory counters.
fn print_diagnostics(s: &State, dg: &Diagnostics) -> anyhow::Result<()> {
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
    Ok(())
}

fn print_limits(l: &Limits) -> anyhow::Result<()> {
    outln!(
        "limits      q {} .. {} rad; qd {} rad/s; tau {} N·m; tip box {} .. {} in",
        g(l.q_min_rad),
        g(l.q_max_rad),
        g(l.qd_max_rad_s),
        g(l.tau_max_nm),
        g(l.safe_min_in),
        g(l.safe_max_in)
    )?;
    Ok(())
}

/// The limits the daemon runs with, named as in the configuration.
fn limits_json(l: &Limits) -> serde_json::Value {
    json!({
        "q_min_rad": l.q_min_rad,
        "q_max_rad": l.q_max_rad,
        "qd_max_rad_s": l.qd_max_rad_s,
        "plan_speed_fraction": l.plan_speed_fraction,
        "qdd_max_rad_s2": l.qdd_max_rad_s2,
        "qddd_max_rad_s3": l.qddd_max_rad_s3,
        "jog_timeout_ms": l.jog_timeout_ms,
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
