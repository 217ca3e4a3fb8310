//! A tracking experiment (the cubic, the circle, the figure-eight) on the running daemon:
//! its `armctl sim` line's trajectory built by armd-plan from the pose the daemon holds,
//! checked against the daemon's published limits, and streamed into the daemon's
//! trajectory buffer by armd-plan's loop (as `arm-traj` streams it), the state stream
//! recorded period by period for as long as the offline run.

use super::motion::{samples, to_start, BUFFER, MOVE_S};
use super::{LiveRow, Session};
use crate::cmd::report::Outcome;
use crate::cmd::sim;
use anyhow::{anyhow, bail, Context};
use armd_client::{command, Gains};
use armd_config::Config;
use armd_core::Joints;
use armd_ipc_types::{CommandCode, Limits, State};
use armd_plan::stream::{fresh_state, Pacing, Stats, Stream};
use armd_plan::{Plan, Source};
use std::time::Duration;

/// How long the daemon may take to publish the state of a command's cycle.
const FRESH: Duration = Duration::from_secs(2);
/// Recorded beyond the offline run's length, ns: the rows are counted in the daemon's
/// cycles, as offline, and a cycle whose deadline the daemon skipped (a loaded machine)
/// takes a period of time without a state.
const SLACK_NS: u64 = 250_000_000;

/// What the experiment streams, checked before anything moves.
pub(super) struct Tracking {
    cfg: Config,
    source: Source,
    q0: [f64; 3],
    gains: Gains,
    /// The offline run's length in periods: the live CSV has as many rows.
    periods: usize,
}

impl Tracking {
    /// The experiment's `armctl sim` line as a plan on the daemon's limits, or why it is
    /// not run: armd-plan's refusal of it (the daemon would refuse it part-way), or a
    /// daemon whose limits or rate cannot be checked against.
    pub fn of(o: &Outcome, limits: Option<&Limits>) -> anyhow::Result<Result<Self, String>> {
        let Some(limits) = limits else {
            return Ok(Err(
                "the link does not carry the daemon's limits to check the \
                           trajectory against"
                    .into(),
            ));
        };
        let mut cfg = sim::config(&o.args)?;
        if limits.rate_hz != cfg.loop_.rate_hz {
            return Ok(Err(format!(
                "armd runs at {} Hz, the experiment's configuration at {} Hz",
                limits.rate_hz, cfg.loop_.rate_hz
            )));
        }
        armd_plan::check::on_daemon_limits(&mut cfg, limits);
        let source =
            sim::planned(&o.args, &cfg)?.context("a tracking experiment without a trajectory")?;
        let q0 = o.q0;
        if let Err(why) = plan_on(&source, &cfg, q0) {
            return Ok(Err(why));
        }
        let c = &cfg.controller;
        let gains = Gains {
            kp: c.kp,
            kd: c.kd,
            ki: c.ki,
        };
        Ok(Ok(Self {
            periods: o.samples.len(),
            source,
            q0: q0.into(),
            gains,
            cfg,
        }))
    }

    /// What will happen, for the prompt.
    pub fn describe(&self, title: &str, law: armd_config::ControllerKind) -> String {
        let q = self.q0;
        format!(
            "{title}: the arm moves to ({:.4}, {:.4}, {:.4}) rad in {MOVE_S} s, then controller \
             {law} with kp {:?} kd {:?} ki {:?} tracks the {} trajectory streamed through \
             armd's trajectory buffer ({:.1} s).",
            q[0],
            q[1],
            q[2],
            self.gains.kp,
            self.gains.kd,
            self.gains.ki,
            self.source.name(),
            self.periods as f64 * self.cfg.period_s()
        )
    }
}

/// The plan of `source` from `from`, or armd-plan's refusal of it as the reason the
/// report gives for skipping the experiment.
fn plan_on(source: &Source, cfg: &Config, from: Joints) -> Result<Plan, String> {
    let plan =
        armd_plan::plan(source, cfg, from).map_err(|why| format!("armd-plan refuses it: {why}"))?;
    armd_plan::check(&plan, cfg, Pacing::default().every_ns)
        .map(|()| plan)
        .map_err(|why| format!("armd-plan refuses it against the daemon's published limits: {why}"))
}

/// Runs `t` on the daemon: to its start pose with its gains, then the plan from the pose
/// the daemon holds, streamed; returns the recorded periods, the first at trajectory time 0.
pub(super) fn run(s: &Session, o: &Outcome, t: &Tracking) -> anyhow::Result<LiveRow> {
    to_start(s, t.q0, Some((o.args.controller, &t.gains)))?;
    let states = s.conn.states(BUFFER)?;
    let seq = s.send("status", command(CommandCode::GetStatus))?.seq;
    let held = fresh_state(&*states, seq, FRESH)?;
    // From the held pose, as arm-traj plans: the lead-in absorbs the hold's sag.
    let plan = match plan_on(&t.source, &t.cfg, Joints::from(held.q_des)) {
        Ok(plan) => plan,
        Err(why) => return Ok(LiveRow::Skipped(why)),
    };
    let publisher = s.conn.trajectory()?;
    let events = s.conn.events()?;
    let period_ns = t.cfg.period_ns();
    let length_ns = t.periods as u64 * period_ns;
    let plan_ns = (plan.duration() * 1e9).ceil() as u64;
    let stream = Stream {
        conn: &*s.conn,
        states: &*states,
        events: &*events,
        publisher: &*publisher,
        token: s.token,
        granted_seq: held.seq,
        plan: &plan,
        cfg: &t.cfg,
        pacing: Pacing::default(),
        stop: &s.stop,
        tail_ns: length_ns.saturating_sub(plan_ns) + SLACK_NS,
        after_seq: s.point_seq.get(),
    };
    let mut recorded: Vec<State> = Vec::with_capacity(t.periods);
    let mut stats = Stats::default();
    let streamed = stream.run(&mut stats, &mut |st, _| {
        if recorded.len() < t.periods {
            recorded.push(*st);
        }
    });
    s.point_seq.set(stats.last_seq.max(s.point_seq.get()));
    streamed.with_context(|| format!("{} (live)", o.exp.title))?;
    complete(&stats, &recorded, t.periods)?;
    Ok(LiveRow::Ran(samples(&recorded)))
}

/// The stream ran to its end and every period was recorded (the CSV has one row a period).
fn complete(stats: &Stats, recorded: &[State], periods: usize) -> anyhow::Result<()> {
    if stats.interrupted {
        return Err(anyhow!("interrupted: the arm holds where it is"));
    }
    if stats.lost > 0 {
        bail!(
            "lost {} state samples while recording: the CSV would have gaps",
            stats.lost
        );
    }
    if recorded.len() < periods {
        bail!(
            "armd published {} of the experiment's {periods} periods (more than {} ms of \
             skipped deadlines)",
            recorded.len(),
            SLACK_NS / 1_000_000
        );
    }
    Ok(())
}
