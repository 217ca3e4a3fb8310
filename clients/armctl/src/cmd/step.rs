//! `armctl step`: a step response on the live daemon, measured as the report's Table 2.1
//! does (rise time, overshoot, steady-state error), plus the 2 % settling time.

use super::input_error;
use super::live::{connect, timeout};
use crate::cli::StepArgs;
use anyhow::{anyhow, bail};
use armd_client::{check, command, move_joint, outln, set_gains, Gains, Link, StateFeed};
use armd_core::metrics::step_metrics;
use armd_ipc_types::{CommandCode, Mode, Reply, State};
use serde_json::json;
use std::time::{Duration, Instant};

fn request(
    conn: &dyn Link,
    args: &StepArgs,
    what: &str,
    cmd: armd_ipc_types::Command,
) -> anyhow::Result<Reply> {
    let reply = conn.request(cmd, timeout(&args.daemon))?;
    check(&reply).map_err(|r| input_error(format!("{what} refused: {r}")))?;
    Ok(reply)
}

/// Waits until the daemon is back in hold (a move finished), or fails after `limit`.
/// `moved` is the cycle that accepted the move (its reply's seq): the subscription's history
/// may be a state of the cycle before, still in hold.
pub(super) fn wait_for_hold(conn: &dyn Link, moved: u64, limit: Duration) -> anyhow::Result<()> {
    let states = conn.states(1)?;
    let deadline = Instant::now() + limit;
    while Instant::now() < deadline {
        if let Some(s) = states.next(Duration::from_millis(20)) {
            if s.seq < moved {
                continue;
            }
            if s.mode == Mode::Hold.code() {
                return Ok(());
            }
            if s.mode != Mode::Moving.code() {
                bail!(
                    "the move to the start pose ended in mode {}",
                    armd_client::mode_text(s.mode)
                );
            }
        }
    }
    bail!(
        "the move to the start pose did not finish within {:.1} s",
        limit.as_secs_f64()
    )
}

/// Collects every state from sequence number `from` on for `duration`.
fn record(sub: &dyn StateFeed, from: u64, duration: Duration) -> anyhow::Result<Vec<State>> {
    let mut out = Vec::with_capacity((duration.as_secs_f64() * 1100.0) as usize);
    let deadline = Instant::now() + duration + Duration::from_millis(100);
    while Instant::now() < deadline {
        sub.drain(&mut |s| {
            if s.seq >= from {
                out.push(*s);
            }
        });
        std::thread::sleep(Duration::from_millis(5));
    }
    if out.is_empty() {
        bail!("armd published no state after the step");
    }
    Ok(out)
}

pub fn run(args: &StepArgs) -> anyhow::Result<()> {
    let conn = connect(&args.daemon)?;
    let status = request(&*conn, args, "status", command(CommandCode::GetStatus))?;
    if status.mode == Mode::Disabled.code() {
        request(&*conn, args, "enable", command(CommandCode::Enable))?;
    }
    if let Some(from) = args.from {
        let moved = request(&*conn, args, "move", move_joint(from, args.move_s))?.seq;
        wait_for_hold(&*conn, moved, Duration::from_secs_f64(args.move_s + 2.0))?;
    }
    let old = Gains::from_values(&status.gains);
    let new = args.gains.over(old);
    let changed = new != old;
    if changed {
        request(&*conn, args, "gains", set_gains(&new))?;
    }
    // Let the arm settle (and a bumpless gain change fade) before the step.
    std::thread::sleep(Duration::from_millis(500));
    let result = measure(&*conn, args, &new);
    if changed {
        request(&*conn, args, "gains", set_gains(&old))?;
    }
    result
}

fn measure(conn: &dyn Link, args: &StepArgs, gains: &Gains) -> anyhow::Result<()> {
    let j = usize::from(args.joint) - 1;
    let before = conn
        .states(1)?
        .fresh(timeout(&args.daemon))
        .ok_or_else(|| anyhow!("armd published no state"))?;
    let mut step = command(CommandCode::Step);
    step.values[0] = f64::from(args.joint);
    step.values[1] = args.size;
    // Subscribed before the step is sent: over the network a subscription declared after
    // the reply would miss the response's first samples.
    let sub = conn.states(1024)?;
    let reply = request(conn, args, "step", step)?;
    let states = record(&*sub, reply.seq, Duration::from_secs_f64(args.duration))?;
    if let Some(bad) = states.iter().find(|s| s.mode != Mode::Hold.code()) {
        bail!(
            "the arm left hold during the step: armd is {} ({}); try other gains",
            armd_client::mode_text(bad.mode),
            armd_client::fault_names(bad.faults).join(", ")
        );
    }
    let t0 = states[0].t_ns;
    let t: Vec<f64> = states.iter().map(|s| (s.t_ns - t0) as f64 * 1e-9).collect();
    let y: Vec<f64> = states.iter().map(|s| s.q[j]).collect();
    let y0 = before.q_des[j];
    let m = step_metrics(j + 1, &t, &y, y0, y0 + args.size);
    if args.json {
        let mut v = json!(m);
        v["size_rad"] = json!(args.size);
        (v["kp"], v["kd"], v["ki"]) = (json!(gains.kp[j]), json!(gains.kd[j]), json!(gains.ki[j]));
        outln!("{v}")?;
        return Ok(());
    }
    let cell =
        |v: Option<f64>, scale: f64| v.map_or("-".to_string(), |v| format!("{:.2}", v * scale));
    outln!(
        "joint {} step {:+.3} rad from {:.3} rad",
        args.joint,
        args.size,
        y0
    )?;
    outln!(
        "{:>6} {:>6} {:>6} {:>10} {:>13} {:>20} {:>14}",
        "Kp",
        "Kd",
        "Ki",
        "rise (s)",
        "overshoot (%)",
        "steady-state err (%)",
        "settling (s)"
    )?;
    outln!(
        "{:>6} {:>6} {:>6} {:>10} {:>13} {:>20} {:>14}",
        gains.kp[j],
        gains.kd[j],
        gains.ki[j],
        cell(m.rise_time_s, 1.0),
        cell(m.overshoot_pct, 1.0),
        cell(m.steady_state_error_pct, 1.0),
        cell(m.settling_time_s, 1.0),
    )?;
    Ok(())
}
