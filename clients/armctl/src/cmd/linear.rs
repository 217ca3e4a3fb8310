//! `armctl move --xyz X,Y,Z --linear`: the tip along the straight line from where it is,
//! planned here by armd-plan (a jerk-limited profile along the line, the joints through
//! inverse kinematics), checked whole against the daemon's published limits before
//! anything moves, then streamed through the daemon's trajectory buffer under control
//! and followed to its end, as arm-traj streams its paths.

use super::input_error;
use super::live::{connect, request, timeout};
use crate::cli::MoveArgs;
use anyhow::{anyhow, bail, Context};
use armd_client::{command, control, mode_text, outln};
use armd_config::Config;
use armd_core::model::Kinematics;
use armd_core::{Cartesian, Joints};
use armd_ipc_types::{CommandCode, Mode, State};
use armd_plan::line::PathLimits;
use armd_plan::stream::{fresh_state, Pacing, Stats, Stream};
use armd_plan::{PlanError, Source};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// States buffered for the stream: it reads every one.
const STATES: usize = 1024;

pub fn run(args: &MoveArgs, to: [f64; 3]) -> anyhow::Result<()> {
    let d = &args.daemon;
    let conn = connect(d)?;
    let status = request(&*conn, d, "status", command(CommandCode::GetStatus))?;
    if status.mode != Mode::Hold.code() {
        return Err(input_error(format!(
            "armd is {}: a linear move starts from rest in hold (`armctl enable`, or wait \
             for the motion under way to end)",
            mode_text(status.mode)
        )));
    }
    let limits = conn.limits(timeout(d))?.ok_or_else(|| {
        input_error("the link does not carry the daemon's limits to check the line against")
    })?;
    // The daemon's own limits and rate: the line is refused here as the daemon would.
    let mut cfg = Config::default();
    armd_plan::check::on_daemon_limits(&mut cfg, &limits);
    cfg.loop_.rate_hz = limits.rate_hz;
    let states = conn.states(STATES)?;
    let held = fresh_state(&*states, status.seq, timeout(d))?;
    let path = PathLimits::default().scaled(args.speed_scale);
    let source = Source::Line {
        to,
        limits: path,
        duration: args.duration,
    };
    let refused = |e: PlanError| input_error(format!("linear move refused: {e}"));
    let plan = armd_plan::plan(&source, &cfg, Joints::from(held.q_des)).map_err(refused)?;
    let pacing = Pacing::default();
    armd_plan::check(&plan, &cfg, pacing.every_ns).map_err(refused)?;

    let kin = Kinematics::new(cfg.model.link_length_in);
    let from = kin.fk(&Joints::from(held.q_des));
    outln!(
        "line of {:.3} in from {} to {} in {:.3} s",
        (Cartesian::from(to) - from).norm(),
        xyz(&from),
        xyz(&Cartesian::from(to)),
        plan.duration()
    )?;
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        // The first signal ends the stream (control released, the arm holds); a second
        // ends a client stuck in a request at once (exit 130).
        signal_hook::flag::register_conditional_shutdown(sig, 130, stop.clone())
            .and_then(|_| signal_hook::flag::register(sig, stop.clone()))
            .context("cannot install the Ctrl-C handler")?;
    }
    let publisher = conn.trajectory()?;
    let events = conn.events()?;
    let (token, granted_seq) =
        control::take(&*conn, timeout(d)).map_err(|e| match e.is_refusal() {
            true => input_error(e),
            false => e.into(),
        })?;
    let stream = Stream {
        conn: &*conn,
        states: &*states,
        events: &*events,
        publisher: &*publisher,
        token,
        granted_seq,
        plan: &plan,
        cfg: &cfg,
        pacing,
        stop: &stop,
        tail_ns: 0,
        after_seq: 0,
    };
    let mut stats = Stats::default();
    let mut last: Option<State> = None;
    let run = stream.run(&mut stats, &mut |s, _| last = Some(*s));
    let released = control::release(&*conn, token, timeout(d));
    run.context("the linear move stopped")?;
    released.context("cannot release control")?;
    if stats.interrupted {
        bail!("interrupted: the arm holds where it is");
    }
    let end = last.ok_or_else(|| anyhow!("armd published no state during the line"))?;
    let reached = kin.fk(&Joints::from(end.q_des));
    outln!(
        "done in {:.3} s: the desired tip is at {} ({:.1e} in from the target), the tip at {}",
        stats.reached_s,
        xyz(&reached),
        (reached - Cartesian::from(to)).norm(),
        xyz(&kin.fk(&Joints::from(end.q)))
    )?;
    Ok(())
}

fn xyz(p: &Cartesian) -> String {
    format!("({:.3}, {:.3}, {:.3})", p[0], p[1], p[2])
}
