//! The daemon side: readiness, control, and the setpoint stream paced by the daemon's own
//! state stream.

use crate::build::Plan;
use crate::report::Run;
use crate::{input_error, CLIENT_NAME};
use anyhow::{anyhow, bail, Context};
use armd::model::Kinematics;
use armd::Joints;
use armd_client::{
    check, command, fault_names, mode_text, release_control, take_control, Connection,
    SetpointPublisher, StateSubscriber,
};
use armd_config::Config;
use armd_ipc_types::{flag, text_str, CommandCode, Mode, Reply, ReplyStatus, Setpoint, State};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// Sleep between polls of the state subscriber: a tenth of the default period, so a
/// setpoint leaves well before the daemon's next cycle without spinning a core.
const POLL: Duration = Duration::from_micros(100);
/// No state for this long ends the run: the daemon stalled or exited.
const SILENCE: Duration = Duration::from_millis(500);
/// Setpoints sent at once to catch up after this client was descheduled, for each missed
/// cycle in order (so each is within the jump limit of the one before). The daemon's setpoint
/// subscriber holds 16. A longer stall pauses the trajectory instead of skipping part of it:
/// the daemon measures each setpoint's jump from the last one it accepted, so a skip would
/// be refused, and so would every setpoint after it.
const MAX_CATCH_UP: u64 = 8;
/// The daemon must be tracking this long after the first setpoint was due.
const START_GRACE_NS: u64 = 100_000_000;
/// Progress and live error are redrawn at this interval.
const REDRAW: Duration = Duration::from_millis(100);

/// Connects and checks that the daemon can take a stream: enabled and idle (hold), or
/// tracking (another client's stream, which `take-control` then refuses by name). With
/// `enable`, a disabled daemon is enabled first. Returns the `get-status` reply and the
/// current state.
pub fn ready(
    conn: &Connection,
    states: &StateSubscriber,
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
    states: &StateSubscriber,
    cfg: &Config,
    mut prev: State,
    timeout: Duration,
) -> anyhow::Result<()> {
    let period_ns = period_ns(cfg);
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

/// The control period in ns.
fn period_ns(cfg: &Config) -> u64 {
    (1e9 / f64::from(cfg.loop_.rate_hz)).round() as u64
}

/// The newest state from cycle `seq` on (so it reflects the reply's cycle).
pub fn fresh_state(states: &StateSubscriber, seq: u64, timeout: Duration) -> anyhow::Result<State> {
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

fn request(conn: &Connection, code: CommandCode, timeout: Duration) -> anyhow::Result<Reply> {
    let reply = conn.request(command(code), timeout)?;
    check(&reply).map_err(|r| input_error(format!("{} refused: {r}", code.text())))?;
    Ok(reply)
}

/// Takes control; a refusal names the holder (exit 2). Returns the token and the cycle that
/// granted it.
pub fn take(conn: &Connection, timeout: Duration) -> anyhow::Result<(u64, u64)> {
    let reply = conn.request(take_control(), timeout)?;
    if reply.status == ReplyStatus::ControlHeld.code() {
        return Err(input_error(format!(
            "control is held by {} (pid {}): wait for it to finish, or stop it",
            text_str(&reply.holder_name),
            reply.holder_pid
        )));
    }
    check(&reply).map_err(|r| input_error(format!("take-control refused: {r}")))?;
    Ok((reply.token, reply.seq))
}

/// Gives control up; the daemon then holds the last setpoint's pose.
pub fn release(conn: &Connection, token: u64, timeout: Duration) -> anyhow::Result<()> {
    let reply = conn.request(release_control(token), timeout)?;
    check(&reply).map_err(|r| anyhow!("release-control refused: {r}"))?;
    Ok(())
}

/// Everything the streaming loop needs.
pub struct Stream<'a> {
    pub conn: &'a Connection,
    pub states: &'a StateSubscriber,
    pub publisher: &'a SetpointPublisher,
    pub token: u64,
    /// The cycle that granted control: the stream starts from a state at least this new.
    pub granted_seq: u64,
    pub plan: &'a Plan,
    pub cfg: &'a Config,
    pub stop: &'a AtomicBool,
    pub progress: bool,
}

impl Stream<'_> {
    /// Streams the plan: each time a new state arrives, the setpoint for the next cycle
    /// (trajectory time of that cycle's deadline), with strictly increasing `seq`. Returns
    /// when the plan's end has been followed, on Ctrl-C, or on a failure; the caller
    /// releases control in every case.
    pub fn run(&self) -> Run {
        let mut run = Run::new(self.plan, Kinematics::new(self.cfg.model.link_length_in));
        let live = Live::default();
        // The bar is drawn by a thread of its own: a slow terminal must never hold up a
        // setpoint (the daemon holds after 50 ms without one).
        let result = std::thread::scope(|scope| {
            if self.progress {
                let bar = self.progress_bar();
                let (live, lead_s, duration_s) = (&live, self.plan.lead_s, self.plan.duration());
                scope.spawn(move || live.draw_until_done(&bar, lead_s, duration_s));
            }
            let result = self.stream(&mut run, &live);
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

    fn stream(&self, run: &mut Run, live: &Live) -> anyhow::Result<()> {
        let period_ns = period_ns(self.cfg);
        let first = fresh_state(self.states, self.granted_seq, SILENCE)?;
        // The plan starts at the pose held before control was taken; the first setpoint
        // must be within the jump limit of the pose held now.
        let moved = (Joints::from(first.q_des) - self.plan.traj.sample(0.0)?.q).amax();
        if moved > 0.5 * self.cfg.daemon.max_setpoint_jump_rad {
            bail!("the held pose moved by {moved:.4} rad while arm-traj was starting: try again");
        }
        // Trajectory time 0 is the next cycle's deadline.
        let t0_ns = first.t_ns + period_ns;
        let ticks = (self.plan.duration() * 1e9 / period_ns as f64).ceil() as u64;
        let mut end_ns = t0_ns + ticks * period_ns;
        let rejected0 = first.setpoints_rejected;
        let overruns0 = first.overruns;
        let mut last = first;
        let mut next_ns = t0_ns;
        let mut paused_ns = 0u64;
        let mut seq = 0u64;
        let mut tracking = false;
        let mut last_rx = Instant::now();
        let mut clock = Clock {
            next_ns: &mut next_ns,
            t0_ns,
            end_ns: &mut end_ns,
            paused_ns: &mut paused_ns,
        };
        self.send_due(&mut clock, first.t_ns + period_ns, &mut seq, run)?;
        loop {
            if self.stop.load(Ordering::Relaxed) {
                run.interrupted = true;
                return Ok(());
            }
            let mut newest = None;
            let mut bad: Option<anyhow::Error> = None;
            self.states.drain(|s| {
                if bad.is_some() {
                    return;
                }
                if s.seq <= last.seq {
                    bad = Some(anyhow!(
                        "armd's cycle counter went back from {} to {} (the daemon restarted?)",
                        last.seq,
                        s.seq
                    ));
                    return;
                }
                run.lost += s.seq - last.seq - 1;
                if let Err(e) = watch_mode(s, t0_ns, &mut tracking) {
                    bad = Some(e);
                    return;
                }
                if s.t_ns >= t0_ns && s.t_ns <= end_ns {
                    let t_ns = (s.t_ns - t0_ns).saturating_sub(paused_ns);
                    run.add(s, t_ns as f64 * 1e-9);
                }
                last = *s;
                newest = Some(*s);
            });
            run.rejected = last.setpoints_rejected.saturating_sub(rejected0);
            run.overruns = last.overruns.saturating_sub(overruns0);
            if let Some(e) = bad {
                return Err(e);
            }
            let Some(s) = newest else {
                if last_rx.elapsed() >= SILENCE {
                    if !self.states.has_publisher() {
                        bail!(
                            "armd on prefix `{}` stopped publishing state (it has exited?)",
                            self.conn.prefix()
                        );
                    }
                    bail!(
                        "no state from armd for {} ms (stalled?)",
                        SILENCE.as_millis()
                    );
                }
                std::thread::sleep(POLL);
                continue;
            };
            last_rx = Instant::now();
            if s.t_ns >= end_ns {
                // The cycle of the last setpoint has run: it was followed (or rejected).
                return Ok(());
            }
            let mut clock = Clock {
                next_ns: &mut next_ns,
                t0_ns,
                end_ns: &mut end_ns,
                paused_ns: &mut paused_ns,
            };
            self.send_due(&mut clock, s.t_ns + period_ns, &mut seq, run)?;
            run.paused_s = paused_ns as f64 * 1e-9;
            live.update(&s, t0_ns);
        }
    }

    /// Sends the setpoints of every cycle from `clock.next_ns` up to `target_ns`, never
    /// past the end. More than [`MAX_CATCH_UP`] due cycles pause the trajectory by the
    /// excess (the end moves with it), so that each setpoint stays one period of motion from
    /// the one before.
    fn send_due(
        &self,
        clock: &mut Clock<'_>,
        target_ns: u64,
        seq: &mut u64,
        run: &mut Run,
    ) -> anyhow::Result<()> {
        let period_ns = period_ns(self.cfg);
        if target_ns >= *clock.next_ns + MAX_CATCH_UP * period_ns {
            let pause = target_ns - (MAX_CATCH_UP - 1) * period_ns - *clock.next_ns;
            *clock.next_ns += pause;
            *clock.paused_ns += pause;
            *clock.end_ns += pause;
        }
        let target_ns = target_ns.min(*clock.end_ns);
        while *clock.next_ns <= target_ns {
            let t = (*clock.next_ns - clock.t0_ns - *clock.paused_ns) as f64 * 1e-9;
            let sp = self
                .plan
                .traj
                .sample(t)
                .with_context(|| format!("the trajectory failed at t = {t:.3} s"))?;
            *seq += 1;
            self.publisher.send(Setpoint {
                token: self.token,
                seq: *seq,
                q: sp.q.into(),
                qd: sp.qd.into(),
                qdd: sp.qdd.into(),
            })?;
            run.setpoints += 1;
            *clock.next_ns += period_ns;
        }
        Ok(())
    }
}

/// Where the stream stands: the daemon time of the next setpoint, the trajectory's start
/// and end in daemon time, and how long stalls of this client have paused it so far.
struct Clock<'a> {
    next_ns: &'a mut u64,
    t0_ns: u64,
    end_ns: &'a mut u64,
    paused_ns: &'a mut u64,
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

/// Fails when the daemon is not following the stream: faulted, e-stopped, disabled, back in
/// hold (the stream went stale, or another client commanded hold), or moving; and when it
/// has not started tracking shortly after the first setpoint.
fn watch_mode(s: &State, t0_ns: u64, tracking: &mut bool) -> anyhow::Result<()> {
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
                "armd is {} (faults: {}): the stream stopped (that cycle: q = [{:.4}, {:.4}, \
                 {:.4}] rad, estimated speeds [{:.3}, {:.3}, {:.3}] rad/s{overran})",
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
        Some(Mode::Hold) if !*tracking && s.t_ns < t0_ns + START_GRACE_NS => {}
        Some(Mode::Hold) if !*tracking => bail!(
            "armd did not follow arm-traj's setpoints ({} rejected since the daemon started; \
             `armctl status` and its diagnostics say why)",
            s.setpoints_rejected
        ),
        _ => bail!(
            "armd left tracking: it is now {} (another client's command, or the stream \
             went stale)",
            mode_text(s.mode)
        ),
    }
    Ok(())
}

/// The name this client registers under (the holder name others see).
pub fn connect(prefix: &str) -> anyhow::Result<Connection> {
    Ok(Connection::connect(prefix, CLIENT_NAME)?)
}
