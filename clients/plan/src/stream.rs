//! A [`Plan`] streamed into the daemon's time-stamped trajectory buffer: points sent ahead
//! of the arm (the look-ahead) with the control token, paced by the daemon's clock, and the
//! execution followed in the state stream until the end, an underrun, a refusal or a
//! fault. The one home of the sending loop of `arm-traj` and `armctl report --live`; each
//! keeps its own measurements, fed state by state through [`Stream::run`]'s callback.

use crate::Plan;
use armd_client::{fault_names, mode_text, EventFeed, Link, PointSink, PublishError, StateFeed};
use armd_config::Config;
use armd_core::traj::{Setpoint, TrajError};
use armd_core::Joints;
use armd_ipc_types::{flag, point_flag, EventKind, Mode, PointRejection, State, TrajectoryPoint};
use std::sync::atomic::{AtomicBool, Ordering};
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

/// Why a stream ended before its end. The text is what the clients print first; the
/// error kept as the source (a trajectory's, a publisher's) follows it in their chain.
#[derive(Debug, thiserror::Error)]
pub enum StreamError {
    /// No state from cycle `seq` on within the wait.
    #[error("armd published no state within {} ms (stalled?)", .waited.as_millis())]
    NoState {
        /// How long this client waited.
        waited: Duration,
    },
    /// The plan's start cannot be sampled.
    #[error(transparent)]
    Start(#[from] TrajError),
    /// The held pose moved between the plan and the stream's start.
    #[error("the held pose moved by {moved_rad:.4} rad while the stream was starting: try again")]
    Moved {
        /// The largest change of a joint, rad.
        moved_rad: f64,
    },
    /// The state's cycle counter went back.
    #[error("armd's cycle counter went back from {from} to {to} (the daemon restarted?)")]
    CounterBack {
        /// The newest cycle seen before.
        from: u64,
        /// The cycle of the state just received.
        to: u64,
    },
    /// The daemon stopped following the stream (faulted, e-stopped, disabled, back in hold,
    /// moving); the text says what it is doing and why.
    #[error("{0}")]
    NotFollowing(String),
    /// The daemon refused points of the stream.
    #[error(
        "armd refused {count} trajectory point(s){}; the arm holds where the accepted points end",
        .reason.map_or(String::new(), |w| format!(" ({w})"))
    )]
    Refused {
        /// Points refused during the run.
        count: u64,
        /// The reason of the newest refusal reported.
        reason: Option<&'static str>,
    },
    /// The state stream went silent and its publisher is gone.
    #[error("armd on {place} stopped publishing state (it has exited?)")]
    Exited {
        /// Where the daemon was ([`Link::place`]).
        place: String,
    },
    /// The state stream went silent with its publisher still there.
    #[error("no state from armd for {} ms (stalled?)", .silent.as_millis())]
    Silent {
        /// How long there was no state.
        silent: Duration,
    },
    /// The buffer ran dry: the client did not keep its look-ahead.
    #[error(
        "the trajectory buffer ran dry at t = {at_s:.3} s: the client was descheduled for \
         longer than its look-ahead of {lookahead_s:.3} s; armd brought the arm to rest along \
         the path and holds it, no fault"
    )]
    Underrun {
        /// Trajectory time of the newest sample, s.
        at_s: f64,
        /// The look-ahead, s.
        lookahead_s: f64,
    },
    /// A point of the plan cannot be sampled.
    #[error("the trajectory failed at t = {t_s:.3} s")]
    Sample {
        /// Trajectory time of the point, s.
        t_s: f64,
        /// Why the sample failed.
        #[source]
        source: TrajError,
    },
    /// A point cannot be published.
    #[error(transparent)]
    Publish(#[from] PublishError),
}

/// How points are spaced and how far ahead of the arm they are sent.
#[derive(Debug, Clone, Copy)]
pub struct Pacing {
    /// Spacing of the points, ns.
    pub every_ns: u64,
    /// Points are sent until the newest is this far ahead of the daemon's clock, ns.
    pub lookahead_ns: u64,
}

impl Default for Pacing {
    /// arm-traj's defaults (`--point-hz 100`, `--lookahead-s 2`): the daemon interpolates
    /// between points with the quintic through q, q̇, q̈, exact for the built-in paths, and
    /// 2 s of look-ahead outlast any stall of a loaded machine.
    fn default() -> Self {
        Self {
            every_ns: 10_000_000,
            lookahead_ns: 2_000_000_000,
        }
    }
}

/// Everything the sending loop needs.
pub struct Stream<'a> {
    /// The daemon's commands.
    pub conn: &'a dyn Link,
    /// Its state stream.
    pub states: &'a dyn StateFeed,
    /// Its events (refused points, underruns).
    pub events: &'a dyn EventFeed,
    /// Where the points go.
    pub publisher: &'a dyn PointSink,
    /// The control token the points carry.
    pub token: u64,
    /// The cycle that granted control: the trajectory starts from a state at least this new.
    pub granted_seq: u64,
    /// What is streamed.
    pub plan: &'a Plan,
    /// The configuration the plan was checked by.
    pub cfg: &'a Config,
    /// Point spacing and look-ahead.
    pub pacing: Pacing,
    /// Set to stop the stream (Ctrl-C).
    pub stop: &'a AtomicBool,
    /// After the plan's end, how long the held end is still followed and passed on, ns
    /// (the report records as long as its offline run, which holds 1 s past the end).
    pub tail_ns: u64,
    /// The newest point sequence number this holder has sent before (0: none): the daemon
    /// takes only newer ones, so a second stream under the same control continues from it.
    pub after_seq: u64,
}

/// What the daemon did with the stream, counted whether it completed or not.
#[derive(Debug, Clone, Copy)]
pub struct Stats {
    /// Trajectory time of the newest sample, s.
    pub reached_s: f64,
    /// Trajectory points sent.
    pub points: u64,
    /// Points the daemon refused during the run (`State.traj_rejected` delta), and the
    /// reason of the newest refusal reported.
    pub rejected: u64,
    /// The reason of the newest refusal reported.
    pub rejection: Option<&'static str>,
    /// Times the daemon's buffer ran dry during the run.
    pub underruns: u64,
    /// The least look-ahead seen: time from a cycle to the newest point sent by then, s.
    pub min_lookahead_s: f64,
    /// State samples this client never received (gaps in `seq`).
    pub lost: u64,
    /// Deadlines the daemon missed during the run.
    pub overruns: u64,
    /// Ended by `stop` (Ctrl-C) before the end.
    pub interrupted: bool,
    /// Sequence number of the newest point sent (for the holder's next stream).
    pub last_seq: u64,
}

impl Default for Stats {
    fn default() -> Self {
        Self {
            reached_s: 0.0,
            points: 0,
            rejected: 0,
            rejection: None,
            underruns: 0,
            min_lookahead_s: f64::INFINITY,
            lost: 0,
            overruns: 0,
            interrupted: false,
            last_seq: 0,
        }
    }
}

/// Where the sending stands.
struct Sent {
    /// Seq of the newest point sent (points are numbered on from [`Stream::after_seq`]).
    seq: u64,
    /// Index of the next point of the plan to send.
    next: u64,
}

/// The daemon-time window of the run: trajectory time 0, the plan's last point, and the
/// end of what is passed on.
#[derive(Clone, Copy)]
struct Window {
    t0_ns: u64,
    end_ns: u64,
    until_ns: u64,
}

/// The newest state from cycle `seq` on (so it reflects the reply's cycle).
pub fn fresh_state(
    states: &dyn StateFeed,
    seq: u64,
    timeout: Duration,
) -> Result<State, StreamError> {
    let deadline = Instant::now() + timeout;
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        match states.fresh(left) {
            Some(s) if s.seq >= seq => return Ok(s),
            Some(_) if !left.is_zero() => {}
            _ => return Err(StreamError::NoState { waited: timeout }),
        }
    }
}

impl Stream<'_> {
    /// Sends the plan into the daemon's trajectory buffer ahead of time and follows its
    /// execution in the state stream; `each` gets every state of the run (from trajectory
    /// time 0 to the end plus `tail_ns`) with its trajectory time, s. Returns when the end
    /// has been reached, on `stop` (`stats.interrupted`), or on a failure; the caller
    /// releases control in every case.
    pub fn run(
        &self,
        stats: &mut Stats,
        each: &mut dyn FnMut(&State, f64),
    ) -> Result<(), StreamError> {
        let first = fresh_state(self.states, self.granted_seq, SILENCE)?;
        // The plan starts at the pose held before control was taken, which the daemon
        // joins from the held pose: it must not have moved meanwhile.
        let moved = (Joints::from(first.q_des) - self.plan.traj.sample(0.0)?.q).amax();
        if moved > 0.5 * self.cfg.daemon.max_setpoint_jump_rad {
            return Err(StreamError::Moved { moved_rad: moved });
        }
        // Trajectory time 0, in daemon time: far enough ahead that the first points are
        // still in the future when the daemon reads them, even after a stall of this client.
        let t0_ns = first.t_ns + START_AHEAD_NS;
        let end_ns = t0_ns + self.last_index() * self.pacing.every_ns;
        let w = Window {
            t0_ns,
            end_ns,
            until_ns: end_ns + self.tail_ns,
        };
        self.follow(first, w, stats, each)
    }

    /// Points of the plan: `0..=last_index`, the last one at the plan's end.
    fn last_index(&self) -> u64 {
        (self.plan.duration() * 1e9 / self.pacing.every_ns as f64).ceil() as u64
    }

    fn follow(
        &self,
        first: State,
        w: Window,
        stats: &mut Stats,
        each: &mut dyn FnMut(&State, f64),
    ) -> Result<(), StreamError> {
        let last = self.last_index();
        let (rejected0, overruns0) = (first.traj_rejected, first.overruns);
        let mut newest = first;
        let mut sent = Sent {
            seq: self.after_seq,
            next: 0,
        };
        let mut tracking = false;
        let mut last_rx = Instant::now();
        loop {
            if self.stop.load(Ordering::Relaxed) {
                stats.interrupted = true;
                return Ok(());
            }
            self.top_up(&newest, w.t0_ns, &mut sent, stats)?;
            self.read_events(stats);
            let mut bad: Option<StreamError> = None;
            let received = self.states.drain(&mut |s| {
                if bad.is_some() {
                    return;
                }
                if s.seq <= newest.seq {
                    bad = Some(StreamError::CounterBack {
                        from: newest.seq,
                        to: s.seq,
                    });
                    return;
                }
                stats.lost += s.seq - newest.seq - 1;
                if s.t_ns >= w.t0_ns && s.t_ns <= w.until_ns {
                    let t = (s.t_ns - w.t0_ns) as f64 * 1e-9;
                    each(s, t);
                    stats.reached_s = t;
                    if sent.next <= last {
                        // Until the last point is sent: after that the look-ahead shrinks
                        // to nothing by design.
                        let newest_ns =
                            w.t0_ns + sent.next.saturating_sub(1) * self.pacing.every_ns;
                        let ahead = newest_ns.saturating_sub(s.t_ns) as f64 * 1e-9;
                        stats.min_lookahead_s = stats.min_lookahead_s.min(ahead);
                    }
                }
                if let Err(e) = watch_mode(s, w, &mut tracking) {
                    bad = Some(e);
                }
                newest = *s;
            });
            stats.rejected = newest.traj_rejected.saturating_sub(rejected0);
            stats.overruns = newest.overruns.saturating_sub(overruns0);
            if let Some(e) = bad {
                return Err(self.explain(e, stats));
            }
            if stats.rejected > 0 {
                return Err(StreamError::Refused {
                    count: stats.rejected,
                    reason: stats.rejection,
                });
            }
            if received == 0 {
                if last_rx.elapsed() >= SILENCE {
                    return Err(self.silent());
                }
            } else {
                last_rx = Instant::now();
            }
            if tracking && newest.mode == Mode::Hold.code() && newest.t_ns >= w.until_ns {
                return Ok(());
            }
            // The buffer carries the arm: waking at the loop rate is plenty, and costs a
            // machine with a CPU quota nothing like polling faster would.
            std::thread::sleep(WAKE);
        }
    }

    /// No state for [`SILENCE`]: the daemon exited, or stalled.
    fn silent(&self) -> StreamError {
        if !self.states.has_publisher() {
            return StreamError::Exited {
                place: self.conn.place(),
            };
        }
        StreamError::Silent { silent: SILENCE }
    }

    /// Sends the points due within the look-ahead, as far as the daemon's queue and
    /// buffer have room (points in flight are those sent but not yet in `State.traj_seq`).
    fn top_up(
        &self,
        s: &State,
        t0_ns: u64,
        sent: &mut Sent,
        stats: &mut Stats,
    ) -> Result<(), StreamError> {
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
                .map_err(|source| StreamError::Sample { t_s: t, source })?;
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
            stats.points += 1;
            stats.last_seq = sent.seq;
            sent.next += 1;
        }
        Ok(())
    }

    /// Takes the daemon's events: the reason of a refused point, a buffer that ran dry.
    fn read_events(&self, stats: &mut Stats) {
        for e in self.events.wait(Duration::ZERO) {
            match EventKind::from_code(e.kind) {
                Some(EventKind::PointRejected) => {
                    stats.rejection = PointRejection::from_code(e.detail).map(|w| w.text());
                }
                Some(EventKind::TrajectoryUnderrun) => stats.underruns += 1,
                _ => {}
            }
        }
    }

    /// A failure while following, with the underrun behind it when there was one.
    fn explain(&self, e: StreamError, stats: &mut Stats) -> StreamError {
        self.read_events(stats);
        if stats.underruns == 0 {
            return e;
        }
        StreamError::Underrun {
            at_s: stats.reached_s,
            lookahead_s: self.pacing.lookahead_ns as f64 * 1e-9,
        }
    }
}

/// Fails when the daemon is not following the trajectory: faulted, e-stopped, disabled,
/// back in hold before the end (another client's command, or the buffer ran dry), or
/// moving; and when it has not started tracking by the time the trajectory starts.
fn watch_mode(s: &State, w: Window, tracking: &mut bool) -> Result<(), StreamError> {
    let stop = |why: String| Err(StreamError::NotFollowing(why));
    let mode = Mode::from_code(s.mode);
    match mode {
        Some(Mode::Tracking) => *tracking = true,
        Some(Mode::Faulted | Mode::EStopped) => {
            return stop(format!(
                "armd is {} (faults: {}): the trajectory stopped (that cycle: q = [{:.4}, \
             {:.4}, {:.4}] rad, estimated speeds [{:.3}, {:.3}, {:.3}] rad/s{})",
                mode_text(s.mode),
                fault_names(s.faults).join(", "),
                s.q[0],
                s.q[1],
                s.q[2],
                s.qd[0],
                s.qd[1],
                s.qd[2],
                if s.flags & flag::OVERRAN != 0 {
                    ", after skipped deadlines"
                } else {
                    ""
                }
            ))
        }
        Some(Mode::Hold) if *tracking && s.t_ns >= w.end_ns => {}
        Some(Mode::Hold) if !*tracking && s.t_ns < w.t0_ns + START_GRACE_NS => {}
        Some(Mode::Hold) if !*tracking => {
            return stop(format!(
                "armd did not follow the streamed trajectory ({} points refused since the \
                 daemon started; `armctl status` and its diagnostics say why)",
                s.traj_rejected
            ))
        }
        _ => {
            return stop(format!(
                "armd left tracking: it is now {} (another client's command?)",
                mode_text(s.mode)
            ))
        }
    }
    Ok(())
}
