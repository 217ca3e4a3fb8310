//! A bounded soak: the real `armd` on the simulated plant for `ARMD_SOAK_S` seconds
//! (default 120), tracking the report's circle and figure-eight back to back (`arm-traj`,
//! one lap after another), with a monitor (`armctl watch`) and a logger (`arm-logger`)
//! attached all along. It checks that
//! - memory stays flat: the daemon's resident set (`VmRSS`), sampled every second, grows by
//!   less than [`RSS_GROWTH_BOUND`] after the warm-up, and is not still growing at the end;
//! - the counters agree: every state sample arrives in sequence (our subscriber and the
//!   logger's files), `Diagnostics.cycles` is the number of states published, setpoints
//!   accepted plus rejected equal those the clients sent, and no counter ever goes back;
//! - no deadline is missed because of the daemon's own work (see [`Overrun`]), judged on
//!   the control thread's CPU time per cycle (`cycle_cpu_ns`).
//!
//! `ARMD_SOAK_S=3600 cargo test -p armd-tests --test soak -- --nocapture` for an hour.

use armd_client::Connection;
use armd_ipc_types::{Diagnostics, State};
use armd_tests::daemon::Armd;
use armd_tests::{bin, read_csv, scratch_dir, stderr, stdout};
use serde_json::Value;
use std::collections::VecDeque;
use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Growth of the daemon's resident set allowed after the warm-up. A leak of one small
/// allocation per cycle (16 bytes at 1 kHz) would pass it in about 30 s.
const RSS_GROWTH_BOUND_KIB: u64 = 512;
/// Allowed rise of the last quarter's peak over the first quarter's (after the warm-up):
/// a few pages of allocator noise, far below what any steady leak adds over the run.
const RSS_TREND_BOUND_KIB: u64 = 64;
/// The period of the shipped configuration (loop.rate_hz = 1000).
const PERIOD_NS: u64 = 1_000_000;

fn soak_s() -> u64 {
    match std::env::var("ARMD_SOAK_S") {
        Ok(v) => v
            .parse()
            .unwrap_or_else(|_| panic!("ARMD_SOAK_S must be whole seconds, got {v:?}")),
        Err(_) => 120,
    }
}

/// `VmRSS` of `pid`, KiB.
fn rss_kib(pid: u32) -> u64 {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).expect("proc status");
    let line = status
        .lines()
        .find(|l| l.starts_with("VmRSS:"))
        .expect("VmRSS line");
    line.split_whitespace().nth(1).unwrap().parse().unwrap()
}

/// Why a deadline was missed, from two consecutive states `a` (cycle k−1) and `b` (k).
///
/// `b.overruns > a.overruns` means the ticker skipped deadlines before cycle k: cycle k−1
/// ended after the deadline of cycle k. Cycle k−1 woke `a.wake_latency_ns` after its
/// deadline and then ran for `b.cycle_ns` of wall-clock time (each state carries the
/// *previous* cycle's times), of which `b.cycle_cpu_ns` was the control thread's own CPU
/// time; it ended at about `deadline + wake_latency + cycle_ns`, and missed the next
/// deadline when that exceeds one period. The cause is the daemon's own if
/// `b.cycle_cpu_ns > period`: its own work alone, without any preemption, would have
/// missed the next deadline even after a punctual wake-up. Otherwise the machine took the
/// CPU away: before the cycle (wake-up latency), in mid-cycle (`cycle_ns` well above
/// `cycle_cpu_ns`: preemption, or the host stalling the vCPU), or in the few instructions
/// between the end of the measured cycle and the next sleep.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Overrun {
    Daemon,
    Host,
}

fn overrun(a: &State, b: &State) -> Option<Overrun> {
    if b.overruns == a.overruns {
        return None;
    }
    Some(if u64::from(b.cycle_cpu_ns) > PERIOD_NS {
        Overrun::Daemon
    } else {
        Overrun::Host
    })
}

/// The trajectory client: laps of the circle and the figure-eight, one `arm-traj` run
/// after another, until told to stop. Totals of what the runs reported.
#[derive(Debug, Default)]
struct TrajTotals {
    runs: u64,
    setpoints: u64,
    rejected: u64,
    failures: Vec<String>,
}

fn trajectories(prefix: String, cfg: String, stop: Arc<AtomicBool>) -> JoinHandle<TrajTotals> {
    std::thread::spawn(move || {
        let mut t = TrajTotals::default();
        while !stop.load(Ordering::Acquire) {
            let kind = if t.runs % 2 == 0 {
                "circle"
            } else {
                "infinity"
            };
            let out = Command::new(bin("arm-traj"))
                .args(["--prefix", &prefix, "--config", &cfg, "--json", "--enable"])
                .arg(kind)
                .output()
                .expect("spawn arm-traj");
            t.runs += 1;
            // A run that failed still reports what it sent (the daemon counted it too).
            if let Ok(r) = serde_json::from_str::<Value>(&stdout(&out)) {
                t.setpoints += r["points"].as_u64().expect("points");
                t.rejected += r["rejected"].as_u64().expect("rejected");
            }
            if !out.status.success() {
                t.failures.push(format!(
                    "{kind}: {}\n{}\n{}",
                    out.status,
                    stdout(&out),
                    stderr(&out)
                ));
            }
        }
        t
    })
}

/// A client process whose stdout is collected; killed when dropped.
struct Client {
    child: Child,
    out: Option<JoinHandle<String>>,
}

impl Client {
    fn spawn(name: &str, args: &[&str]) -> Client {
        let mut child = Command::new(bin(name))
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap_or_else(|e| panic!("spawn {name}: {e}"));
        let pipe = child.stdout.take().unwrap();
        let out = std::thread::spawn(move || {
            let mut all = String::new();
            for line in BufReader::new(pipe).lines().map_while(Result::ok) {
                all.push_str(&line);
                all.push('\n');
            }
            all
        });
        Client {
            child,
            out: Some(out),
        }
    }

    fn alive(&mut self) -> bool {
        self.child.try_wait().unwrap().is_none()
    }

    /// SIGINT, then the exit status and everything it printed.
    fn interrupt(mut self) -> (std::process::ExitStatus, String) {
        armd_tests::signal(self.child.id(), libc::SIGINT);
        let status = self.child.wait().unwrap();
        (status, self.out.take().unwrap().join().unwrap())
    }
}

impl Drop for Client {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Everything the test's own subscribers saw.
#[derive(Default)]
struct Seen {
    states: u64,
    first_seq: Option<u64>,
    last: Option<State>,
    gaps: u64,
    /// States in those gaps.
    lost: u64,
    host_overruns: u64,
    daemon_overruns: Vec<(State, State)>,
    /// (t_ns, seq) of recent states, to find the state of each diagnostics sample.
    recent: VecDeque<(u64, u64)>,
    diagnostics: u64,
    last_diag: Option<Diagnostics>,
    worst_cycle_ns: u64,
    worst_cycle_cpu_ns: u64,
    /// Every cycle's CPU time and wall-clock time, ns (a two-minute soak holds 120 000 of
    /// each: 1.4 MB).
    cycle_cpu_ns: Vec<u32>,
    cycle_ns: Vec<u64>,
}

impl Seen {
    fn state(&mut self, s: &State) {
        if let Some(a) = self.last {
            assert!(s.t_ns > a.t_ns, "time went back: {a:?} → {s:?}");
            assert!(s.overruns >= a.overruns && s.setpoints_rejected >= a.setpoints_rejected);
            if s.seq == a.seq + 1 {
                match overrun(&a, s) {
                    Some(Overrun::Daemon) => self.daemon_overruns.push((a, *s)),
                    Some(Overrun::Host) => self.host_overruns += s.overruns - a.overruns,
                    None => {}
                }
            } else {
                self.gaps += 1;
                self.lost += s.seq - a.seq - 1;
            }
        }
        self.first_seq.get_or_insert(s.seq);
        self.worst_cycle_ns = self.worst_cycle_ns.max(s.cycle_ns);
        self.worst_cycle_cpu_ns = self.worst_cycle_cpu_ns.max(u64::from(s.cycle_cpu_ns));
        self.cycle_cpu_ns.push(s.cycle_cpu_ns);
        self.cycle_ns.push(s.cycle_ns);
        self.last = Some(*s);
        self.states += 1;
        self.recent.push_back((s.t_ns, s.seq));
        if self.recent.len() > 4096 {
            self.recent.pop_front();
        }
    }

    fn diagnostics(&mut self, d: &Diagnostics) {
        if let Some(p) = self.last_diag {
            monotonic(&p, d);
        }
        // Published by the cycle whose state has the same deadline, after that state.
        if let Some(&(_, seq)) = self.recent.iter().find(|(t, _)| *t == d.t_ns) {
            assert_eq!(d.cycles, seq + 1, "cycles vs the state published: {d:?}");
            self.diagnostics += 1;
        }
        self.last_diag = Some(*d);
    }
}

/// No counter of the diagnostics goes back.
fn monotonic(p: &Diagnostics, d: &Diagnostics) {
    let scalars = |x: &Diagnostics| {
        [
            x.t_ns,
            x.cycles,
            x.overruns,
            x.setpoints_accepted,
            x.setpoint_timeouts,
            x.commands_ok,
            x.commands_refused,
            x.events_dropped,
            x.latency_max_ns,
            x.cycle_max_ns,
            x.cycle_cpu_max_ns,
            x.points_accepted,
            x.points_lost,
            x.traj_underruns,
            x.traj_completed,
        ]
    };
    let arrays = |x: &Diagnostics| {
        let mut v = x.setpoints_rejected.to_vec();
        v.extend(x.latency_hist);
        v.extend(x.cycle_hist);
        v.extend(x.cycle_cpu_hist);
        v.extend(x.points_rejected);
        v
    };
    let back = |a: &[u64], b: &[u64]| a.iter().zip(b).any(|(a, b)| b < a);
    assert!(
        !back(&scalars(p), &scalars(d)) && !back(&arrays(p), &arrays(d)),
        "a diagnostics counter went back:\n{p:?}\n{d:?}"
    );
}

/// The RSS verdict over samples taken once a second: growth after the warm-up, and the
/// rise of the last quarter's peak over the first quarter's.
fn rss_growth(samples: &[u64], warm: usize) -> (u64, u64) {
    let after = &samples[warm..];
    let base = after[0];
    let growth = after.iter().max().unwrap().saturating_sub(base);
    let q = (after.len() / 4).max(1);
    let first = after[..q].iter().max().unwrap();
    let last = after[after.len() - q..].iter().max().unwrap();
    (growth, last.saturating_sub(*first))
}

#[test]
fn a_long_run_keeps_memory_flat_and_counters_consistent_and_no_overrun_is_the_daemons() {
    let soak = soak_s();
    let dir = scratch_dir("soak");
    // Setpoint streams end only when arm-traj ends them: a client descheduled for a few
    // tens of milliseconds on this shared machine must not turn into a setpoint timeout
    // (the timeout is tested elsewhere; this test is about staying power).
    let cfg = dir.join("armd.toml");
    std::fs::write(&cfg, "[daemon]\nsetpoint_timeout_ms = 1000\n").unwrap();
    let cfg = cfg.to_str().unwrap().to_string();
    // Started as shipped: the control thread SCHED_FIFO, pinned, where permitted.
    let armd = Armd::start("soak", &["--config", &cfg]);
    let pid = armd.child.id();
    match armd.control_thread_policy() {
        Some(p) => eprintln!("soak: control thread SCHED_FIFO {p}"),
        None => eprintln!("soak: SCHED_FIFO not permitted: the loop runs at normal priority"),
    }
    let conn = Connection::connect(&armd.prefix, "soak").unwrap();
    let states = conn.state_subscriber().unwrap();
    let diags = conn.diagnostics_subscriber().unwrap();
    let logs = dir.join("logs");
    let mut logger = Client::spawn(
        "arm-logger",
        &[
            "--prefix",
            &armd.prefix,
            "--out",
            logs.to_str().unwrap(),
            "--format",
            "csv",
            "--json",
        ],
    );
    let mut monitor = Client::spawn("armctl", &["watch", "--prefix", &armd.prefix, "--json"]);
    let stop = Arc::new(AtomicBool::new(false));
    let traj = trajectories(armd.prefix.clone(), cfg.clone(), Arc::clone(&stop));

    let mut seen = Seen::default();
    let mut rss = Vec::new();
    let start = Instant::now();
    let mut next_rss = start;
    while start.elapsed() < Duration::from_secs(soak) {
        states.drain(|s| seen.state(s));
        while let Some(d) = diags.next(Duration::ZERO) {
            seen.diagnostics(&d);
        }
        if Instant::now() >= next_rss {
            rss.push(rss_kib(pid));
            next_rss += Duration::from_secs(1);
            assert!(monitor.alive() && logger.alive(), "a client died");
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    stop.store(true, Ordering::Release);
    // The trajectory thread ends with its current run (up to ~12 s): keep draining, or our
    // subscriber's 256-sample buffer overflows meanwhile (it did: 7 343 states lost).
    while !traj.is_finished() {
        states.drain(|s| seen.state(s));
        while let Some(d) = diags.next(Duration::ZERO) {
            seen.diagnostics(&d);
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    let totals = traj.join().unwrap();
    // The last setpoints have been taken once a diagnostics sample from a later cycle
    // arrives; states keep being checked meanwhile.
    let ended = conn
        .state_subscriber()
        .unwrap()
        .fresh(Duration::from_secs(1));
    let end_t = ended.expect("state after the runs").t_ns;
    let last = loop {
        states.drain(|s| seen.state(s));
        if let Some(d) = diags.next(Duration::from_millis(50)) {
            seen.diagnostics(&d);
            if d.t_ns > end_t + 50_000_000 {
                break d;
            }
        }
    };
    let (logger_status, summary) = logger.interrupt();
    let (_, watched) = monitor.interrupt();
    let status = {
        let mut armd = armd;
        armd.terminate()
    };

    let warm = (rss.len() / 6).clamp(5, 30).min(rss.len() - 1);
    let (growth, trend) = rss_growth(&rss, warm);
    // arm-traj sends trajectory points into the daemon's buffer.
    let rejected: u64 = last.points_rejected.iter().sum();
    eprintln!(
        "soak {soak} s: {} states, {} diagnostics; {} arm-traj runs, {} setpoints sent, \
         {} accepted, {rejected} rejected; overruns {} (host {}, daemon {}); worst cycle \
         {} µs CPU, {} µs wall-clock, worst wake-up {} µs; RSS {} → {} KiB (growth \
         {growth} KiB after {warm} s, trend {trend} KiB); monitor printed {} lines",
        seen.states,
        seen.diagnostics,
        totals.runs,
        totals.setpoints,
        last.points_accepted,
        last.overruns,
        seen.host_overruns,
        seen.daemon_overruns.len(),
        seen.worst_cycle_cpu_ns / 1000,
        seen.worst_cycle_ns / 1000,
        last.latency_max_ns / 1000,
        rss[0],
        rss[rss.len() - 1],
        watched.lines().count(),
    );
    eprintln!(
        "rejections by reason {:?}; commands ok {}; the daemon's own overruns (seq, \
         cycle_cpu_ns, cycle_ns, wake_latency_ns of the cycle before): {:?}",
        last.points_rejected,
        last.commands_ok,
        seen.daemon_overruns
            .iter()
            .take(10)
            .map(|(a, b)| (b.seq, b.cycle_cpu_ns, b.cycle_ns, a.wake_latency_ns))
            .collect::<Vec<_>>()
    );
    assert_eq!(status.code(), Some(0), "armd's exit");
    assert!(totals.failures.is_empty(), "{:#?}", totals.failures);
    assert!(totals.runs >= 2, "{totals:?}");

    // Memory.
    assert!(
        growth < RSS_GROWTH_BOUND_KIB,
        "RSS grew {growth} KiB after the warm-up: {rss:?}"
    );
    assert!(
        trend <= RSS_TREND_BOUND_KIB,
        "RSS still rising at the end ({trend} KiB): {rss:?}"
    );

    // Counters.
    // The daemon's sequence is whole (cycles = seq + 1, checked above on every diagnostics
    // sample); what this test's own subscriber misses is this process being descheduled
    // longer than the 256-sample buffer. Rare, or the daemon's publishing is in question.
    let first = seen.first_seq.unwrap();
    assert_eq!(seen.states + seen.lost, seen.last.unwrap().seq - first + 1);
    assert!(
        seen.gaps <= 2 && seen.lost * 1000 <= seen.states,
        "our subscriber lost {} states in {} gaps of {}",
        seen.lost,
        seen.gaps,
        seen.states
    );
    assert!(
        seen.diagnostics as f64 >= soak as f64 * 9.0,
        "{}",
        seen.diagnostics
    );
    assert_eq!(
        last.points_accepted + rejected,
        totals.setpoints,
        "every point sent was taken and counted"
    );
    assert_eq!(rejected, totals.rejected);
    assert_eq!((last.setpoint_timeouts, last.events_dropped), (0, 0));
    assert_eq!(last.commands_refused, 0, "{last:?}");

    // Overruns. The host's are reported. The daemon's own: a cycle whose CPU time alone
    // exceeds the period. Its work is judged by its CPU time (`cycle_cpu_ns`), which leaves
    // out the time the thread was preempted: the wall-clock time (`cycle_ns`) includes
    // that, and is printed beside.
    //
    // On a VM the CPU time is not the daemon's alone either: in bursts every part of a
    // cycle runs 10–30× slower at once, the pure arithmetic (building the State sample,
    // normally ~1 µs) as much as the iceoryx2 calls. Measured 2026-12-22 by timing each
    // step of the cycle: 1.4 % of the cycles took over 80 µs of CPU with two minutes of
    // trajectories, p99.9 of the CPU time 209–404 µs from run to run, and the untouched
    // 9ba72de measured the same on that machine (p99.9 313 µs), where an earlier machine
    // gave 64 µs. So the tail is the machine's, and the bounds sit where its bursts do not
    // reach but a regression of the daemon's would: p50 under a tenth of the period (a
    // cycle that did more work every time; measured 23–33 µs), p99 under a quarter (work
    // added to one cycle in a hundred, as the diagnostics cycle is; measured ~100 µs), and
    // cycles whose CPU time alone exceeds the period at most one in 2 000 (seen: 0–9 in
    // 130 000, all inside the machine's stalls; a cycle that blocked every few hundred
    // cycles would cross it). p99.9 is printed, for the record.
    let p = |v: &[u64], q: f64| v[((v.len() - 1) as f64 * q) as usize];
    let mut cpu: Vec<u64> = seen.cycle_cpu_ns.iter().map(|&c| u64::from(c)).collect();
    cpu.sort_unstable();
    let mut wall = std::mem::take(&mut seen.cycle_ns);
    wall.sort_unstable();
    let (p50, p99) = (p(&cpu, 0.5), p(&cpu, 0.99));
    eprintln!(
        "cycle CPU p50 {} µs, p99 {} µs, p99.9 {} µs, max {} µs; wall-clock p50 {} µs, \
         p99.9 {} µs, max {} µs",
        p50 / 1000,
        p99 / 1000,
        p(&cpu, 0.999) / 1000,
        p(&cpu, 1.0) / 1000,
        p(&wall, 0.5) / 1000,
        p(&wall, 0.999) / 1000,
        p(&wall, 1.0) / 1000,
    );
    assert!(
        p50 < PERIOD_NS / 10,
        "the daemon's cycle CPU time p50 is {p50} ns, a tenth of the period is {} ns",
        PERIOD_NS / 10
    );
    assert!(
        p99 < PERIOD_NS / 4,
        "the daemon's cycle CPU time p99 is {p99} ns, a quarter of the period is {} ns",
        PERIOD_NS / 4
    );
    assert!(
        seen.daemon_overruns.len() as u64 <= seen.states / 2_000,
        "{} deadlines missed by cycles whose CPU time exceeded the period in {} cycles: {:#?}",
        seen.daemon_overruns.len(),
        seen.states,
        seen.daemon_overruns
    );

    // The logger: every sample recorded, in order, in files that hold just those.
    assert!(logger_status.success(), "arm-logger: {logger_status}");
    logged_every_sample(&summary);
    // The monitor printed all along (10 lines a second).
    assert!(watched.lines().count() as f64 >= soak as f64 * 5.0);
}

/// The logger's summary: one segment, no gap, and the CSV files hold exactly its samples
/// with contiguous sequence numbers.
fn logged_every_sample(summary: &str) {
    let s: Value = serde_json::from_str(summary).expect("logger's JSON summary");
    assert_eq!(
        (s["gaps"].as_u64(), s["restarts"].as_u64()),
        (Some(0), Some(0)),
        "{s}"
    );
    let samples = s["samples"].as_u64().unwrap();
    let mut rows = 0u64;
    let mut prev: Option<f64> = None;
    for f in s["files"].as_array().unwrap() {
        let text = std::fs::read_to_string(f.as_str().unwrap()).unwrap();
        let (header, data) = read_csv(&text);
        let seq = armd_tests::col(&header, "seq");
        for r in data {
            if let Some(p) = prev {
                assert_eq!(r[seq], p + 1.0, "logged seq");
            }
            prev = Some(r[seq]);
            rows += 1;
        }
    }
    assert_eq!(rows, samples, "{s}");
}
