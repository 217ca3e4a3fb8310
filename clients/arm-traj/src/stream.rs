//! The daemon side: readiness, control, and the trajectory sent ahead into the daemon's
//! buffer, followed in its state stream.

use crate::report::Run;
use crate::{input_error, CLIENT_NAME};
use anyhow::{anyhow, bail, Context};
use armd_client::{
    check, command, fault_names, mode_text, Connection, EventFeed, Link, PointSink, StateFeed,
};
use armd_config::Config;
use armd_core::model::Kinematics;
use armd_core::traj::Setpoint;
use armd_core::Joints;
use armd_ipc_types::{
    flag, point_flag, CommandCode, EventKind, Mode, PointRejection, Reply, State, TrajectoryPoint,
};
use armd_plan::Plan;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// Sleep between two rounds of sending points and reading state: the default period. The
/// buffer's look-ahead, not this client's punctuality, keeps the arm on its path.
const WAKE: Duration = Duration::from_millis(1);
/// No state for this long ends the run: the daemon stalled or exited.
const SILENCE: Duration = Duration::from_millis(500);
/// Trajectory time 0 is this far after the newest state when control was granted, so that
/// the first points are still in the future when the daemon reads them even if this client
/// is descheduled for a couple of the ~100 ms stalls a loaded VM has.
const START_AHEAD_NS: u64 = 250_000_000;
/// Points sent but not yet taken by the daemon, at most: the daemon's subscriber holds 1024
/// (services.rs) and takes 256 a cycle.
const MAX_IN_FLIGHT: u64 = 512;
/// The daemon must be tracking this long after the trajectory started.
const START_GRACE_NS: u64 = 100_000_000;
/// Progress and live error are redrawn at this interval.
const REDRAW: Duration = Duration::from_millis(100);

/// Connects and checks that the daemon can take a stream: enabled and idle (hold), or
/// tracking (another client's stream, which `take-control` then refuses by name). With
/// `enable`, a disabled daemon is enabled first. Returns the `get-status` reply and the
/// current state.
pub fn ready(
    conn: &dyn Link,
    states: &dyn StateFeed,
    cfg: &Config,
    enable: bool,
    timeout: Duration,
) -> anyhow::Result<(Reply, State)> {
    let mut status = request(conn, CommandCode::GetStatus, timeout)?;
    check_rate(
        states,
        cfg,
        fresh_state(states, status.seq, timeout)?,
        timeout,
    )?;
    match Mode::from_code(status.mode) {
        Some(Mode::Hold | Mode::Tracking) => {}
        Some(Mode::Disabled) if enable => {
            request(conn, CommandCode::Enable, timeout)?;
            status = request(conn, CommandCode::GetStatus, timeout)?;
        }
        Some(Mode::Disabled) => {
            return Err(input_error(
                "armd is disabled: run `armctl enable` first (or pass --enable)",
            ))
        }
        Some(Mode::Moving) => {
            return Err(input_error(
                "armd is executing a move: wait for it to finish (or run `armctl hold`)",
            ))
        }
        Some(Mode::Faulted | Mode::EStopped) => {
            return Err(input_error(format!(
                "armd is {} (faults: {}): run `armctl reset` and `armctl enable` first",
                mode_text(status.mode),
                fault_names(status.faults).join(", ")
            )))
        }
        None => bail!("armd is in an unknown mode ({})", status.mode),
    }
    let state = fresh_state(states, status.seq, timeout)?;
    Ok((status, state))
}

/// Refuses a daemon whose period is not the configuration's (the plan is checked and
/// streamed at the configuration's rate): two consecutive cycles, with no deadline skipped
/// between them, are one period apart.
fn check_rate(
    states: &dyn StateFeed,
    cfg: &Config,
    mut prev: State,
    timeout: Duration,
) -> anyhow::Result<()> {
    let period_ns = cfg.period_ns();
    let deadline = Instant::now() + timeout;
    while Instant::now() < deadline {
        let Some(s) = states.next(deadline.saturating_duration_since(Instant::now())) else {
            break;
        };
        if s.seq == prev.seq + 1 && s.overruns == prev.overruns {
            let got = s.t_ns.saturating_sub(prev.t_ns);
            if got != period_ns {
                return Err(input_error(format!(
                    "armd runs with a period of {got} ns, but loop.rate_hz = {} of the \
                     configuration means {period_ns} ns: pass armd's configuration with --config",
                    cfg.loop_.rate_hz
                )));
            }
            return Ok(());
        }
        prev = s;
    }
    bail!(
        "armd published no two consecutive states within {} ms (stalled?)",
        timeout.as_millis()
    )
}

/// The newest state from cycle `seq` on (so it reflects the reply's cycle).
pub fn fresh_state(states: &dyn StateFeed, seq: u64, timeout: Duration) -> anyhow::Result<State> {
    let deadline = Instant::now() + timeout;
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        match states.fresh(left) {
            Some(s) if s.seq >= seq => return Ok(s),
            Some(_) if !left.is_zero() => {}
            _ => bail!(
                "armd published no state within {} ms (stalled?)",
                timeout.as_millis()
            ),
        }
    }
}

fn request(conn: &dyn Link, code: CommandCode, timeout: Duration) -> anyhow::Result<Reply> {
    let reply = conn.request(command(code), timeout)?;
    check(&reply).map_err(|r| input_error(format!("{} refused: {r}", code.text())))?;
    Ok(reply)
}

/// Takes control; a refusal names the holder (exit 2). Returns the token and the cycle that
/// granted it.
pub fn take(conn: &dyn Link, timeout: Duration) -> anyhow::Result<(u64, u64)> {
    armd_client::control::take(conn, timeout).map_err(|e| match e.is_refusal() {
        true => input_error(e),
        false => e.into(),
    })
}

/// Gives control up; the daemon then holds the last setpoint's pose.
pub fn release(conn: &dyn Link, token: u64, timeout: Duration) -> anyhow::Result<()> {
    Ok(armd_client::control::release(conn, token, timeout)?)
}

/// Everything the sending loop needs.
pub struct Stream<'a> {
    pub conn: &'a dyn Link,
    pub states: &'a dyn StateFeed,
    pub events: &'a dyn EventFeed,
    pub publisher: &'a dyn PointSink,
    pub token: u64,
    /// The cycle that granted control: the trajectory starts from a state at least this new.
    pub granted_seq: u64,
    pub plan: &'a Plan,
    pub cfg: &'a Config,
    pub pacing: Pacing,
    pub stop: &'a AtomicBool,
    pub progress: bool,
}

/// How points are spaced and how far ahead of the arm they are sent.
#[derive(Debug, Clone, Copy)]
pub struct Pacing {
    /// Spacing of the points, ns.
    pub every_ns: u64,
    /// Points are sent until the newest is this far ahead of the daemon's clock, ns.
    pub lookahead_ns: u64,
}

/// Where the sending stands.
struct Sent {
    /// Seq of the newest point sent (points are numbered from 1).
    seq: u64,
    /// Index of the next point of the plan to send.
    next: u64,
}

impl Stream<'_> {
    /// Sends the plan into the daemon's trajectory buffer ahead of time and follows its
    /// execution in the state stream. Returns when the last point has been reached, on
    /// Ctrl-C, or on a failure; the caller releases control in every case.
    pub fn run(&self) -> Run {
        let mut run = Run::new(self.plan, Kinematics::new(self.cfg.model.link_length_in));
        let live = Live::default();
        // The bar is drawn by a thread of its own, so a slow terminal never delays a point.
        let result = std::thread::scope(|scope| {
            if self.progress {
                let bar = self.progress_bar();
                let (live, lead_s, duration_s) = (&live, self.plan.lead_s, self.plan.duration());
                scope.spawn(move || live.draw_until_done(&bar, lead_s, duration_s));
            }
            let result = self.follow(&mut run, &live);
            live.done.store(true, Ordering::Relaxed);
            result
        });
        run.failure = result.err();
        run
    }

    fn progress_bar(&self) -> ProgressBar {
        let len = (self.plan.duration() * 1e3).ceil() as u64;
        let bar = ProgressBar::with_draw_target(Some(len), ProgressDrawTarget::stderr());
        let style = ProgressStyle::with_template("{prefix:>8} [{bar:32}] {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> ");
        bar.set_style(style);
        bar.set_prefix(self.plan.name);
        bar
    }

    /// Points of the plan: `0..=last_index`, the last one at the plan's end.
    fn last_index(&self) -> u64 {
        (self.plan.duration() * 1e9 / self.pacing.every_ns as f64).ceil() as u64
    }

    fn follow(&self, run: &mut Run, live: &Live) -> anyhow::Result<()> {
        let first = fresh_state(self.states, self.granted_seq, SILENCE)?;
        // The plan starts at the pose held before control was taken, which the daemon
        // joins from the held pose: it must not have moved meanwhile.
        let moved = (Joints::from(first.q_des) - self.plan.traj.sample(0.0)?.q).amax();
        if moved > 0.5 * self.cfg.daemon.max_setpoint_jump_rad {
            bail!("the held pose moved by {moved:.4} rad while arm-traj was starting: try again");
        }
        // Trajectory time 0, in daemon time: far enough ahead that the first points are
        // still in the future when the daemon reads them, even after a stall of this client.
        let t0_ns = first.t_ns + START_AHEAD_NS;
        let last = self.last_index();
        let end_ns = t0_ns + last * self.pacing.every_ns;
        let (rejected0, overruns0) = (first.traj_rejected, first.overruns);
        let mut newest = first;
        let mut sent = Sent { seq: 0, next: 0 };
        let mut tracking = false;
        let mut last_rx = Instant::now();
        loop {
            if self.stop.load(Ordering::Relaxed) {
                run.interrupted = true;
                return Ok(());
            }
            self.top_up(&newest, t0_ns, &mut sent, run)?;
            self.read_events(run)?;
            let mut bad: Option<anyhow::Error> = None;
            let received = self.states.drain(&mut |s| {
                if bad.is_some() {
                    return;
                }
                if s.seq <= newest.seq {
                    bad = Some(anyhow!(
                        "armd's cycle counter went back from {} to {} (the daemon restarted?)",
                        newest.seq,
                        s.seq
                    ));
                    return;
                }
                run.lost += s.seq - newest.seq - 1;
                if s.t_ns >= t0_ns && s.t_ns <= end_ns {
                    run.add(s, (s.t_ns - t0_ns) as f64 * 1e-9);
                    if sent.next <= last {
                        // Until the last point is sent: after that the look-ahead shrinks
                        // to nothing by design.
                        let newest_ns = t0_ns + sent.next.saturating_sub(1) * self.pacing.every_ns;
                        run.note_lookahead(s, newest_ns);
                    }
                }
                if let Err(e) = watch_mode(s, t0_ns, end_ns, &mut tracking) {
                    bad = Some(e);
                }
                newest = *s;
            });
            run.rejected = newest.traj_rejected.saturating_sub(rejected0);
            run.overruns = newest.overruns.saturating_sub(overruns0);
            if let Some(e) = bad {
                return Err(self.explain(e, run));
            }
            if run.rejected > 0 {
                bail!(
                    "armd refused {} trajectory point(s){}; the arm holds where the accepted \
                     points end",
                    run.rejected,
                    run.rejection.map_or(String::new(), |w| format!(" ({w})"))
                );
            }
            if received == 0 {
                if last_rx.elapsed() >= SILENCE {
                    if !self.states.has_publisher() {
                        bail!(
                            "armd on {} stopped publishing state (it has exited?)",
                            self.conn.place()
                        );
                    }
                    bail!(
                        "no state from armd for {} ms (stalled?)",
                        SILENCE.as_millis()
                    );
                }
            } else {
                last_rx = Instant::now();
                live.update(&newest, t0_ns);
            }
            if tracking && newest.mode == Mode::Hold.code() && newest.t_ns >= end_ns {
                return Ok(());
            }
            // The buffer carries the arm: waking at the loop rate is plenty, and costs a
            // machine with a CPU quota nothing like polling faster would.
            std::thread::sleep(WAKE);
        }
    }

    /// Sends the points due within the look-ahead, as far as the daemon's queue and
    /// buffer have room (points in flight are those sent but not yet in `State.traj_seq`).
    fn top_up(&self, s: &State, t0_ns: u64, sent: &mut Sent, run: &mut Run) -> anyhow::Result<()> {
        let last = self.last_index();
        let horizon = s.t_ns + self.pacing.lookahead_ns;
        while sent.next <= last {
            let in_flight = sent.seq.saturating_sub(s.traj_seq);
            let room = u64::from(s.traj_capacity).saturating_sub(u64::from(s.traj_buffered));
            let t_ns = t0_ns + sent.next * self.pacing.every_ns;
            if t_ns > horizon || in_flight >= MAX_IN_FLIGHT || in_flight >= room {
                break;
            }
            let t = (sent.next * self.pacing.every_ns) as f64 * 1e-9;
            let mut sp = self
                .plan
                .traj
                .sample(t.min(self.plan.duration()))
                .with_context(|| format!("the trajectory failed at t = {t:.3} s"))?;
            let mut flags = 0;
            if sent.next == last && sp.qd.amax() < 1e-6 && sp.qdd.amax() < 1e-4 {
                // The end at rest exactly: the daemon then holds it (and says so).
                sp = Setpoint::rest(sp.q);
                flags = point_flag::LAST;
            }
            sent.seq += 1;
            self.publisher.send(TrajectoryPoint {
                token: self.token,
                seq: sent.seq,
                t_ns,
                q: sp.q.into(),
                qd: sp.qd.into(),
                qdd: sp.qdd.into(),
                flags,
                reserved: 0,
            })?;
            run.points += 1;
            sent.next += 1;
        }
        Ok(())
    }

    /// Takes the daemon's events: the reason of a refused point, a buffer that ran dry.
    fn read_events(&self, run: &mut Run) -> anyhow::Result<()> {
        for e in self.events.wait(Duration::ZERO) {
            match EventKind::from_code(e.kind) {
                Some(EventKind::PointRejected) => {
                    run.rejection = PointRejection::from_code(e.detail).map(|w| w.text());
                }
                Some(EventKind::TrajectoryUnderrun) => run.underruns += 1,
                _ => {}
            }
        }
        Ok(())
    }

    /// A failure while following, with the underrun behind it when there was one.
    fn explain(&self, e: anyhow::Error, run: &mut Run) -> anyhow::Error {
        let _ = self.read_events(run);
        if run.underruns == 0 {
            return e;
        }
        anyhow!(
            "the trajectory buffer ran dry at t = {:.3} s: arm-traj was descheduled for longer \
             than its look-ahead of {:.3} s (--lookahead-s); armd brought the arm to rest \
             along the path and holds it, no fault",
            run.reached_s,
            self.pacing.lookahead_ns as f64 * 1e-9
        )
    }
}

/// The newest trajectory time and tracking error, for the progress bar's thread.
#[derive(Default)]
struct Live {
    t_us: AtomicU64,
    /// f64 bits of |FK(q_des) − FK(q)|, inches.
    error_in: AtomicU64,
    done: AtomicBool,
}

impl Live {
    fn update(&self, s: &State, t0_ns: u64) {
        let d: f64 = (0..3)
            .map(|i| (s.tip_des_in[i] - s.tip_in[i]).powi(2))
            .sum::<f64>()
            .sqrt();
        self.t_us
            .store(s.t_ns.saturating_sub(t0_ns) / 1000, Ordering::Relaxed);
        self.error_in.store(d.to_bits(), Ordering::Relaxed);
    }

    fn draw_until_done(&self, bar: &ProgressBar, lead_s: f64, duration_s: f64) {
        while !self.done.load(Ordering::Relaxed) {
            std::thread::sleep(REDRAW);
            let t = self.t_us.load(Ordering::Relaxed) as f64 * 1e-6;
            let d = f64::from_bits(self.error_in.load(Ordering::Relaxed));
            let phase = if t < lead_s { " lead-in" } else { "" };
            bar.set_position((t * 1e3) as u64);
            bar.set_message(format!(
                "{t:6.2} / {duration_s:.2} s{phase}  error {d:.4} in"
            ));
        }
        bar.finish_and_clear();
    }
}

/// Fails when the daemon is not following the trajectory: faulted, e-stopped, disabled,
/// back in hold before the end (another client's command, or the buffer ran dry), or
/// moving; and when it has not started tracking by the time the trajectory starts.
fn watch_mode(s: &State, t0_ns: u64, end_ns: u64, tracking: &mut bool) -> anyhow::Result<()> {
    let mode = Mode::from_code(s.mode);
    match mode {
        Some(Mode::Tracking) => *tracking = true,
        Some(Mode::Faulted | Mode::EStopped) => {
            let overran = if s.flags & flag::OVERRAN != 0 {
                ", after skipped deadlines"
            } else {
                ""
            };
            bail!(
                "armd is {} (faults: {}): the trajectory stopped (that cycle: q = [{:.4}, \
                 {:.4}, {:.4}] rad, estimated speeds [{:.3}, {:.3}, {:.3}] rad/s{overran})",
                mode_text(s.mode),
                fault_names(s.faults).join(", "),
                s.q[0],
                s.q[1],
                s.q[2],
                s.qd[0],
                s.qd[1],
                s.qd[2],
            )
        }
        Some(Mode::Hold) if *tracking && s.t_ns >= end_ns => {}
        Some(Mode::Hold) if !*tracking && s.t_ns < t0_ns + START_GRACE_NS => {}
        Some(Mode::Hold) if !*tracking => bail!(
            "armd did not follow arm-traj's trajectory ({} points refused since the daemon \
             started; `armctl status` and its diagnostics say why)",
            s.traj_rejected
        ),
        _ => bail!(
            "armd left tracking: it is now {} (another client's command?)",
            mode_text(s.mode)
        ),
    }
    Ok(())
}

/// The daemon on this machine, or (`--remote`) through arm-zenoh; [`CLIENT_NAME`] is the
/// name it registers under (the holder name others see).
pub fn connect(cli: &crate::cli::Cli) -> anyhow::Result<Box<dyn Link>> {
    #[cfg(feature = "remote")]
    if cli.remote.remote.is_some() {
        return armd_remote::connect_link(&cli.remote, CLIENT_NAME);
    }
    Ok(Box::new(Connection::connect(&cli.prefix, CLIENT_NAME)?))
}
