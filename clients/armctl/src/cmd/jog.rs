//! `armctl jog`: moves a joint at a speed, or the tip at a velocity, while it runs. It takes
//! control, sends a `jog` every 50 ms (the keep-alive: the daemon stops the arm by itself
//! when none comes for `daemon.jog_timeout_ms`), and on Ctrl-C, SIGTERM, a closed terminal
//! (SIGHUP, or end of input on a terminal's stdin) or `--for` elapsing stops sending and
//! asks the daemon to hold at once (so the stop starts now, not after the lapse), waits
//! for Hold, releases control and prints where the arm stopped.

use super::input_error;
use super::live::{connect, timeout};
use crate::cli::JogArgs;
use anyhow::{anyhow, bail, Context};
use armd_client::{check, command, control, jog, mode_text, outln, Link, StateFeed};
use armd_core::model::Kinematics;
use armd_core::{Cartesian, Joints};
use armd_ipc_types::{Command, CommandCode, Mode, State};
use serde_json::json;
use std::io::IsTerminal;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// How often the keep-alive goes: half the daemon's default timeout (100 ms).
const KEEP_ALIVE: Duration = Duration::from_millis(50);
/// A keep-alive later than this after the previous one finds the arm stopped by the daemon
/// (its default timeout): armctl ends rather than start it again unasked.
const LAPSE: Duration = Duration::from_millis(100);
/// How long the stop may take to reach Hold.
const STOP_LIMIT: Duration = Duration::from_secs(10);

/// Why the jog ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum End {
    Signal,
    Elapsed,
    Lapsed,
}

impl End {
    fn text(self) -> &'static str {
        match self {
            End::Signal => "interrupted",
            End::Elapsed => "time up",
            End::Lapsed => "keep-alive late: the daemon stopped the arm",
        }
    }
}

fn stop_flag() -> anyhow::Result<Arc<AtomicBool>> {
    use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [SIGINT, SIGTERM, SIGHUP] {
        // A second signal ends armctl at once (exit 130); the daemon's lapse stops the arm.
        signal_hook::flag::register_conditional_shutdown(sig, 130, stop.clone())
            .and_then(|_| signal_hook::flag::register(sig, stop.clone()))
            .context("cannot install the signal handlers")?;
    }
    // On a terminal, end of input (Ctrl-D) stops too; a pipe or /dev/null (scripts) does not.
    if std::io::stdin().is_terminal() {
        let flag = stop.clone();
        std::thread::spawn(move || {
            let mut sink = Vec::new();
            let _ = std::io::Read::read_to_end(&mut std::io::stdin(), &mut sink);
            flag.store(true, Ordering::Relaxed);
        });
    }
    Ok(stop)
}

/// Turns what was asked into joint velocities at the commanded pose `q`.
struct Velocity {
    joint: Option<(usize, f64)>,
    tip: Option<Cartesian>,
    /// The motion speed limit per joint, rad/s, when the daemon published its limits.
    top: Option<Joints>,
    kin: Kinematics,
}

impl Velocity {
    fn at(&self, q: &Joints) -> anyhow::Result<Joints> {
        if let Some((j, speed)) = self.joint {
            let mut v = Joints::zeros();
            v[j] = speed;
            return Ok(v);
        }
        let tip = self.tip.expect("clap requires --joint or --xyz");
        let (v, _) = self
            .kin
            .joint_rates(q, &tip, &Cartesian::zeros())
            .map_err(|_| {
                anyhow!("the arm is at a singular pose: no joint speeds give that tip velocity")
            })?;
        // Near a singularity the joint speeds grow without bound: slow the tip down along
        // the same direction rather than have the daemon refuse the jog.
        let over = self.top.map_or(1.0, |top| {
            (0..3).map(|i| v[i].abs() / top[i]).fold(1.0, f64::max)
        });
        Ok(v / over)
    }
}

pub fn run(args: &JogArgs) -> anyhow::Result<()> {
    let d = &args.daemon;
    let stop = stop_flag()?;
    let conn = connect(d)?;
    let top = conn
        .limits(timeout(d))?
        .map(|l| Joints::from(l.qd_max_rad_s) * l.plan_speed_fraction * args.speed_scale.min(1.0));
    let want = Velocity {
        joint: args
            .joint
            .zip(args.speed)
            .map(|(j, s)| (usize::from(j) - 1, s)),
        tip: args.xyz.map(Cartesian::from),
        top,
        kin: Kinematics::default(),
    };
    let states = conn.states(1)?;
    let (token, _) = control::take(&*conn, timeout(d)).map_err(|e| match e.is_refusal() {
        true => input_error(e),
        false => e.into(),
    })?;
    let jogged = jog_until_end(&*conn, &*states, args, token, &want, &stop);
    // Whatever ended it, the arm is brought to rest and control given back.
    let stopped = hold_and_wait(&*conn, &*states, d, token);
    let released = control::release(&*conn, token, timeout(d));
    let end = jogged?;
    let last = stopped?;
    released?;
    report(args, end, &last)
}

/// Sends the keep-alives until the jog should end; returns why.
fn jog_until_end(
    conn: &dyn Link,
    states: &dyn StateFeed,
    args: &JogArgs,
    token: u64,
    want: &Velocity,
    stop: &AtomicBool,
) -> anyhow::Result<End> {
    let d = &args.daemon;
    let started = Instant::now();
    let until = args.for_s.map(|s| started + Duration::from_secs_f64(s));
    let mut last_sent: Option<Instant> = None;
    loop {
        if stop.load(Ordering::Relaxed) {
            return Ok(End::Signal);
        }
        if until.is_some_and(|u| Instant::now() >= u) {
            return Ok(End::Elapsed);
        }
        if last_sent.is_some_and(|t| t.elapsed() >= LAPSE) {
            return Ok(End::Lapsed);
        }
        let s = states
            .fresh(timeout(d))
            .ok_or_else(|| anyhow!("armd published no state within {} ms", d.timeout_ms))?;
        let v = want.at(&Joints::from(s.q_des))?;
        let cmd = Command {
            token,
            ..jog(v.into(), args.speed_scale)
        };
        let reply = conn.request(cmd, timeout(d))?;
        check(&reply).map_err(|r| input_error(format!("jog refused: {r}")))?;
        last_sent = Some(Instant::now());
        let next = last_sent.unwrap() + KEEP_ALIVE;
        // Short naps, so that a signal is acted on within a few ms.
        while Instant::now() < next && !stop.load(Ordering::Relaxed) {
            std::thread::sleep(Duration::from_millis(2));
        }
    }
}

/// Asks the daemon to hold (a jerk-limited stop from the state commanded now) and waits
/// until it does; returns the first state in Hold.
fn hold_and_wait(
    conn: &dyn Link,
    states: &dyn StateFeed,
    d: &crate::cli::DaemonArgs,
    token: u64,
) -> anyhow::Result<State> {
    let hold = Command {
        token,
        ..command(CommandCode::Hold)
    };
    let reply = conn.request(hold, timeout(d))?;
    check(&reply).map_err(|r| input_error(format!("hold refused: {r}")))?;
    let deadline = Instant::now() + STOP_LIMIT;
    while Instant::now() < deadline {
        let Some(s) = states.next(Duration::from_millis(50)) else {
            continue;
        };
        if s.seq < reply.seq {
            continue;
        }
        match Mode::from_code(s.mode) {
            Some(Mode::Hold) => return Ok(s),
            Some(Mode::Moving) => {}
            _ => bail!("the jog ended with armd {}", mode_text(s.mode)),
        }
    }
    bail!(
        "the arm did not come to rest within {} s",
        STOP_LIMIT.as_secs()
    )
}

fn report(args: &JogArgs, end: End, s: &State) -> anyhow::Result<()> {
    if args.json {
        outln!(
            "{}",
            json!({"stopped": end.text(), "q": s.q_des, "tip_in": s.tip_in, "seq": s.seq})
        )?;
        return Ok(());
    }
    let [a, b, c] = s.q_des;
    let [x, y, z] = s.tip_in;
    outln!(
        "stopped ({}) at q = {a:.4}, {b:.4}, {c:.4} rad, tip {x:.3}, {y:.3}, {z:.3} in",
        end.text()
    )?;
    Ok(())
}
