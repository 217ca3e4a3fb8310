//! One experiment on the running daemon: to its start pose by a move (`armctl move`'s
//! command), its controller and gains set, then the step (the daemon's `step` command on
//! each joint, as `armctl step` sends it) or the torque off (disable), with the state
//! stream recorded period by period as arm-logger records it.

use super::Session;
use crate::cli::TrajKind;
use crate::cmd::report::Outcome;
use crate::cmd::{sim, step::wait_for_hold};
use anyhow::{anyhow, bail};
use armd_client::{
    command, fault_names, mode_text, move_joint, select_controller, set_gains, Gains, StateFeed,
};
use armd_config::ControllerKind;
use armd_core::control::ControlOutput;
use armd_core::sim::Sample;
use armd_core::traj::Setpoint;
use armd_core::Joints;
use armd_ipc_types::{CommandCode, ControllerCode, Mode, State};
use std::time::{Duration, Instant};

/// The move to the start pose, s: slow enough for any start of the report (3.1 rad on
/// joint 2 from hanging to upright peaks at 1.6 rad/s, far under the speed limits).
pub(super) const MOVE_S: f64 = 3.0;
/// Rest at the start pose before the experiment: the move's end, and a bumpless gain
/// change (`controller.bumpless_s`), fade.
const SETTLE: Duration = Duration::from_millis(500);
/// Beyond the experiment's own length, how long the daemon may take to publish it.
const SLACK: Duration = Duration::from_secs(5);
/// States the subscriber keeps unread: 4 s at 1 kHz, far more than one drain's gap.
pub(super) const BUFFER: usize = 4096;

/// What to do on the daemon.
pub(super) enum Action {
    /// Disable: the torque off, the arm under gravity and friction.
    Natural,
    /// Every joint's hold by `size`, rad.
    Step(f64),
}

pub(super) struct Plan {
    q0: [f64; 3],
    law: ControllerKind,
    gains: Gains,
    action: Action,
    /// Periods to record, counted in the daemon's cycles (not wall-clock time).
    periods: usize,
}

impl Plan {
    /// The experiment's `armctl sim` line as commands: its configuration's gains, start
    /// pose and duration.
    pub fn of(o: &Outcome) -> anyhow::Result<Self> {
        let cfg = sim::config(&o.args)?;
        let c = &cfg.controller;
        let action = match o.args.traj {
            TrajKind::Hold if o.args.controller == ControllerKind::Off => Action::Natural,
            TrajKind::Step => Action::Step(o.args.step),
            other => bail!("{}: {other:?} is not run live", o.exp.title),
        };
        let duration = o.args.duration.unwrap_or(0.0);
        Ok(Self {
            q0: o.q0.into(),
            law: o.args.controller,
            gains: Gains {
                kp: c.kp,
                kd: c.kd,
                ki: c.ki,
            },
            action,
            periods: (duration / cfg.period_s()).round() as usize,
        })
    }

    /// What will happen, for the prompt and the log.
    pub fn describe(&self, title: &str) -> String {
        let q = self.q0;
        let start = format!(
            "{title}: the arm moves to ({:.4}, {:.4}, {:.4}) rad in {MOVE_S} s",
            q[0], q[1], q[2]
        );
        match self.action {
            Action::Natural => format!(
                "{start}, then armd is DISABLED (torque off): the arm DROPS under gravity and \
                 swings freely for {} periods, then is enabled again where it came to rest.",
                self.periods
            ),
            Action::Step(size) => format!(
                "{start}, then controller {} with kp {:?} kd {:?} ki {:?} steps every joint \
                 by {size} rad.",
                self.law, self.gains.kp, self.gains.kd, self.gains.ki
            ),
        }
    }
}

/// Runs `plan` and returns its recorded periods, the first at the experiment's start.
pub(super) fn run(s: &Session, plan: &Plan) -> anyhow::Result<Vec<Sample>> {
    let law = match plan.action {
        Action::Step(_) => Some((plan.law, &plan.gains)),
        Action::Natural => None,
    };
    to_start(s, plan.q0, law)?;
    // Subscribed before the first command, so its cycle is in the buffer.
    let sub = s.conn.states(BUFFER)?;
    let states = match plan.action {
        Action::Natural => {
            let from = s.send("disable", command(CommandCode::Disable))?.seq;
            let states = record(s, &*sub, from, plan.periods);
            s.send("enable", command(CommandCode::Enable))?;
            states?
        }
        Action::Step(size) => {
            let mut from = None;
            for joint in 1..=3 {
                let mut step = command(CommandCode::Step);
                step.values[0] = f64::from(joint);
                step.values[1] = size;
                let seq = s.send("step", step)?.seq;
                from.get_or_insert(seq);
            }
            let states = record(s, &*sub, from.unwrap_or(0), plan.periods)?;
            held(&states)?;
            states
        }
    };
    Ok(samples(&states))
}

/// The daemon enabled and idle, `law` (the controller and gains) set, then a move to `q0`
/// and a rest there, so that the experiment starts at rest with its gains faded in.
pub(super) fn to_start(
    s: &Session,
    q0: [f64; 3],
    law: Option<(ControllerKind, &Gains)>,
) -> anyhow::Result<()> {
    s.interrupted()?;
    ready(s)?;
    if let Some((kind, gains)) = law {
        s.send("controller", select_controller(ControllerCode::from(kind)))?;
        s.send("gains", set_gains(gains))?;
    }
    let moved = s.send("move", move_joint(q0, MOVE_S))?.seq;
    wait_for_hold(&*s.conn, moved, Duration::from_secs_f64(MOVE_S + 2.0))?;
    std::thread::sleep(SETTLE);
    s.interrupted()
}

/// Enabled and idle: a disabled daemon is enabled (its hold is where the arm is); a
/// faulted or e-stopped one is the operator's to reset, so the report stops there.
fn ready(s: &Session) -> anyhow::Result<()> {
    let status = s.send("status", command(CommandCode::GetStatus))?;
    match Mode::from_code(status.mode) {
        Some(Mode::Hold) => Ok(()),
        Some(Mode::Disabled) => s.send("enable", command(CommandCode::Enable)).map(drop),
        _ => bail!(
            "armd is {} (faults: {}): the report does not reset it; run `armctl reset` and \
             `armctl enable`, then the report again",
            mode_text(status.mode),
            fault_names(status.faults).join(", ")
        ),
    }
}

/// The `periods` states from cycle `from` on, in order; a lost sample is an error, since
/// the CSV has one row per period.
fn record(
    s: &Session,
    sub: &dyn StateFeed,
    from: u64,
    periods: usize,
) -> anyhow::Result<Vec<State>> {
    let mut out: Vec<State> = Vec::with_capacity(periods);
    let deadline = Instant::now() + Duration::from_millis(periods as u64) + SLACK;
    while out.len() < periods {
        s.interrupted()?;
        if Instant::now() > deadline {
            bail!(
                "armd published {} of the experiment's {periods} periods within its length \
                 plus {} s (stalled?)",
                out.len(),
                SLACK.as_secs()
            );
        }
        let mut gap = None;
        sub.drain(&mut |st| {
            let next = out.last().map_or(from, |p| p.seq + 1);
            if st.seq < next || out.len() >= periods {
                return;
            }
            if st.seq > next {
                gap.get_or_insert(st.seq - next);
            }
            out.push(*st);
        });
        if let Some(n) = gap {
            bail!("lost {n} state samples while recording: the CSV would have gaps");
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    Ok(out)
}

/// A step is measured in hold: anything else (a fault on the soft limits) ends the report.
fn held(states: &[State]) -> anyhow::Result<()> {
    match states.iter().find(|st| st.mode != Mode::Hold.code()) {
        None => Ok(()),
        Some(bad) => Err(anyhow!(
            "the arm left hold during the step: armd is {} ({}); the report stops here",
            mode_text(bad.mode),
            fault_names(bad.faults).join(", ")
        )),
    }
}

/// The states as the offline samples are: time from the first, what the controller saw and
/// commanded, the desired state (the same CSV columns, the same metrics).
pub(super) fn samples(states: &[State]) -> Vec<Sample> {
    let t0 = states.first().map_or(0, |s| s.t_ns);
    states
        .iter()
        .map(|s| Sample {
            t_s: (s.t_ns - t0) as f64 * 1e-9,
            q: Joints::from(s.q),
            q_meas: Joints::from(s.q),
            out: ControlOutput {
                qd_est: Joints::from(s.qd),
                tau: Joints::from(s.tau),
                saturated: [false; 3],
            },
            des: Setpoint {
                q: Joints::from(s.q_des),
                qd: Joints::from(s.qd_des),
                qdd: Joints::from(s.qdd_des),
            },
        })
        .collect()
}
