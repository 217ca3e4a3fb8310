//! Robustness: the daemon as shipped (config defaults: SCHED_FIFO, pinned, memory locked)
//! with clients at normal priority on a machine that is busy or that stops them.
//!
//! - Load: `arm-traj --json circle --period 3` (a 3 s lap and 1 s of speed ramps, from
//!   rest on the circle) with 0, 1 and 2 CPU-bound processes beside it, alternated run by run so that the machine's drift
//!   hits every case alike: completion, tracking RMS, underruns, faults.
//! - Stalls: arm-traj SIGSTOPped on the circle proper for 100 and 500 ms with its default
//!   2 s look-ahead (the run completes and the desired path stays on the circle), and with
//!   a 0.2 s look-ahead until the daemon reports the underrun (no fault, a smooth stop).
//! - Serial: `armctl move --wait` on the serial plant (`arm-vdev`'s pseudo-terminal) with
//!   2 busy processes: faults and the link's counters, with the device at SCHED_FIFO (as a
//!   board answers, in time) beside the same with the device at normal priority.
//!
//! Every figure comes from what the daemon published (its state stream, recorded in this
//! process, its events and diagnostics) and arm-traj's JSON report; no assertion assumes
//! that two processes run at the same time.

use crate::procs::{self, Proc};
use crate::report::{self, Row};
use crate::serial::{self, Vdev};
use crate::stats::percentile;
use armd_client::{
    check, command, fault_names, Connection, DiagnosticsSubscriber, EventSubscriber,
};
use armd_ipc_types::{CommandCode, Diagnostics, Event, EventKind, Mode, State};
use serde_json::Value;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// How much the section measures.
#[derive(Debug, Clone, Copy)]
pub struct Settings {
    /// Circle runs per load case (0, 1, 2 busy processes).
    pub runs: usize,
    /// Runs per stall case.
    pub stall_runs: usize,
    /// Moves on the serial plant.
    pub moves: usize,
}

/// One lap of the report's circle, s: short, so that the load cases' runs fit in minutes.
/// The path adds its 1 s of speed ramps (it starts and ends at rest on the circle's top).
const PERIOD_S: f64 = 3.0;
/// The report's circle: centre and radius, in (x–z plane, y = 0).
const CENTRE_IN: [f64; 3] = [10.0, 0.0, 8.0];
const RADIUS_IN: f64 = 4.0;
/// The path check's tolerance, in.
const ON_CIRCLE_IN: f64 = 1e-6;
/// The target on the RMS with 2 busy processes against none.
const RMS_LIMIT: f64 = 1.1;
/// Margin over `limits.qdd_max_rad_s2` allowed to the stop's deceleration.
const STOP_MARGIN: f64 = 1.05;
/// Load cases: CPU-bound processes beside the daemon.
const LOADS: [usize; 3] = [0, 1, 2];
/// The busy processes start this long before arm-traj, to be spinning when it starts.
const SPIN_UP: Duration = Duration::from_millis(100);
/// A stall starts this long after the daemon starts tracking. The runs after the first
/// start where the last one ended, on the circle at rest (no lead-in), and trajectory time
/// 0 comes up to 0.25 s after tracking starts: about 1.75 s into the 4 s path.
const STALL_AFTER_NS: u64 = 2_000_000_000;
/// Stall lengths with the default look-ahead.
const STALLS_MS: [u64; 2] = [100, 500];
/// The short look-ahead of the underrun case, s.
const SHORT_LOOKAHEAD: &str = "0.2";
/// The serial moves: a tour of points around the circle's centre, 2 s each.
const MOVES_IN: [[f64; 3]; 5] = [
    [13.5, 0.0, 8.0],
    [10.0, 0.0, 12.0],
    [6.5, 2.0, 8.0],
    [10.0, -2.0, 4.5],
    [12.0, 0.0, 10.0],
];
const MOVE_S: f64 = 2.0;
/// arm-traj is given this long per run before it is killed (a lap takes about 5 s).
const RUN_TIMEOUT: Duration = Duration::from_secs(60);
const START_TIMEOUT: Duration = Duration::from_secs(10);
const REPLY: Duration = Duration::from_secs(1);

/// The section's rows; on failure a warning in `ctx` and the rows measured so far.
pub fn rows(prefix: &str, s: Settings, ctx: &mut Vec<String>) -> Vec<Row> {
    let Some(bins) = Binaries::find() else {
        ctx.push("robustness: not measured: no arm-traj, armctl or arm-vdev binary".into());
        return Vec::new();
    };
    ctx.push(format!(
        "robustness: load average at start {}",
        crate::context::load_average()
    ));
    ctx.push(format!(
        "robustness: armd as shipped (config defaults: rt.priority 80, rt.cpu 1, mlock); \
         arm-traj and armctl at normal priority, unpinned; arm-vdev unpinned, at SCHED_FIFO \
         {DEVICE_FIFO} and at normal priority; busy processes `sh -c \
         'while :; do :; done'` at normal priority, unpinned; circle --period {PERIOD_S} \
         after a first run from the hanging pose that is not counted"
    ));
    let mut rows = Vec::new();
    let mut took = Vec::new();
    let step = |name: &str, ctx: &mut Vec<String>, f: &mut dyn FnMut(&mut Vec<String>)| {
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| f(ctx)));
        if let Err(e) = r {
            let msg = e
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| e.downcast_ref::<&str>().map(|m| m.to_string()))
                .unwrap_or_else(|| "panic".into());
            ctx.push(format!("WARNING robustness, {name}: aborted: {msg}"));
        }
    };
    step("sim", ctx, &mut |ctx| {
        let mut b = Bench::start(prefix, &bins, &[]);
        ctx.push(format!("robustness: armd-rt {}", b.rt_thread()));
        // The first start joins the circle from the hanging pose (a lead-in of several
        // seconds); the runs after it start where the last one ended, at rest on the
        // circle's start (no lead-in).
        let first = b.traj(&[], None);
        if !first.run.completed() {
            ctx.push(format!(
                "WARNING robustness: the first run (not counted) failed: {}",
                first.run.error()
            ));
        }
        let t = Instant::now();
        rows.extend(load(&mut b, s.runs, ctx));
        took.push(format!("load {:.0} s", t.elapsed().as_secs_f64()));
        let t = Instant::now();
        rows.extend(stalls(&mut b, s.stall_runs, ctx));
        rows.extend(underruns(&mut b, s.stall_runs, ctx));
        took.push(format!("stalls {:.0} s", t.elapsed().as_secs_f64()));
        b.stop();
    });
    step("serial", ctx, &mut |ctx| {
        let t = Instant::now();
        rows.extend(serial_moves(prefix, &bins, s.moves, ctx));
        took.push(format!("serial {:.0} s", t.elapsed().as_secs_f64()));
    });
    ctx.push(format!("robustness: took {}", took.join(", ")));
    rows
}

/// The client binaries, next to the daemon's (built by `prepare`).
struct Binaries {
    traj: PathBuf,
    armctl: PathBuf,
    vdev: PathBuf,
}

impl Binaries {
    fn find() -> Option<Self> {
        let armd = crate::release_bin("armd");
        let traj = armd.with_file_name("arm-traj");
        let armctl = armd.with_file_name("armctl");
        let ok = |p: &Path| procs::succeeds(p, &["--version"]);
        let vdev = serial::vdev_binary()?;
        (ok(&traj) && ok(&armctl)).then_some(Self { traj, armctl, vdev })
    }
}

// ---------------------------------------------------------------------------------------
// Load

/// One load case's runs.
#[derive(Default)]
struct Case {
    runs: Vec<Outcome>,
}

impl Case {
    fn completed(&self) -> usize {
        self.runs.iter().filter(|o| o.run.completed()).count()
    }

    fn median_rms(&self) -> Option<f64> {
        let mut v: Vec<f64> = self
            .runs
            .iter()
            .filter(|o| o.run.completed())
            .filter_map(|o| o.run.f64("rms_cartesian_in"))
            .collect();
        v.sort_by(f64::total_cmp);
        (!v.is_empty()).then(|| v[v.len() / 2])
    }

    fn underruns(&self) -> u64 {
        self.runs.iter().map(Outcome::underruns).sum()
    }

    fn faults(&self) -> (usize, u32) {
        let runs = self.runs.iter().filter(|o| o.faults() != 0).count();
        let bits = self.runs.iter().fold(0, |b, o| b | o.faults());
        (runs, bits)
    }

    /// `cycle_cpu_ns` of every cycle recorded during the runs, sorted.
    fn cycle_cpu(&self) -> Vec<u64> {
        let mut v: Vec<u64> = self
            .runs
            .iter()
            .flat_map(|o| o.states.iter().map(|s| u64::from(s.cycle_cpu_ns)))
            .collect();
        v.sort_unstable();
        v
    }
}

fn load(b: &mut Bench, runs: usize, ctx: &mut Vec<String>) -> Vec<Row> {
    let mut cases: Vec<Case> = LOADS.iter().map(|_| Case::default()).collect();
    for i in 0..runs {
        for (k, &busy) in LOADS.iter().enumerate() {
            eprintln!(
                "robustness: run {}/{runs}: circle with {busy} busy process(es)",
                i + 1
            );
            let hogs: Vec<Proc> = (0..busy).map(|_| procs::spawn_cpu_hog()).collect();
            std::thread::sleep(SPIN_UP);
            let o = b.traj(&[], None);
            drop(hogs);
            if !o.run.completed() {
                ctx.push(format!(
                    "WARNING robustness, {busy} busy: run {} did not complete: {}",
                    i + 1,
                    o.run.error()
                ));
            }
            cases[k].runs.push(o);
        }
    }
    let base_rms = cases[0].median_rms();
    let base_cpu = percentile(&cases[0].cycle_cpu(), 0.99);
    let mut rows = Vec::new();
    for (case, &busy) in cases.iter().zip(&LOADS) {
        let name = format!("robustness, {busy} busy");
        let n = case.runs.len();
        rows.push(count_row(&name, "circle completed", case.completed(), n));
        let mut r = plain(
            &name,
            "tracking RMS (Cartesian), median",
            case.median_rms()
                .map_or("—".into(), |v| format!("{v:.5} in")),
        );
        if busy > 0 {
            if let (Some(v), Some(b0)) = (case.median_rms(), base_rms) {
                r.reference = format!("{b0:.5} in (0 busy)");
                r.ratio = report::ratio(v, b0);
                if busy == 2 {
                    r.target = format!("≤ {RMS_LIMIT}× {}", report::verdict(v <= RMS_LIMIT * b0));
                }
            } else if busy == 2 {
                r.target = format!("≤ {RMS_LIMIT}× MISS");
            }
        }
        rows.push(r);
        rows.push(zero_row(&name, "underruns", case.underruns(), ""));
        let (fault_runs, bits) = case.faults();
        rows.push(zero_row(
            &name,
            "runs with a fault",
            fault_runs as u64,
            &names(bits),
        ));
        let cpu = case.cycle_cpu();
        let p99 = percentile(&cpu, 0.99);
        let mut r = plain(&name, "cycle CPU time p99", report::fmt_ns(p99));
        if busy > 0 {
            r.reference = format!("{} (0 busy)", report::fmt_ns(base_cpu));
            r.ratio = report::ratio(p99 as f64, base_cpu as f64);
        }
        rows.push(r);
        ctx.push(case_line(&name, case, &cpu));
    }
    rows
}

/// What a load case's runs saw besides the table's figures.
fn case_line(name: &str, case: &Case, cpu: &[u64]) -> String {
    let mut rms: Vec<f64> = case
        .runs
        .iter()
        .filter_map(|o| o.run.f64("rms_cartesian_in"))
        .collect();
    rms.sort_by(f64::total_cmp);
    let lead: Vec<f64> = case
        .runs
        .iter()
        .filter_map(|o| o.run.f64("lead_in_s"))
        .collect();
    let min_ahead = case
        .runs
        .iter()
        .filter_map(|o| o.run.f64("min_lookahead_s"))
        .fold(f64::INFINITY, f64::min);
    let sum = |key: &str| case.runs.iter().map(|o| o.run.u64(key)).sum::<u64>();
    let mut lat: Vec<u64> = case
        .runs
        .iter()
        .flat_map(|o| o.states.iter().map(|s| s.wake_latency_ns))
        .collect();
    lat.sort_unstable();
    format!(
        "{name}: {} runs; RMS (Cartesian) min {:.5} max {:.5} in; lead-in {:.2}–{:.2} s; \
         least look-ahead {:.3} s; {} points sent, {} refused; daemon overruns {}; \
         arm-traj lost {} states; {} states recorded ({} lost by the recorder); cycle CPU \
         time p50 {} p99 {} max {}; wake-up p99 {} max {}",
        case.runs.len(),
        rms.first().copied().unwrap_or(f64::NAN),
        rms.last().copied().unwrap_or(f64::NAN),
        lead.iter().copied().fold(f64::INFINITY, f64::min),
        lead.iter().copied().fold(0.0, f64::max),
        min_ahead,
        sum("points"),
        sum("rejected"),
        sum("overruns"),
        sum("lost_states"),
        cpu.len(),
        case.runs.iter().map(|o| o.lost).sum::<u64>(),
        report::fmt_ns(percentile(cpu, 0.5)),
        report::fmt_ns(percentile(cpu, 0.99)),
        report::fmt_ns(cpu.last().copied().unwrap_or(0)),
        report::fmt_ns(percentile(&lat, 0.99)),
        report::fmt_ns(lat.last().copied().unwrap_or(0)),
    )
}

// ---------------------------------------------------------------------------------------
// Stalls

fn stalls(b: &mut Bench, runs: usize, ctx: &mut Vec<String>) -> Vec<Row> {
    let mut rows = Vec::new();
    for ms in STALLS_MS {
        let name = format!("robustness, arm-traj stopped {ms} ms");
        let (mut done, mut underruns, mut faults, mut worst, mut on_path) = (0, 0, 0u64, 0.0, 0);
        let mut notes = Vec::new();
        for i in 0..runs {
            eprintln!(
                "robustness: run {}/{runs}: arm-traj stopped for {ms} ms",
                i + 1
            );
            let o = b.traj(&[], Some(Stall::For(Duration::from_millis(ms))));
            done += usize::from(o.run.completed());
            underruns += o.underruns();
            faults += u64::from(o.faults() != 0);
            match circle_check(&o) {
                Ok(c) => {
                    worst = f64::max(worst, c.worst_in);
                    on_path += usize::from(c.stall_on_circle);
                    notes.push(format!(
                        "stopped {:.2} s into the circle for {:.0} ms of daemon time, {} \
                         samples checked, {:.1e} in off",
                        c.stall_path_s, c.stall_ms, c.samples, c.worst_in
                    ));
                }
                Err(e) => {
                    worst = f64::INFINITY;
                    notes.push(format!("path not checked: {e}"));
                }
            }
            if !o.run.completed() {
                notes.push(format!("run {} did not complete: {}", i + 1, o.run.error()));
            }
        }
        rows.push(count_row(&name, "circle completed", done, runs));
        rows.push(zero_row(&name, "underruns", underruns, ""));
        rows.push(zero_row(&name, "runs with a fault", faults, ""));
        let mut r = plain(
            &name,
            "desired tip off the circle, max",
            if worst.is_finite() {
                format!("{worst:.1e} in")
            } else {
                "not checked".into()
            },
        );
        r.reference = format!("{ON_CIRCLE_IN:.0e} in (target)");
        r.ratio = report::ratio(worst, ON_CIRCLE_IN);
        let pass = worst <= ON_CIRCLE_IN && on_path == runs;
        r.target = format!("≤ {ON_CIRCLE_IN:.0e} in {}", report::verdict(pass));
        rows.push(r);
        if on_path < runs {
            ctx.push(format!(
                "WARNING {name}: {} of {runs} stalls fell outside the circle proper",
                runs - on_path
            ));
        }
        ctx.push(format!("{name}: {}", notes.join("; ")));
    }
    rows
}

/// The desired tip during a completed run's circle proper against the geometry.
struct CircleCheck {
    worst_in: f64,
    samples: usize,
    /// Where the stall started, s into the circle path, and its length in daemon time.
    stall_path_s: f64,
    stall_ms: f64,
    stall_on_circle: bool,
}

/// The circle path (after any lead-in: the lap and its speed ramps, on the circle
/// throughout) ends where the trajectory does, at the first `Hold` after tracking (its last
/// point, within a cycle), and starts the path's length before: counted from the end, so
/// that it never depends on when arm-traj's trajectory time 0 fell (up to 0.25 s after
/// tracking starts) and samples lost at the end only shorten the window.
fn circle_check(o: &Outcome) -> Result<CircleCheck, String> {
    let path_s = o
        .run
        .f64("duration_s")
        .zip(o.run.f64("lead_in_s"))
        .map(|(d, l)| d - l)
        .ok_or("no report from arm-traj")?;
    let path_ns = (path_s * 1e9) as u64;
    let first = o
        .states
        .iter()
        .position(|s| s.mode == Mode::Tracking.code())
        .ok_or("no tracking state recorded")?;
    let end = o.states[first..]
        .iter()
        .find(|s| s.mode == Mode::Hold.code())
        .ok_or("the run never returned to hold")?
        .t_ns;
    let start = end - path_ns + 5_000_000;
    let on: Vec<&State> = o.states[first..]
        .iter()
        .filter(|s| s.mode == Mode::Tracking.code() && s.t_ns >= start && s.t_ns < end)
        .collect();
    if on.len() < path_ns as usize / 1_000_000 * 8 / 10 {
        return Err(format!("only {} samples on the circle", on.len()));
    }
    let worst_in = on
        .iter()
        .map(|s| {
            let p = s.tip_des_in;
            let r = ((p[0] - CENTRE_IN[0]).powi(2) + (p[2] - CENTRE_IN[2]).powi(2)).sqrt();
            (r - RADIUS_IN).abs().max((p[1] - CENTRE_IN[1]).abs())
        })
        .fold(0.0, f64::max);
    let (stop, cont) = o.stall.map_or((0, 0), |s| (s.stop_ns, s.cont_ns));
    Ok(CircleCheck {
        worst_in,
        samples: on.len(),
        stall_path_s: (stop as f64 - (end - path_ns) as f64) * 1e-9,
        stall_ms: cont.saturating_sub(stop) as f64 * 1e-6,
        stall_on_circle: stop >= start && cont < end,
    })
}

fn underruns(b: &mut Bench, runs: usize, ctx: &mut Vec<String>) -> Vec<Row> {
    let name =
        format!("robustness, arm-traj stopped until underrun (look-ahead {SHORT_LOOKAHEAD} s)");
    let limit = armd_config::Config::default()
        .limits
        .qdd_max_rad_s2
        .iter()
        .copied()
        .fold(0.0, f64::max);
    let (mut reported, mut faults, mut worst) = (0, 0u64, 0.0f64);
    let mut notes = Vec::new();
    for i in 0..runs {
        eprintln!(
            "robustness: run {}/{runs}: arm-traj stopped until the buffer runs dry",
            i + 1
        );
        let d0 = b.diagnostics();
        let o = b.traj(
            &["--lookahead-s", SHORT_LOOKAHEAD],
            Some(Stall::UntilUnderrun),
        );
        let d1 = b.diagnostics();
        let counted = d1.traj_underruns - d0.traj_underruns;
        let said = o.run.code == Some(1) && o.run.stderr.contains("ran dry");
        let event = o.stall.and_then(|s| s.underrun);
        if event.is_some() && counted == 1 && said {
            reported += 1;
        }
        faults += u64::from(o.faults() != 0);
        let accel = max_desired_accel(&o.states);
        worst = worst.max(accel);
        let speed = event
            .and_then(|e| o.states.iter().rev().find(|s| s.t_ns < e.t_ns))
            .map_or(0.0, |s| s.qd_des.iter().fold(0.0f64, |m, v| m.max(v.abs())));
        notes.push(format!(
            "run {}: underrun event {}, diagnostics +{counted}, arm-traj exit {:?}{}; \
             desired speed {speed:.2} rad/s when it ran dry, max |Δq̇d|/Δt {accel:.2} rad/s²",
            i + 1,
            if event.is_some() { "seen" } else { "not seen" },
            o.run.code,
            if said { " (\"ran dry\")" } else { "" },
        ));
    }
    ctx.push(format!("{name}: {}", notes.join("; ")));
    let mut r = plain(&name, "max Δq̇d/Δt, any joint", format!("{worst:.2} rad/s²"));
    r.reference = format!("{limit:.0} rad/s² (limits.qdd_max_rad_s2)");
    r.ratio = report::ratio(worst, limit);
    let bound = STOP_MARGIN * limit;
    r.target = format!("≤ {bound:.0} rad/s² {}", report::verdict(worst <= bound));
    vec![
        count_row(&name, "underrun reported", reported, runs),
        zero_row(&name, "runs with a fault", faults, ""),
        r,
    ]
}

/// Largest rate of change of the desired speed between consecutive recorded cycles,
/// rad/s², over the time that really separates them (skipped deadlines included).
fn max_desired_accel(states: &[State]) -> f64 {
    states
        .windows(2)
        .filter(|w| w[1].seq == w[0].seq + 1)
        .map(|w| {
            let dt = (w[1].t_ns - w[0].t_ns) as f64 * 1e-9;
            (0..3)
                .map(|i| (w[1].qd_des[i] - w[0].qd_des[i]).abs() / dt)
                .fold(0.0, f64::max)
        })
        .fold(0.0, f64::max)
}

// ---------------------------------------------------------------------------------------
// Serial

/// The device's scheduling in the serial block: as a motor board answers (in time,
/// SCHED_FIFO, as the serial tests run it), or as a client (normal priority).
const DEVICE_FIFO: &str = "20";

/// What one block of serial moves saw.
struct SerialBlock {
    moves: usize,
    done: usize,
    fault_moves: u64,
    /// Fault events over the block, between the moves too.
    fault_events: usize,
    bits: u32,
    link: armd_ipc_types::LinkCounters,
    overruns: u64,
    cpu: Vec<u64>,
    failures: Vec<String>,
    vdev: serial::VdevRound,
    device: String,
    /// The daemon's time at the end of the moves (the last diagnostics sample).
    end_ns: u64,
}

impl SerialBlock {
    /// The device's watchdog trips up to the end of the moves (not those after the daemon
    /// stopped sending, when the block ends).
    fn trips(&self) -> usize {
        self.vdev
            .events
            .iter()
            .filter(|e| e.contains("\"event\":\"watchdog\""))
            .filter(|e| serial::json_u64(e, "t_ns") <= self.end_ns)
            .count()
    }
}

/// `moves` serial moves with 2 busy processes, the device at SCHED_FIFO `priority` (0:
/// normal scheduling).
fn serial_block(prefix: &str, bins: &Binaries, moves: usize, priority: &str) -> SerialBlock {
    let dev = Vdev::start_with(&bins.vdev, &["--priority", priority]);
    let plant = ["--plant", "serial", "--port", dev.path.as_str()].map(String::from);
    let mut b = Bench::start(prefix, bins, &plant);
    let device = format!(
        "arm-vdev --priority {priority}: {}; armd-rt {}",
        procs::describe_task(&format!("/proc/{0}/task/{0}", dev.proc.pid())),
        b.rt_thread()
    );
    if !b.ready() {
        panic!("armd on the serial plant does not come to hold without a fault");
    }
    let d0 = b.diagnostics();
    b.take();
    let hogs: Vec<Proc> = (0..2).map(|_| procs::spawn_cpu_hog()).collect();
    std::thread::sleep(SPIN_UP);
    let (mut done, mut fault_moves, mut bits) = (0, 0u64, 0u32);
    let mut fault_events = 0;
    let mut failures = Vec::new();
    let mut cpu = Vec::new();
    for i in 0..moves {
        let p = MOVES_IN[i % MOVES_IN.len()];
        eprintln!(
            "robustness: serial (device priority {priority}) move {}/{moves} to {p:?}",
            i + 1
        );
        // A fault of the move before is latched: reset it once the link is back, enable,
        // and start from hold, so that every move is tried on its own. A fault raised
        // meanwhile still counts (its event), not for a move.
        let ready = b.ready();
        let (_, between) = b.take();
        let raised = |events: &[Event]| {
            events
                .iter()
                .filter(|e| e.kind == EventKind::Fault.code())
                .fold((0, 0u32), |(n, b), e| (n + 1, b | e.detail | e.faults))
        };
        let (n, f) = raised(&between);
        fault_events += n;
        bits |= f;
        if !ready {
            failures.push(format!("move {}: armd not in hold without a fault", i + 1));
            continue;
        }
        let xyz = format!("{},{},{}", p[0], p[1], p[2]);
        let out = std::process::Command::new(&bins.armctl)
            .args(["move", "--prefix", prefix, "--xyz", &xyz])
            .args(["--duration", &MOVE_S.to_string(), "--wait"])
            .stdin(std::process::Stdio::null())
            .output();
        let ok = out.as_ref().is_ok_and(|o| o.status.success());
        std::thread::sleep(Duration::from_millis(20));
        let (states, events) = b.take();
        let (n, f) = raised(&events);
        let f = f | states.iter().fold(0, |b, s| b | s.faults);
        fault_events += n;
        cpu.extend(states.iter().map(|s| u64::from(s.cycle_cpu_ns)));
        done += usize::from(ok);
        if !ok {
            let why = out.map_or_else(
                |e| e.to_string(),
                |o| String::from_utf8_lossy(&o.stderr).trim().to_string(),
            );
            failures.push(format!("move {}: {why}", i + 1));
        }
        if f != 0 {
            fault_moves += 1;
            bits |= f;
        }
    }
    drop(hogs);
    let d1 = b.diagnostics();
    b.stop();
    cpu.sort_unstable();
    SerialBlock {
        moves,
        done,
        fault_moves,
        fault_events,
        bits,
        link: link_delta(&d0, &d1),
        overruns: d1.overruns - d0.overruns,
        cpu,
        failures,
        vdev: dev.stop(),
        device,
        end_ns: d1.t_ns,
    }
}

/// The device as a board (SCHED_FIFO) for the targets, beside the same moves with the
/// device at normal priority (the reference column).
fn serial_moves(prefix: &str, bins: &Binaries, moves: usize, ctx: &mut Vec<String>) -> Vec<Row> {
    let name = "robustness, serial (pty), 2 busy";
    let board = serial_block(prefix, bins, moves, DEVICE_FIFO);
    let normal = serial_block(prefix, bins, moves, "0");
    for (who, b) in [
        ("device SCHED_FIFO", &board),
        ("device normal priority", &normal),
    ] {
        ctx.push(serial_line(&format!("{name}, {who}"), b));
    }
    let reference = |v: String| format!("{v} (device at normal priority)");
    let mut rows = Vec::new();
    let mut r = count_row(name, "moves completed", board.done, board.moves);
    r.reference = reference(format!("{}/{}", normal.done, normal.moves));
    rows.push(r);
    let mut r = zero_row(
        name,
        "moves with a fault",
        board.fault_moves,
        &names(board.bits),
    );
    r.reference = reference(if normal.bits == 0 {
        normal.fault_moves.to_string()
    } else {
        format!("{} ({})", normal.fault_moves, names(normal.bits))
    });
    rows.push(r);
    let (l, n) = (&board.link, &normal.link);
    let mut r = plain(
        name,
        "link timeouts / reconnects",
        format!("{} / {}", l.timeouts, l.reconnects),
    );
    r.reference = reference(format!("{} / {}", n.timeouts, n.reconnects));
    r.target = format!("0 {}", report::verdict(l.timeouts == 0));
    rows.push(r);
    let mut r = plain(
        name,
        "sensor frames lost / late",
        format!("{} / {} of {}", l.seq_gaps, l.late_frames, l.sensor_frames),
    );
    r.reference = reference(format!(
        "{} / {} of {}",
        n.seq_gaps, n.late_frames, n.sensor_frames
    ));
    rows.push(r);
    let mut r = plain(
        name,
        "CRC / framing errors, torque frames dropped",
        format!("{} / {}, {}", l.crc_errors, l.framing_errors, l.tx_dropped),
    );
    r.reference = reference(format!(
        "{} / {}, {}",
        n.crc_errors, n.framing_errors, n.tx_dropped
    ));
    rows.push(r);
    let mut r = plain(name, "device watchdog trips", board.trips().to_string());
    r.reference = reference(normal.trips().to_string());
    rows.push(r);
    let mut r = plain(name, "daemon overruns", board.overruns.to_string());
    r.reference = reference(normal.overruns.to_string());
    rows.push(r);
    rows
}

fn serial_line(name: &str, b: &SerialBlock) -> String {
    let l = &b.link;
    let stat = |k: &str| {
        b.vdev
            .stats
            .as_deref()
            .map_or(0, |s| serial::json_u64(s, k))
    };
    // No fault injection is configured: its begin/end markers say nothing.
    let events: Vec<&String> = b
        .vdev
        .events
        .iter()
        .filter(|e| !e.contains("\"faults_begin\"") && !e.contains("\"faults_end\""))
        .collect();
    format!(
        "{name}: {}; {} moves of {MOVE_S} s, {} completed, {} with a fault, {} fault \
         events{}; link over the \
         moves: {} sensor frames, {} CRC, {} framing, {} gaps, {} late, {} timeouts, {} \
         reconnects, {} torque frames not written; daemon overruns {}; cycle CPU time p50 {} \
         p99 {} max {}; arm-vdev: {} torque frames, {} sensor frames sent, {} watchdog trips \
         ({} while measured), {} rejected, {} output-full{}{}",
        b.device,
        b.moves,
        b.done,
        b.fault_moves,
        b.fault_events,
        if b.bits == 0 {
            String::new()
        } else {
            format!(" ({})", names(b.bits))
        },
        l.sensor_frames,
        l.crc_errors,
        l.framing_errors,
        l.seq_gaps,
        l.late_frames,
        l.timeouts,
        l.reconnects,
        l.tx_dropped,
        b.overruns,
        report::fmt_ns(percentile(&b.cpu, 0.5)),
        report::fmt_ns(percentile(&b.cpu, 0.99)),
        report::fmt_ns(b.cpu.last().copied().unwrap_or(0)),
        stat("torque_frames"),
        stat("sensor_sent"),
        stat("watchdog_trips"),
        b.trips(),
        stat("rx_rejected"),
        stat("tx_full"),
        if events.is_empty() {
            String::new()
        } else {
            format!("; device events {events:?}")
        },
        if b.failures.is_empty() {
            String::new()
        } else {
            format!("; failed: {}", b.failures.join("; "))
        }
    )
}

fn link_delta(a: &Diagnostics, b: &Diagnostics) -> armd_ipc_types::LinkCounters {
    let (a, b) = (&a.link, &b.link);
    armd_ipc_types::LinkCounters {
        sensor_frames: b.sensor_frames - a.sensor_frames,
        crc_errors: b.crc_errors - a.crc_errors,
        framing_errors: b.framing_errors - a.framing_errors,
        seq_gaps: b.seq_gaps - a.seq_gaps,
        late_frames: b.late_frames - a.late_frames,
        timeouts: b.timeouts - a.timeouts,
        reconnects: b.reconnects - a.reconnects,
        tx_dropped: b.tx_dropped - a.tx_dropped,
    }
}

// ---------------------------------------------------------------------------------------
// Rows

fn plain(case: &str, metric: &str, ours: String) -> Row {
    Row {
        case: case.into(),
        metric: metric.into(),
        ours,
        reference: "—".into(),
        ratio: "—".into(),
        target: String::new(),
    }
}

/// `k/n (p %)` against a 100 % target.
fn count_row(case: &str, metric: &str, k: usize, n: usize) -> Row {
    let pct = if n == 0 {
        0.0
    } else {
        100.0 * k as f64 / n as f64
    };
    let mut r = plain(case, metric, format!("{k}/{n} ({pct:.0} %)"));
    r.target = format!("100 % {}", report::verdict(n > 0 && k == n));
    r
}

/// A count against a target of 0, with a note (e.g. fault names).
fn zero_row(case: &str, metric: &str, v: u64, note: &str) -> Row {
    let ours = if note.is_empty() {
        v.to_string()
    } else {
        format!("{v} ({note})")
    };
    let mut r = plain(case, metric, ours);
    r.target = format!("0 {}", report::verdict(v == 0));
    r
}

fn names(bits: u32) -> String {
    if bits == 0 {
        String::new()
    } else {
        fault_names(bits).join(", ")
    }
}

// ---------------------------------------------------------------------------------------
// The daemon, its recorder, arm-traj

/// A stall of arm-traj during a run.
#[derive(Debug, Clone, Copy)]
enum Stall {
    /// SIGSTOP for this long.
    For(Duration),
    /// SIGSTOP until the daemon reports that the buffer ran dry and holds.
    UntilUnderrun,
}

/// What happened around a stall, in daemon time.
#[derive(Debug, Clone, Copy)]
struct StallInfo {
    stop_ns: u64,
    cont_ns: u64,
    underrun: Option<Event>,
}

/// arm-traj's side of a run.
struct TrajRun {
    code: Option<i32>,
    report: Option<Value>,
    stderr: String,
}

impl TrajRun {
    fn completed(&self) -> bool {
        self.code == Some(0)
            && self
                .report
                .as_ref()
                .is_some_and(|r| r["completed"] == Value::Bool(true))
    }

    fn f64(&self, key: &str) -> Option<f64> {
        self.report.as_ref()?[key].as_f64()
    }

    fn u64(&self, key: &str) -> u64 {
        self.report
            .as_ref()
            .and_then(|r| r[key].as_u64())
            .unwrap_or(0)
    }

    /// Why it did not complete: its last line on stderr, or its exit.
    fn error(&self) -> String {
        let last = self.stderr.lines().rev().find(|l| !l.trim().is_empty());
        match last {
            Some(l) => format!("exit {:?}: {}", self.code, l.trim()),
            None => format!("exit {:?}", self.code),
        }
    }
}

/// One run: arm-traj's report and what the daemon published meanwhile.
struct Outcome {
    run: TrajRun,
    states: Vec<State>,
    events: Vec<Event>,
    /// States the recorder missed (gaps in `seq`).
    lost: u64,
    stall: Option<StallInfo>,
}

impl Outcome {
    /// Underruns: arm-traj's count or the daemon's events, whichever is larger.
    fn underruns(&self) -> u64 {
        let events = self
            .events
            .iter()
            .filter(|e| e.kind == EventKind::TrajectoryUnderrun.code())
            .count() as u64;
        events.max(self.run.u64("underruns"))
    }

    /// Fault bits seen in the states and fault events of the run.
    fn faults(&self) -> u32 {
        let states = self.states.iter().fold(0, |b, s| b | s.faults);
        self.events
            .iter()
            .filter(|e| e.kind == EventKind::Fault.code())
            .fold(states, |b, e| b | e.detail | e.faults)
    }
}

/// Records every state sample the daemon publishes (it may miss some on a stalled
/// machine: gaps in `seq` are counted, never guessed at).
struct Recorder {
    states: Arc<Mutex<Vec<State>>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    /// How far [`Recorder::wait_for`] has looked.
    cursor: usize,
}

impl Recorder {
    fn start(prefix: &str) -> Self {
        let states = Arc::new(Mutex::new(Vec::with_capacity(1 << 16)));
        let stop = Arc::new(AtomicBool::new(false));
        let (sink, flag, prefix) = (states.clone(), stop.clone(), prefix.to_string());
        // Inherits the bench's SCHED_FIFO 10: busy processes at normal priority never
        // delay it.
        let thread = std::thread::spawn(move || {
            let conn = Connection::connect(&prefix, "bench-robustness").expect("connect");
            let sub = conn.state_subscriber_with_buffer(256).expect("state");
            let mut batch = Vec::with_capacity(256);
            while !flag.load(Ordering::Relaxed) {
                sub.drain(|s| batch.push(*s));
                if !batch.is_empty() {
                    sink.lock().unwrap().append(&mut batch);
                }
                std::thread::sleep(Duration::from_millis(5));
            }
        });
        Self {
            states,
            stop,
            thread: Some(thread),
            cursor: 0,
        }
    }

    /// Everything recorded since the last call.
    fn take(&mut self) -> Vec<State> {
        self.cursor = 0;
        std::mem::take(&mut *self.states.lock().unwrap())
    }

    /// The newest state, once one has come since the last look.
    fn newest(&mut self, timeout: Duration) -> Option<State> {
        let deadline = Instant::now() + timeout;
        loop {
            {
                let v = self.states.lock().unwrap();
                if v.len() > self.cursor {
                    self.cursor = v.len();
                    return v.last().copied();
                }
            }
            if Instant::now() >= deadline {
                return None;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    fn latest(&self) -> Option<State> {
        self.states.lock().unwrap().last().copied()
    }

    /// The first state since the last [`Recorder::take`] (and after the last match) that
    /// satisfies `pred`, waiting up to `timeout`.
    fn wait_for(&mut self, timeout: Duration, pred: impl Fn(&State) -> bool) -> Option<State> {
        let deadline = Instant::now() + timeout;
        loop {
            {
                let v = self.states.lock().unwrap();
                if let Some(i) = v[self.cursor..].iter().position(&pred) {
                    self.cursor += i + 1;
                    return Some(v[self.cursor - 1]);
                }
                self.cursor = v.len();
            }
            if Instant::now() >= deadline {
                return None;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// A daemon as shipped with the bench's recorder, event and diagnostics subscribers.
struct Bench {
    // Subscribers before the daemon: dropped first.
    rec: Recorder,
    events: EventSubscriber,
    diag: DiagnosticsSubscriber,
    conn: Connection,
    armd: Proc,
    prefix: String,
    traj: PathBuf,
}

impl Bench {
    fn start(prefix: &str, bins: &Binaries, plant: &[String]) -> Self {
        let mut armd = procs::spawn_armd_shipped(prefix, plant);
        let t = Instant::now();
        let conn = loop {
            match Connection::connect(prefix, "bench") {
                Ok(c) => break c,
                Err(e) if t.elapsed() > START_TIMEOUT || !armd.alive() => {
                    panic!("armd (pid {}) did not come up: {e}", armd.pid())
                }
                Err(_) => std::thread::sleep(Duration::from_millis(20)),
            }
        };
        let events = conn.event_subscriber().expect("events");
        let diag = conn.diagnostics_subscriber().expect("diagnostics");
        let mut rec = Recorder::start(prefix);
        // On the serial plant the state flows after the handshake.
        if rec.wait_for(START_TIMEOUT, |_| true).is_none() {
            panic!("armd (pid {}) publishes no state", armd.pid());
        }
        Self {
            rec,
            events,
            diag,
            conn,
            armd,
            prefix: prefix.to_string(),
            traj: bins.traj.clone(),
        }
    }

    fn rt_thread(&self) -> String {
        procs::describe_task(&procs::rt_thread_dir(self.armd.pid()).unwrap_or_default())
    }

    /// SIGTERM, after the subscribers are gone.
    fn stop(self) {
        let Bench {
            rec,
            events,
            diag,
            conn,
            armd,
            ..
        } = self;
        drop((rec, events, diag, conn));
        let code = armd.terminate(Duration::from_secs(5));
        if code != Some(0) {
            eprintln!("armd exited with {code:?} after SIGTERM");
        }
    }

    fn request(&self, code: CommandCode) {
        if let Err(e) = self.try_request(code) {
            eprintln!("robustness: {code:?}: {e}");
        }
    }

    fn try_request(&self, code: CommandCode) -> Result<(), String> {
        let r = self
            .conn
            .request(command(code), REPLY)
            .map_err(|e| e.to_string())?;
        check(&r).map(|_| ()).map_err(|e| e.to_string())
    }

    /// Brings the daemon to hold without a fault: reset (refused while the cause lasts,
    /// e.g. until the serial link is back), enable; up to 3 s.
    fn ready(&mut self) -> bool {
        let deadline = Instant::now() + Duration::from_secs(3);
        while Instant::now() < deadline {
            let Some(s) = self.rec.newest(Duration::from_millis(100)) else {
                continue;
            };
            if s.faults == 0 && s.mode == Mode::Hold.code() {
                return true;
            }
            let step = if s.faults != 0
                || s.mode == Mode::Faulted.code()
                || s.mode == Mode::EStopped.code()
            {
                CommandCode::Reset
            } else if s.mode == Mode::Disabled.code() {
                CommandCode::Enable
            } else {
                std::thread::sleep(Duration::from_millis(50));
                continue;
            };
            let _ = self.try_request(step);
            std::thread::sleep(Duration::from_millis(50));
        }
        false
    }

    /// A diagnostics sample published after this call.
    fn diagnostics(&self) -> Diagnostics {
        let _ = self.diag.latest();
        self.diag
            .next(Duration::from_secs(2))
            .expect("armd publishes diagnostics")
    }

    /// The states and events since the last call.
    fn take(&mut self) -> (Vec<State>, Vec<Event>) {
        (self.rec.take(), self.events.wait(Duration::ZERO))
    }

    /// One `arm-traj --json circle --period 3` (with `extra` flags), stalled as asked;
    /// a latched fault is reset afterwards so that the next run can start.
    fn traj(&mut self, extra: &[&str], stall: Option<Stall>) -> Outcome {
        let _ = self.take();
        let mark = self.rec.latest().map_or(0, |s| s.t_ns);
        let mut cmd = std::process::Command::new(&self.traj);
        cmd.args([
            "--prefix",
            &self.prefix,
            "--no-progress",
            "--json",
            "--enable",
        ])
        .args(extra)
        .args(["circle", "--period", &PERIOD_S.to_string()])
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped());
        let mut p = Proc::spawn("arm-traj", &mut cmd);
        let read = |mut r: Box<dyn Read + Send>| {
            std::thread::spawn(move || {
                let mut s = String::new();
                let _ = r.read_to_string(&mut s);
                s
            })
        };
        let out = read(Box::new(p.take_stdout().expect("stdout")));
        let err = read(Box::new(p.take_stderr().expect("stderr")));
        let mut seen = Vec::new();
        let info = stall.and_then(|s| self.stall(&p, mark, s, &mut seen));
        let code = p.wait_exit(RUN_TIMEOUT);
        let (out, stderr) = (
            out.join().unwrap_or_default(),
            err.join().unwrap_or_default(),
        );
        std::thread::sleep(Duration::from_millis(20));
        let (states, events) = self.take();
        seen.extend(events);
        let lost = states
            .windows(2)
            .map(|w| w[1].seq.saturating_sub(w[0].seq + 1))
            .sum();
        let report = out
            .lines()
            .rev()
            .find(|l| l.starts_with('{'))
            .and_then(|l| serde_json::from_str(l).ok());
        let o = Outcome {
            run: TrajRun {
                code,
                report,
                stderr,
            },
            states,
            events: seen,
            lost,
            stall: info,
        };
        if o.faults() != 0 {
            eprintln!(
                "robustness: fault {}: resetting",
                fault_names(o.faults()).join(", ")
            );
            self.request(CommandCode::Reset);
        }
        o
    }

    /// Stops arm-traj on the circle proper and lets it go on as `stall` says; None if the
    /// run never got there.
    fn stall(
        &mut self,
        p: &Proc,
        mark: u64,
        stall: Stall,
        seen: &mut Vec<Event>,
    ) -> Option<StallInfo> {
        let tracking = Mode::Tracking.code();
        let s = self.rec.wait_for(Duration::from_secs(20), |s| {
            s.t_ns > mark && s.mode == tracking
        })?;
        self.rec.wait_for(Duration::from_secs(20), |x| {
            x.t_ns >= s.t_ns + STALL_AFTER_NS
        })?;
        p.signal(libc::SIGSTOP);
        let stop_ns = self.rec.latest().map_or(0, |s| s.t_ns);
        let mut underrun = None;
        match stall {
            Stall::For(d) => std::thread::sleep(d),
            Stall::UntilUnderrun => {
                let deadline = Instant::now() + Duration::from_secs(20);
                while underrun.is_none() && Instant::now() < deadline {
                    let ev = self.events.wait(Duration::from_millis(200));
                    underrun = ev
                        .iter()
                        .copied()
                        .find(|e| e.kind == EventKind::TrajectoryUnderrun.code());
                    seen.extend(ev);
                }
                let hold = Mode::Hold.code();
                self.rec
                    .wait_for(Duration::from_secs(10), |x| x.mode == hold);
            }
        }
        p.signal(libc::SIGCONT);
        let cont_ns = self.rec.latest().map_or(0, |s| s.t_ns);
        Some(StallInfo {
            stop_ns,
            cont_ns,
            underrun,
        })
    }
}
