//! The logger: what `arm-logger` costs recording the live daemon's 1 kHz state stream, per
//! file format, MCAP encoding and compression (bytes per sample on disk, the logger's CPU
//! share), and how much a day of it takes with the shipped unit
//! (`systemd/armd-logger.service`).
//!
//! One daemon as shipped (sim) for the whole section, its arm moving all along on the
//! report's circle (`arm-traj circle`, 3 s laps): an arm at rest compresses far better
//! than one at work, and the size of a day of work is what a user must plan for. In every
//! round each case records it once for the same time, one after the other, so that drift
//! hits every case alike. Each figure is the median over the rounds.

use crate::armd_round;
use crate::procs::{self, Proc};
use crate::report::{self, Row};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Rounds (each case once per round) and the length of one recording.
#[derive(Debug, Clone, Copy)]
pub struct Settings {
    pub rounds: usize,
    pub secs: u64,
}

/// The cases: name and the logger's arguments besides `--prefix --out --duration --json`.
const CASES: [(&str, &[&str]); 8] = [
    ("csv", &["--format", "csv"]),
    (
        "mcap json none",
        &[
            "--format",
            "mcap",
            "--encoding",
            "json",
            "--compression",
            "none",
        ],
    ),
    (
        "mcap json zstd",
        &[
            "--format",
            "mcap",
            "--encoding",
            "json",
            "--compression",
            "zstd",
        ],
    ),
    (
        "mcap json lz4",
        &[
            "--format",
            "mcap",
            "--encoding",
            "json",
            "--compression",
            "lz4",
        ],
    ),
    (
        "mcap cdr none",
        &[
            "--format",
            "mcap",
            "--encoding",
            "cdr",
            "--compression",
            "none",
        ],
    ),
    (
        "mcap cdr zstd",
        &[
            "--format",
            "mcap",
            "--encoding",
            "cdr",
            "--compression",
            "zstd",
        ],
    ),
    (
        "mcap cdr lz4",
        &[
            "--format",
            "mcap",
            "--encoding",
            "cdr",
            "--compression",
            "lz4",
        ],
    ),
    ("both (default: csv + mcap json zstd)", &[]),
];
/// Every case's reference: the old default's MCAP file (JSON, uncompressed). Its own rows
/// are against CSV, the other file of the old default.
const REFERENCE: &str = "mcap json none";
const CSV: &str = "csv";
/// The shipped unit's case (`--format mcap --encoding cdr --compression zstd`).
const SHIPPED: &str = "mcap cdr zstd";
/// The unit's `--max-total-mb 8000`, bytes.
const BUDGET_BYTES: f64 = 8e9;
/// The target: the budget keeps at least a shift of every sample of an arm at work, so
/// that a fault is still on disk when someone looks at it after the shift.
const BUDGET_HOURS: f64 = 8.0;
/// Samples per hour at 1 kHz.
const SAMPLES_PER_HOUR: f64 = 3.6e6;
/// Time for the logger to start, connect and write its files beyond `--duration`.
const GRACE: Duration = Duration::from_secs(20);

/// One recording as measured.
struct Recording {
    samples: u64,
    missing: u64,
    bytes: u64,
    /// The logger's user + system time, ns, and its wall time from start to exit.
    cpu_ns: u64,
    wall: Duration,
}

impl Recording {
    fn bytes_per_sample(&self) -> f64 {
        self.bytes as f64 / self.samples.max(1) as f64
    }

    /// Share of one CPU, %.
    fn cpu_percent(&self) -> f64 {
        100.0 * self.cpu_ns as f64 / 1e9 / self.wall.as_secs_f64().max(1e-9)
    }
}

/// The section's rows; with no usable arm-logger a note in `ctx` and no rows.
pub fn rows(prefix: &str, s: Settings, ctx: &mut Vec<String>) -> Vec<Row> {
    let Some(bin) = logger_binary() else {
        ctx.push("logger: not measured: no arm-logger binary with --encoding".into());
        return Vec::new();
    };
    ctx.push(format!(
        "logger: arm-logger (release) at normal priority, unpinned, recording armd as \
         shipped (sim, the arm moving on the report's circle in 3 s laps by arm-traj all \
         along: every field changes, as at work); {} rounds of {} s per case, \
         cases in turn; bytes = the files' sizes (MCAP: header, schema and summary \
         included) / samples written; CPU = the logger's user + system time (rusage of the \
         reaped child) / its wall time from start to exit",
        s.rounds, s.secs
    ));
    let runs = measure(prefix, s, &bin, ctx);
    for (i, (name, _)) in CASES.iter().enumerate() {
        ctx.push(case_line(name, &runs[i]));
    }
    table(&runs)
}

/// `target/release/arm-logger` (built in `prepare`), if it has the options measured here.
fn logger_binary() -> Option<PathBuf> {
    let path = crate::release_bin("arm-logger");
    let help = Command::new(&path).arg("--help").output().ok()?;
    // An older build (without --encoding) would fail every MCAP case.
    String::from_utf8_lossy(&help.stdout)
        .contains("--encoding")
        .then_some(path)
}

/// Every round's recordings, by case: `runs[case][round]`.
fn measure(prefix: &str, s: Settings, bin: &Path, ctx: &mut Vec<String>) -> Vec<Vec<Recording>> {
    let mut armd = procs::spawn_armd_shipped(prefix, &[]);
    {
        // Up and publishing before the first recording (the logger without --wait exits
        // when no daemon runs); the bench's subscriber is gone before it starts.
        let conn = armd_round::connect(prefix, &armd);
        let sub = conn.state_subscriber().expect("state subscriber");
        armd_round::wait_for_state(&sub, &mut armd);
    }
    let mut traj = spawn_motion(prefix, bin, s);
    let scratch = crate::target_dir().join(format!("bench-logger-{}", std::process::id()));
    let mut runs: Vec<Vec<Recording>> = CASES.iter().map(|_| Vec::new()).collect();
    for round in 0..s.rounds {
        for (i, (name, args)) in CASES.iter().enumerate() {
            eprintln!(
                "logger: round {}/{}: {name}, {} s",
                round + 1,
                s.rounds,
                s.secs
            );
            match record(bin, prefix, args, s.secs, &scratch) {
                Ok(r) => runs[i].push(r),
                Err(e) => ctx.push(format!("WARNING logger, {name}: {e}")),
            }
            let _ = std::fs::remove_dir_all(&scratch);
        }
    }
    if !traj.alive() {
        ctx.push("WARNING logger: arm-traj ended before the last recording (the arm held)".into());
    }
    // SIGINT: arm-traj releases control and the arm comes to rest.
    traj.signal(libc::SIGINT);
    let _ = traj.wait_exit(Duration::from_secs(5));
    if armd.terminate(Duration::from_secs(5)) != Some(0) {
        eprintln!("armd did not exit cleanly after SIGTERM");
    }
    runs
}

/// `arm-traj circle` with enough 3 s laps to outlast every recording of the section.
fn spawn_motion(prefix: &str, logger: &Path, s: Settings) -> Proc {
    let laps = (s.rounds * CASES.len()) as u64 * (s.secs + 2) / 3 + 2;
    let mut cmd = Command::new(logger.with_file_name("arm-traj"));
    cmd.args(["--prefix", prefix, "--enable", "--no-progress", "circle"])
        .args(["--period", "3", "--repetitions", &laps.to_string()])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::inherit());
    let traj = Proc::spawn("arm-traj", &mut cmd);
    // The lead-in onto the circle takes about a second: recordings start on it.
    std::thread::sleep(Duration::from_secs(2));
    traj
}

/// One recording into `dir` (a fresh directory): what the summary and the files say.
fn record(
    bin: &Path,
    prefix: &str,
    args: &[&str],
    secs: u64,
    dir: &Path,
) -> Result<Recording, String> {
    let mut cmd = Command::new(bin);
    cmd.args(["--prefix", prefix, "--out"])
        .arg(dir)
        .args(["--duration", &secs.to_string(), "--json"])
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        // Its gap and error lines go to the bench's stderr, where they are seen.
        .stderr(Stdio::inherit());
    // The daemon is this bench's only other child and is reaped at the end, so the
    // children's rusage grows by the logger's CPU time alone.
    let cpu0 = procs::children_cpu_ns();
    let t = Instant::now();
    let mut logger = Proc::spawn("arm-logger", &mut cmd);
    let out = logger.take_stdout().expect("arm-logger stdout");
    let text = std::thread::spawn(move || std::io::read_to_string(out).unwrap_or_default());
    let code = logger.wait_exit(Duration::from_secs(secs) + GRACE);
    let wall = t.elapsed();
    let cpu_ns = procs::children_cpu_ns() - cpu0;
    let text = text.join().unwrap_or_default();
    if code != Some(0) {
        return Err(format!("arm-logger exited with {code:?}: {}", text.trim()));
    }
    let v: Value = serde_json::from_str(text.trim())
        .map_err(|e| format!("no JSON summary ({e}): {}", text.trim()))?;
    let files: Vec<&str> = v["files"]
        .as_array()
        .map(|a| a.iter().filter_map(Value::as_str).collect())
        .unwrap_or_default();
    let bytes = files
        .iter()
        .map(|f| std::fs::metadata(f).map_or(0, |m| m.len()))
        .sum();
    let samples = v["samples"].as_u64().unwrap_or(0);
    if samples == 0 {
        return Err(format!("no sample written: {}", text.trim()));
    }
    Ok(Recording {
        samples,
        missing: v["missing"].as_u64().unwrap_or(0),
        bytes,
        cpu_ns,
        wall,
    })
}

/// The median of `v` (0 when empty).
fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => 0.0,
        n if n % 2 == 1 => v[n / 2],
        n => (v[n / 2 - 1] + v[n / 2]) / 2.0,
    }
}

/// Median bytes per sample and CPU share of a case.
fn medians(runs: &[Recording]) -> (f64, f64) {
    (
        median(runs.iter().map(Recording::bytes_per_sample).collect()),
        median(runs.iter().map(Recording::cpu_percent).collect()),
    )
}

/// Two rows per case, against the reference case; then the shipped unit's GB per day.
fn table(runs: &[Vec<Recording>]) -> Vec<Row> {
    let by_name = |name: &str| {
        let i = CASES.iter().position(|(n, _)| *n == name).expect("a case");
        medians(&runs[i])
    };
    let mut rows = Vec::new();
    for (i, (name, _)) in CASES.iter().enumerate() {
        if runs[i].is_empty() {
            continue;
        }
        let (bytes, cpu) = medians(&runs[i]);
        let who = if *name == REFERENCE { CSV } else { REFERENCE };
        let (ref_bytes, ref_cpu) = by_name(who);
        let case = format!("logger, {name}");
        let b = |v: f64| format!("{v:.1} B");
        let c = |v: f64| format!("{v:.2} %");
        rows.push(row(&case, "bytes per sample", b, bytes, ref_bytes, who));
        rows.push(row(
            &case,
            "logger CPU share at 1 kHz",
            c,
            cpu,
            ref_cpu,
            who,
        ));
    }
    rows.extend(per_day(
        by_name(SHIPPED).0,
        by_name(CSV).0 + by_name(REFERENCE).0,
    ));
    rows
}

/// `ours` against the case `who`'s figure, both shown with `fmt`.
fn row(
    case: &str,
    metric: &str,
    fmt: impl Fn(f64) -> String,
    ours: f64,
    reference: f64,
    who: &str,
) -> Row {
    Row {
        case: case.into(),
        metric: metric.into(),
        ours: fmt(ours),
        reference: format!("{} ({who})", fmt(reference)),
        ratio: report::ratio(ours, reference),
        target: String::new(),
    }
}

/// The shipped unit's GB per day at 1 kHz against the old default's (CSV + uncompressed
/// JSON MCAP: with both formats every sample is in both files, so their bytes add), and
/// the hours its 2 GB budget keeps.
fn per_day(shipped: f64, old_default: f64) -> Option<Row> {
    if shipped <= 0.0 || old_default <= 0.0 {
        return None;
    }
    let gb_per_day = |bytes: f64| bytes * SAMPLES_PER_HOUR * 24.0 / 1e9;
    let hours = BUDGET_BYTES / (shipped * SAMPLES_PER_HOUR);
    Some(Row {
        case: format!("logger, shipped unit ({SHIPPED})"),
        metric: "GB per day at 1 kHz".into(),
        ours: format!("{:.2} GB (8 GB hold {hours:.1} h)", gb_per_day(shipped)),
        reference: format!(
            "{:.2} GB (old default: csv + {REFERENCE})",
            gb_per_day(old_default)
        ),
        ratio: report::ratio(shipped, old_default),
        target: format!(
            "8 GB hold ≥ {BUDGET_HOURS} h {}",
            report::verdict(hours >= BUDGET_HOURS)
        ),
    })
}

/// A case's spread over the rounds and its losses, for the context lines.
fn case_line(name: &str, runs: &[Recording]) -> String {
    let range = |f: fn(&Recording) -> f64| {
        let v: Vec<f64> = runs.iter().map(f).collect();
        let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        (lo, hi)
    };
    if runs.is_empty() {
        return format!("logger, {name}: no recording succeeded");
    }
    let (b0, b1) = range(Recording::bytes_per_sample);
    let (c0, c1) = range(Recording::cpu_percent);
    let samples: u64 = runs.iter().map(|r| r.samples).sum();
    let missing: u64 = runs.iter().map(|r| r.missing).sum();
    format!(
        "logger, {name}: {} recordings, {samples} samples written, {missing} lost; bytes \
         per sample {b0:.1}–{b1:.1}, CPU share {c0:.2}–{c1:.2} %",
        runs.len()
    )
}
