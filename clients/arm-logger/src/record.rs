//! The recorder: connects to armd, drains the state subscriber every poll, checks the
//! sequence numbers, follows daemon restarts, and hands the samples to the writer thread.
//!
//! The subscriber uses the daemon's safe overflow: when this process falls behind, the
//! daemon overwrites the oldest unread samples and never waits. Every sample that was lost
//! shows as a jump in `seq` between two received samples; each jump is reported on stderr
//! and counted, so that per segment `samples + missing == last_seq − first_seq + 1` holds
//! exactly. (Samples lost before a segment's first or after its last received sample are
//! not part of the segment.)
//!
//! The daemon is reached through [`Link`]: on this machine over iceoryx2, or with
//! `--remote` through arm-zenoh over Zenoh (a ring of `--buffer` samples on this side, the
//! oldest dropped when it overflows, so that losses show as gaps the same way).

use crate::cli::{CompressionArg, EncodingArg, RecordArgs};
use crate::error::Error;
use crate::format::Encoding;
use crate::mcap_out;
use crate::output::{self, ToWriter};
use crate::retention::Limits;
use crate::summary::{SegmentStats, Summary};
use armd_client::{ConnectError, Connection, Link, StateFeed};
use armd_ipc_types::{State, PROTOCOL_VERSION};
use mcap::Compression;
use signal_hook::consts::{SIGINT, SIGTERM};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{sync_channel, SyncSender};
use std::sync::Arc;
use std::time::{Duration, Instant, SystemTime};

/// The iceoryx2 node name.
const CLIENT_NAME: &str = "arm-logger";
/// Silence after which the logger asks whether the daemon's publisher still exists.
const SILENCE: Duration = Duration::from_secs(1);
/// How often a silent subscriber's publisher is checked, and a missing daemon looked for.
const RETRY: Duration = Duration::from_millis(200);

/// What one sample is, relative to the previous one of the same daemon run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Step {
    /// The first sample seen.
    First,
    /// The next one: `seq` + 1.
    Next,
    /// Samples `from..=to` were lost.
    Gap { from: u64, to: u64, lost: u64 },
    /// A different daemon run: `seq` (or a counter that only grows within a run) went
    /// backwards.
    Restart,
}

/// Sequence-number checking across consecutive samples.
#[derive(Debug, Default)]
pub struct Tracker {
    /// seq, overruns, setpoints_rejected of the previous sample.
    last: Option<(u64, u64, u64)>,
}

impl Tracker {
    pub fn observe(&mut self, s: &State) -> Step {
        let step = match self.last {
            None => Step::First,
            Some((seq, overruns, rejected))
                if s.seq <= seq || s.overruns < overruns || s.setpoints_rejected < rejected =>
            {
                Step::Restart
            }
            Some((seq, _, _)) if s.seq == seq + 1 => Step::Next,
            Some((seq, _, _)) => Step::Gap {
                from: seq + 1,
                to: s.seq - 1,
                lost: s.seq - seq - 1,
            },
        };
        self.last = Some((s.seq, s.overruns, s.setpoints_rejected));
        step
    }

    pub fn reset(&mut self) {
        self.last = None;
    }
}

/// The writer's configuration from the arguments, or why they do not fit together.
pub fn output_config(
    args: &RecordArgs,
    dir: std::path::PathBuf,
    base: String,
) -> Result<output::Config, Error> {
    let max_bytes = args.max_total_mb.map(|mb| (mb * 1e6) as u64);
    let files_per_part = u64::from(args.format.csv()) + u64::from(args.format.mcap());
    let rotate_bytes = match (args.rotate_mb, max_bytes) {
        (Some(mb), _) => Some((mb * 1e6).max(1.0) as u64),
        (None, Some(max)) => Some((max / 20).max(1)),
        (None, None) => None,
    };
    if let (Some(rotate), Some(max)) = (rotate_bytes, max_bytes) {
        if rotate * files_per_part > max / 2 {
            return Err(Error::BadArguments(format!(
                "--rotate-mb {} is too big for --max-total-mb {}: one part ({} file(s) of up \
                 to that size) must fit at most half the budget, or the open part alone could \
                 exceed it",
                rotate as f64 / 1e6,
                max as f64 / 1e6,
                files_per_part
            )));
        }
    }
    if let Some(hz) = args.rate_hz {
        if hz > 1e9 {
            return Err(Error::BadArguments(format!(
                "--rate-hz {hz} is above one sample per nanosecond"
            )));
        }
    }
    Ok(output::Config {
        dir,
        base,
        format: args.format,
        mcap: mcap_out::Options {
            encoding: match args.encoding {
                EncodingArg::Json => Encoding::Json,
                EncodingArg::Cdr => Encoding::Cdr,
            },
            compression: match args.compression {
                CompressionArg::None => None,
                CompressionArg::Zstd => Some(Compression::Zstd),
                CompressionArg::Lz4 => Some(Compression::Lz4),
            },
        },
        rotate_bytes,
        rotate_ns: args.rotate_s.map(|s| (s * 1e9).max(1.0) as u64),
        chunk_every: Duration::from_millis(args.mcap_chunk_ms),
        limits: Limits {
            max_bytes,
            keep: args.keep_s.map(Duration::from_secs_f64),
        },
        prefix: args.prefix.clone(),
        remote: remote(args).then(|| place(args)),
    })
}

/// Whether `--remote` was given.
fn remote(args: &RecordArgs) -> bool {
    #[cfg(feature = "remote")]
    if args.remote.remote.is_some() {
        return true;
    }
    let _ = args;
    false
}

/// Where the daemon is, for messages, as [`Link::place`] says it (known before connecting).
fn place(args: &RecordArgs) -> String {
    #[cfg(feature = "remote")]
    if let Some(endpoint) = &args.remote.remote {
        let robot = args
            .remote
            .robot
            .clone()
            .unwrap_or_else(armd_remote::keys::default_robot);
        return format!("robot `{robot}` via {endpoint}");
    }
    format!("prefix `{}`", args.prefix)
}

/// Refuses, before recording, a `--remote` setup that no retry can mend: a robot name that
/// is not one, an unreadable Zenoh configuration, exposed secrets. (Afterwards a failed
/// session only means that no arm-zenoh answers yet, which `--wait` waits out.)
#[cfg(feature = "remote")]
fn check_remote(args: &RecordArgs) -> Result<(), Error> {
    use armd_remote::session::{self, Role};
    let Some(endpoint) = &args.remote.remote else {
        return Ok(());
    };
    if let Some(robot) = &args.remote.robot {
        armd_remote::Keys::new(robot).map_err(|e| Error::BadArguments(e.to_string()))?;
    }
    let file = args.remote.zenoh_config.as_deref();
    // Bad input, exit 2, as for armctl and arm-traj.
    let bad = |e: session::SessionError| Error::BadArguments(e.to_string());
    let config =
        session::config(Role::Client, &[], std::slice::from_ref(endpoint), file).map_err(bad)?;
    session::check_secrets(&config, file).map_err(bad)?;
    Ok(())
}

/// Why a connection attempt failed; `absent` when no daemon (or no arm-zenoh) is there to
/// answer, which `--wait` and a daemon restart wait out.
struct Refused {
    error: Error,
    absent: bool,
}

impl From<ConnectError> for Refused {
    fn from(e: ConnectError) -> Self {
        Refused {
            absent: matches!(e, ConnectError::NoDaemon { .. }),
            error: e.into(),
        }
    }
}

/// Keeps at most one sample per period of the daemon's clock (`--rate-hz`).
#[derive(Debug)]
pub struct Decimator {
    period_ns: Option<u64>,
    last_slot: Option<u64>,
}

impl Decimator {
    pub fn new(rate_hz: Option<f64>) -> Self {
        Self {
            period_ns: rate_hz.map(|hz| ((1e9 / hz).round() as u64).max(1)),
            last_slot: None,
        }
    }

    /// Whether to record `s`: the first sample in each period of `t_ns`.
    pub fn keep(&mut self, s: &State) -> bool {
        let Some(period) = self.period_ns else {
            return true;
        };
        let slot = s.t_ns / period;
        if self.last_slot == Some(slot) {
            return false;
        }
        self.last_slot = Some(slot);
        true
    }

    /// A new daemon run: its clock may start anywhere.
    pub fn reset(&mut self) {
        self.last_slot = None;
    }
}

/// Records until SIGINT/SIGTERM or `--duration`, then prints the summary.
pub fn run(args: &RecordArgs) -> Result<(), Error> {
    let stop = Arc::new(AtomicBool::new(false));
    // The first signal ends the recording cleanly; a second one exits at once.
    for sig in [SIGINT, SIGTERM] {
        signal_hook::flag::register_conditional_shutdown(sig, 130, stop.clone())
            .and_then(|_| signal_hook::flag::register(sig, stop.clone()))
            .map_err(Error::Signals)?;
    }
    let dir = args.out.clone().expect("clap requires --out");
    std::fs::create_dir_all(&dir).map_err(|source| Error::CreateDir {
        path: dir.clone(),
        source,
    })?;
    let base = args
        .name
        .clone()
        .unwrap_or_else(|| format!("arm-{}", output::utc_stamp(SystemTime::now(), false)));
    let cfg = output_config(args, dir.clone(), base)?;
    #[cfg(feature = "remote")]
    check_remote(args)?;
    let (tx, rx) = sync_channel(output::QUEUE);
    let writer = output::spawn(cfg, rx).map_err(Error::StartWriter)?;
    let mut rec = Recorder {
        args,
        place: place(args),
        stop,
        tx: Some(tx),
        tracker: Tracker::default(),
        decimator: Decimator::new(args.rate_hz),
        segments: Vec::new(),
        in_segment: false,
        batch: Vec::new(),
        started: None,
        deadline: None,
    };
    let recorded = rec.record();
    // Hand over the last samples and let the writer close the files.
    let sent = rec.send_batch();
    rec.tx = None;
    let report = writer.join().map_err(|_| Error::WriterPanicked)?;
    // A writer error explains a failed send: report it first.
    let report = report?;
    recorded?;
    sent?;
    let summary = Summary {
        unwritten: report.unwritten,
        disk_full: report.disk_full,
        deleted_files: report.deleted,
        deleted_bytes: report.deleted_bytes,
        ..Summary::new(
            report.rows,
            rec.segments,
            report.files,
            rec.started.map_or(0.0, |t| t.elapsed().as_secs_f64()),
        )
    };
    // The files are closed by now: a closed stdout loses only the summary (a quiet end,
    // see `armd_client::out`).
    if args.json {
        armd_client::outln!("{}", summary.json())
    } else {
        armd_client::out!("{}", summary.text())
    }
    .map_err(Error::Stdout)
}

enum Followed {
    /// Stop requested or duration reached.
    Stopped,
    /// The daemon's publisher is gone.
    Gone,
}

struct Recorder<'a> {
    args: &'a RecordArgs,
    /// Where the daemon is, for messages ("prefix `arm/`", "robot `arm1` via tcp/…").
    place: String,
    stop: Arc<AtomicBool>,
    tx: Option<SyncSender<ToWriter>>,
    tracker: Tracker,
    decimator: Decimator,
    segments: Vec<SegmentStats>,
    /// Whether the current connection's samples belong to `segments.last()`.
    in_segment: bool,
    batch: Vec<State>,
    started: Option<Instant>,
    deadline: Option<Instant>,
}

impl Recorder<'_> {
    fn stopping(&self) -> bool {
        self.stop.load(Ordering::Relaxed) || self.deadline.is_some_and(|d| Instant::now() >= d)
    }

    /// Sleeps `d`, in slices, returning early when a stop is requested.
    fn sleep(&self, d: Duration) {
        let end = Instant::now() + d;
        while !self.stopping() {
            let left = end.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return;
            }
            std::thread::sleep(left.min(Duration::from_millis(50)));
        }
    }

    fn record(&mut self) -> Result<(), Error> {
        while !self.stopping() {
            let Some((conn, sub)) = self.connect()? else {
                return Ok(());
            };
            if self.started.is_none() {
                let now = Instant::now();
                self.started = Some(now);
                self.deadline = self.args.duration.map(|s| now + Duration::from_secs_f64(s));
            }
            match self.follow(sub.as_ref())? {
                Followed::Stopped => return Ok(()),
                Followed::Gone => {
                    drop(sub);
                    let place = conn.place();
                    drop(conn);
                    match self.segments.last() {
                        Some(seg) if self.in_segment => {
                            eprintln!(
                                "arm-logger: armd on {place} is gone: segment {} closed after \
                                 seq {}; waiting for it to return",
                                seg.segment, seg.last_seq
                            );
                            self.send_batch()?;
                            self.send(ToWriter::EndSegment)?;
                        }
                        // Connected to a dead daemon's leftovers, and never got a sample.
                        None if !self.args.wait => return Err(self.gone_unheard()),
                        _ => {}
                    }
                    self.in_segment = false;
                }
            }
        }
        Ok(())
    }

    /// Connects, retrying every [`RETRY`] while no daemon runs (at the start only with
    /// `--wait`). `None` when stopped while waiting.
    #[allow(clippy::type_complexity)]
    fn connect(&mut self) -> Result<Option<(Box<dyn Link>, Box<dyn StateFeed>)>, Error> {
        let first = self.segments.is_empty();
        let mut waiting_said = false;
        let mut last_error = String::new();
        loop {
            if self.stopping() {
                return Ok(None);
            }
            match self.open() {
                Ok(ports) => return Ok(Some(ports)),
                Err(Refused {
                    error,
                    absent: true,
                }) if first && !self.args.wait => return Err(error),
                Err(Refused {
                    error,
                    absent: false,
                }) if first => return Err(error),
                Err(Refused { absent: true, .. }) => {
                    if first && !waiting_said {
                        eprintln!("arm-logger: waiting for armd on {}", self.place);
                        waiting_said = true;
                    }
                }
                // While a daemon restarts its services may be half there: retry, and say
                // why once.
                Err(Refused { error, .. }) => {
                    let e = error.to_string();
                    if e != last_error {
                        eprintln!("arm-logger: {e} (retrying)");
                        last_error = e;
                    }
                }
            }
            self.sleep(RETRY);
        }
    }

    /// One attempt: the link and its state subscriber.
    #[allow(clippy::type_complexity)]
    fn open(&self) -> Result<(Box<dyn Link>, Box<dyn StateFeed>), Refused> {
        let buffer = self.args.buffer as usize;
        #[cfg(feature = "remote")]
        if self.args.remote.remote.is_some() {
            // A session that does not open: nothing answers at the endpoint (yet).
            let conn = armd_remote::Remote::connect(&self.args.remote, CLIENT_NAME).map_err(
                |e| match e {
                    // A bad configuration is bad input, not a bridge that is not there yet.
                    armd_client::ConnectError::RemoteConfig(m) => Refused {
                        error: armd_client::exit::input_error(m).into(),
                        absent: false,
                    },
                    e => Refused {
                        error: e.into(),
                        absent: true,
                    },
                },
            )?;
            let sub = conn.states(buffer).map_err(|e| Refused {
                error: e.into(),
                absent: false,
            })?;
            // The session opened, but no arm-zenoh serves this robot there (the bridge
            // exits with its daemon and is restarted with the next one).
            if !sub.has_publisher() {
                return Err(Refused {
                    error: Error::NoBridge(self.place.clone()),
                    absent: true,
                });
            }
            return Ok((Box::new(conn), sub));
        }
        let conn = Connection::connect(&self.args.prefix, CLIENT_NAME)?;
        let sub = conn.states(buffer)?;
        Ok((Box::new(conn), sub))
    }

    /// The daemon went away before its first sample (without `--wait`).
    fn gone_unheard(&self) -> Error {
        if remote(self.args) {
            Error::BridgeGone(self.place.clone())
        } else {
            ConnectError::NoDaemon {
                prefix: self.args.prefix.clone(),
            }
            .into()
        }
    }

    /// Drains the subscriber every poll until stopped or the daemon is gone.
    fn follow(&mut self, sub: &dyn StateFeed) -> Result<Followed, Error> {
        let poll = Duration::from_millis(self.args.poll_ms);
        // The most the daemon offers (armd: 256); a remote ring may hold more.
        let mut received: Vec<State> = Vec::with_capacity((self.args.buffer as usize).min(1024));
        let mut next_poll = Instant::now();
        let mut last_sample = Instant::now();
        let mut last_check = Instant::now();
        let mut stall_said = false;
        self.tracker.reset();
        loop {
            next_poll += poll;
            let now = Instant::now();
            if next_poll > now {
                std::thread::sleep(next_poll - now);
            } else {
                // Behind (the machine was busy): poll now and keep the period from here.
                next_poll = now;
            }
            // Decided before the drain, so that the last drain takes everything up to now.
            let stopping = self.stopping();
            received.clear();
            sub.drain(&mut |s| received.push(*s));
            for s in &received {
                self.take(s)?;
            }
            self.send_batch()?;
            if stopping {
                return Ok(Followed::Stopped);
            }
            let now = Instant::now();
            if !received.is_empty() {
                last_sample = now;
                stall_said = false;
            } else if now - last_sample >= SILENCE && now - last_check >= RETRY {
                last_check = now;
                if !sub.has_publisher() {
                    return Ok(Followed::Gone);
                }
                if !stall_said {
                    eprintln!(
                        "arm-logger: no state from armd for {} ms (stalled?)",
                        (now - last_sample).as_millis()
                    );
                    stall_said = true;
                }
            }
        }
    }

    /// One received sample.
    fn take(&mut self, s: &State) -> Result<(), Error> {
        let step = self.tracker.observe(s);
        if !self.in_segment || step == Step::Restart {
            self.begin_segment(s)?;
        } else if let Step::Gap { from, to, lost } = step {
            eprintln!("arm-logger: gap: seq {from}..{to}, {lost} samples lost");
            let seg = self.segments.last_mut().expect("in a segment");
            seg.gaps += 1;
            seg.missing += lost;
        }
        let seg = self.segments.last_mut().expect("in a segment");
        seg.take(s);
        if self.decimator.keep(s) {
            self.batch.push(*s);
        } else {
            seg.decimated += 1;
        }
        Ok(())
    }

    fn begin_segment(&mut self, s: &State) -> Result<(), Error> {
        if s.protocol_version != PROTOCOL_VERSION {
            return Err(Error::Protocol {
                daemon: s.protocol_version,
                logger: PROTOCOL_VERSION,
            });
        }
        let n = self.segments.len() as u32 + 1;
        if n == 1 {
            eprintln!("arm-logger: segment 1: recording from seq {}", s.seq);
        } else {
            eprintln!(
                "arm-logger: daemon restarted: segment {n} from seq {}",
                s.seq
            );
        }
        // The samples before this one belong to the previous segment.
        self.send_batch()?;
        self.send(ToWriter::Segment(n))?;
        self.segments.push(SegmentStats::new(n, s.seq));
        self.decimator.reset();
        self.in_segment = true;
        Ok(())
    }

    fn send_batch(&mut self) -> Result<(), Error> {
        if self.batch.is_empty() {
            return Ok(());
        }
        let batch = std::mem::take(&mut self.batch);
        self.send(ToWriter::Samples(batch))
    }

    fn send(&self, msg: ToWriter) -> Result<(), Error> {
        let tx = self.tx.as_ref().expect("the writer runs while recording");
        // Fails only when the writer thread ended on an error, which `run` reports.
        tx.send(msg).map_err(|_| Error::WriterStopped)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(seq: u64) -> State {
        State {
            seq,
            ..State::default()
        }
    }

    #[test]
    fn steps() {
        let mut t = Tracker::default();
        assert_eq!(t.observe(&at(5)), Step::First);
        assert_eq!(t.observe(&at(6)), Step::Next);
        assert_eq!(
            t.observe(&at(10)),
            Step::Gap {
                from: 7,
                to: 9,
                lost: 3
            }
        );
        assert_eq!(
            t.observe(&at(12)),
            Step::Gap {
                from: 11,
                to: 11,
                lost: 1
            }
        );
        assert_eq!(t.observe(&at(0)), Step::Restart);
        assert_eq!(t.observe(&at(1)), Step::Next);
        assert_eq!(
            t.observe(&at(1)),
            Step::Restart,
            "a repeated seq is not this run's"
        );
        let mut s = at(2);
        s.overruns = 5;
        assert_eq!(t.observe(&s), Step::Next);
        // A new run that already counted past the old one's seq: its overruns started anew.
        let mut s = at(500);
        s.overruns = 0;
        assert_eq!(t.observe(&s), Step::Restart);
        t.reset();
        assert_eq!(t.observe(&at(3)), Step::First);
    }

    /// Drops samples pseudo-randomly (like an overflowing buffer) and checks that what
    /// was kept plus what was reported missing is exactly the range.
    #[test]
    fn kept_plus_reported_missing_is_the_whole_range() {
        let mut x: u64 = 0x9e37_79b9_7f4a_7c15;
        for _ in 0..50 {
            let mut t = Tracker::default();
            let (mut kept, mut missing, mut first, mut last) = (0u64, 0u64, None, 0u64);
            for seq in 1000..6000u64 {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                if x % 5 == 1 {
                    continue;
                }
                match t.observe(&at(seq)) {
                    Step::First => first = Some(seq),
                    Step::Next => {}
                    Step::Gap { from, to, lost } => {
                        assert_eq!(to - from + 1, lost);
                        missing += lost;
                    }
                    Step::Restart => panic!("no restart"),
                }
                kept += 1;
                last = seq;
            }
            assert_eq!(kept + missing, last - first.unwrap() + 1);
        }
    }
}
