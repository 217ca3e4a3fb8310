//! The daemon side: readiness and control; the trajectory is sent ahead into the daemon's
//! buffer and followed by armd-plan's loop ([`armd_plan::stream`]), with the progress bar
//! drawn beside it.

use crate::report::Run;
use crate::{input_error, CLIENT_NAME};
use anyhow::bail;
use armd_client::{check, command, fault_names, mode_text, Connection, Link, StateFeed};
use armd_config::Config;
use armd_core::model::Kinematics;
use armd_ipc_types::{CommandCode, Mode, Reply, State};
use armd_plan::stream::{fresh_state, Stats};
use armd_plan::Plan;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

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

/// What arm-traj streams: the library's loop ([`armd_plan::stream::Stream`]) with the
/// progress bar beside it.
pub struct Streamer<'a> {
    pub stream: armd_plan::stream::Stream<'a>,
    pub progress: bool,
}

impl Streamer<'_> {
    /// Streams the plan and measures it; the caller releases control in every case.
    pub fn run(&self) -> Run {
        let plan = self.stream.plan;
        let mut run = Run::new(plan, Kinematics::new(self.stream.cfg.model.link_length_in));
        let live = Live::default();
        // The bar is drawn by a thread of its own, so a slow terminal never delays a point.
        let result = std::thread::scope(|scope| {
            if self.progress {
                let bar = progress_bar(plan);
                let (live, lead_s, duration_s) = (&live, plan.lead_s, plan.duration());
                scope.spawn(move || live.draw_until_done(&bar, lead_s, duration_s));
            }
            let mut stats = Stats::default();
            let result = self.stream.run(&mut stats, &mut |s, t| {
                run.add(s, t);
                live.update(s, t);
            });
            live.done.store(true, Ordering::Relaxed);
            run.stats = stats;
            result
        });
        run.failure = result.err().map(anyhow::Error::from);
        run
    }
}

fn progress_bar(plan: &Plan) -> ProgressBar {
    let len = (plan.duration() * 1e3).ceil() as u64;
    let bar = ProgressBar::with_draw_target(Some(len), ProgressDrawTarget::stderr());
    let style = ProgressStyle::with_template("{prefix:>8} [{bar:32}] {msg}")
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> ");
    bar.set_style(style);
    bar.set_prefix(plan.name);
    bar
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
    fn update(&self, s: &State, t: f64) {
        let d: f64 = (0..3)
            .map(|i| (s.tip_des_in[i] - s.tip_in[i]).powi(2))
            .sum::<f64>()
            .sqrt();
        self.t_us.store((t * 1e6) as u64, Ordering::Relaxed);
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

/// The daemon on this machine, or (`--remote`) through arm-zenoh; [`CLIENT_NAME`] is the
/// name it registers under (the holder name others see).
pub fn connect(cli: &crate::cli::Cli) -> anyhow::Result<Box<dyn Link>> {
    #[cfg(feature = "remote")]
    if cli.remote.remote.is_some() {
        return Ok(armd_remote::connect_link(&cli.remote, CLIENT_NAME)?);
    }
    Ok(Box::new(Connection::connect(&cli.prefix, CLIENT_NAME)?))
}
