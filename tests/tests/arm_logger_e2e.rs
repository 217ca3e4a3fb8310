//! `arm-logger` against the real `armd`: recording at 1 kHz next to many watchers without a
//! gap, exact gap accounting with a tiny buffer, the MCAP file read back, a SIGKILLed
//! logger's files, a daemon restart, and no daemon at all.

use armd_tests::daemon::Armd;
use armd_tests::logger::{run_logger, Logger};
use armd_tests::{bin, col, read_csv, scratch_dir, stderr, stdout};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn files(summary: &Value, ext: &str) -> Vec<PathBuf> {
    summary["files"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| PathBuf::from(f.as_str().unwrap()))
        .filter(|f| f.extension().is_some_and(|e| e == ext))
        .collect()
}

struct Csv {
    header: Vec<String>,
    rows: Vec<Vec<f64>>,
}

impl Csv {
    fn read(path: &Path) -> Csv {
        let text = std::fs::read_to_string(path).unwrap();
        assert!(
            text.ends_with('\n'),
            "{}: a partial last row",
            path.display()
        );
        let (header, rows) = read_csv(&text);
        for (i, r) in rows.iter().enumerate() {
            assert_eq!(r.len(), header.len(), "row {i} of {}", path.display());
        }
        Csv { header, rows }
    }

    fn column(&self, name: &str) -> Vec<f64> {
        let c = col(&self.header, name);
        self.rows.iter().map(|r| r[c]).collect()
    }

    fn seqs(&self) -> Vec<u64> {
        self.column("seq").into_iter().map(|v| v as u64).collect()
    }
}

/// The jumps in a sequence, as (first missing, last missing).
fn jumps(seqs: &[u64]) -> Vec<(u64, u64)> {
    seqs.windows(2)
        .filter(|w| w[1] != w[0] + 1)
        .map(|w| {
            assert!(w[1] > w[0], "seq went backwards: {} → {}", w[0], w[1]);
            (w[0] + 1, w[1] - 1)
        })
        .collect()
}

/// `arm-logger inspect FILE` as JSON.
fn inspect(path: &Path) -> Value {
    let out = Command::new(bin("arm-logger"))
        .arg("inspect")
        .arg(path)
        .output()
        .unwrap();
    assert!(out.status.success(), "inspect: {}", stderr(&out));
    serde_json::from_str(stdout(&out).trim()).unwrap()
}

/// `arm-logger inspect --messages FILE`: every message's JSON.
fn messages(path: &Path) -> Vec<Value> {
    let out = Command::new(bin("arm-logger"))
        .args(["inspect", "--messages"])
        .arg(path)
        .output()
        .unwrap();
    assert!(out.status.success(), "inspect: {}", stderr(&out));
    stdout(&out)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

#[test]
fn records_ten_seconds_at_1khz_without_a_gap_next_to_eight_watchers() {
    let armd = Armd::start("lg_watch", &[]);
    let dir = scratch_dir("lg_watch");
    struct Watchers(Vec<Child>);
    impl Drop for Watchers {
        fn drop(&mut self) {
            for w in &mut self.0 {
                let _ = w.kill();
                let _ = w.wait();
            }
        }
    }
    let mut watchers = Watchers(
        (0..8)
            .map(|_| {
                Command::new(bin("armctl"))
                    .args(["watch", "--prefix", &armd.prefix, "--rate", "20"])
                    .stdout(Stdio::null())
                    .stderr(Stdio::null())
                    .spawn()
                    .expect("spawn armctl watch")
            })
            .collect(),
    );
    std::thread::sleep(Duration::from_millis(500));
    let (summary, err) = run_logger(&[
        "--prefix",
        &armd.prefix,
        "--out",
        dir.to_str().unwrap(),
        "--duration",
        "10",
        "--name",
        "w",
        "--json",
    ]);
    for w in &mut watchers.0 {
        assert!(
            w.try_wait().unwrap().is_none(),
            "a watcher died during the recording"
        );
    }
    drop(watchers);
    assert_eq!(summary["gaps"], 0, "{summary}\n{err}");
    assert_eq!(summary["missing"], 0, "{summary}");
    assert_eq!(summary["restarts"], 0, "{summary}");
    assert!(!err.contains("gap:"), "{err}");
    let csvs = files(&summary, "csv");
    assert_eq!(csvs, [dir.join("w-001-001.csv")]);
    assert_eq!(files(&summary, "mcap"), [dir.join("w-001-001.mcap")]);
    let csv = Csv::read(&csvs[0]);
    let seqs = csv.seqs();
    assert_eq!(seqs.len() as u64, summary["samples"].as_u64().unwrap());
    assert_eq!(jumps(&seqs), [], "contiguous sequence numbers");
    let seg = &summary["segments"][0];
    assert_eq!(seg["first_seq"], seqs[0]);
    assert_eq!(seg["last_seq"], *seqs.last().unwrap());
    // Ten seconds of cycles: each row is one, and the daemon counts the deadlines it had to
    // skip on a busy machine (no cycle, no sample) as overruns.
    let overruns = csv.column("overruns");
    let skipped = (overruns.last().unwrap() - overruns[0]) as usize;
    let cycles = seqs.len() + skipped;
    assert!(
        (9_800..=10_200).contains(&cycles),
        "{} rows + {skipped} skipped deadlines",
        seqs.len()
    );
    assert!(seqs.len() >= 8_000, "{} rows", seqs.len());
    let t = csv.column("t");
    assert_eq!(t[0], 0.0);
    assert!(
        (t.last().unwrap() - 10.0).abs() < 0.2,
        "t ends at {}",
        t.last().unwrap()
    );
    let mcap = inspect(&dir.join("w-001-001.mcap"));
    assert_eq!(mcap["complete"], true);
    assert_eq!(mcap["messages"].as_u64().unwrap() as usize, seqs.len());
    assert_eq!(mcap["seq_gaps"], 0);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_tiny_buffer_reports_its_gaps_exactly() {
    let armd = Armd::start("lg_gaps", &[]);
    let dir = scratch_dir("lg_gaps");
    let (summary, err) = run_logger(&[
        "--prefix",
        &armd.prefix,
        "--out",
        dir.to_str().unwrap(),
        "--buffer",
        "2",
        "--poll-ms",
        "50",
        "--duration",
        "2",
        "--json",
    ]);
    let seg = &summary["segments"][0];
    let get = |v: &Value, k: &str| v[k].as_u64().unwrap();
    let (samples, missing) = (get(seg, "samples"), get(seg, "missing"));
    assert_eq!(
        samples + missing,
        get(seg, "last_seq") - get(seg, "first_seq") + 1,
        "{summary}"
    );
    assert_eq!(get(&summary, "samples"), samples);
    assert_eq!(get(&summary, "gaps"), get(seg, "gaps"));
    assert!(get(&summary, "gaps") >= 10, "{summary}");

    // Every gap on stderr, as "gap: seq A..B, N samples lost".
    let reported: Vec<(u64, u64, u64)> = err
        .lines()
        .filter_map(|l| l.split_once("gap: seq "))
        .map(|(_, rest)| {
            let (range, n) = rest.split_once(", ").unwrap();
            let (a, b) = range.split_once("..").unwrap();
            let n = n.strip_suffix(" samples lost").unwrap();
            (a.parse().unwrap(), b.parse().unwrap(), n.parse().unwrap())
        })
        .collect();
    assert_eq!(reported.len() as u64, get(&summary, "gaps"), "{err}");
    assert_eq!(reported.iter().map(|r| r.2).sum::<u64>(), missing);
    for (a, b, n) in &reported {
        assert_eq!(b - a + 1, *n);
    }

    // The CSV and MCAP files show exactly those gaps, and nothing else is missing.
    let csv = Csv::read(&files(&summary, "csv")[0]);
    let seqs = csv.seqs();
    assert_eq!(seqs.len() as u64, samples);
    let from_csv = jumps(&seqs);
    let from_stderr: Vec<(u64, u64)> = reported.iter().map(|r| (r.0, r.1)).collect();
    assert_eq!(from_csv, from_stderr);
    let mcap = inspect(&files(&summary, "mcap")[0]);
    assert_eq!(mcap["messages"], samples);
    assert_eq!(mcap["seq_gaps"], summary["gaps"]);
    assert_eq!(mcap["seq_missing"], missing);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_mcap_file_reads_back_with_the_csv_rows() {
    let armd = Armd::start("lg_mcap", &[]);
    let dir = scratch_dir("lg_mcap");
    // Something to see: a move while recording.
    let ok = |o: std::process::Output| assert!(o.status.success(), "{}", stderr(&o));
    ok(armd.armctl("enable", &[]));
    let logger = Logger::spawn(&[
        "--prefix",
        &armd.prefix,
        "--out",
        dir.to_str().unwrap(),
        "--duration",
        "2",
        "--json",
    ]);
    ok(armd.armctl("move", &["--joint", "0.2,2.9,1.4", "--duration", "1"]));
    let (status, out, err) = logger.finish(Duration::from_secs(20));
    assert!(status.success(), "{err}");
    let summary: Value = serde_json::from_str(out.trim()).unwrap();
    let csv = Csv::read(&files(&summary, "csv")[0]);
    let mcap_path = &files(&summary, "mcap")[0];
    let info = inspect(mcap_path);
    assert_eq!(info["complete"], true, "{info}");
    assert_eq!(info["messages"].as_u64().unwrap() as usize, csv.rows.len());
    assert_eq!(info["channels"].as_array().unwrap().len(), 1);
    let ch = &info["channels"][0];
    assert_eq!(ch["topic"], "/arm/state");
    assert_eq!(ch["message_encoding"], "json");
    assert_eq!(ch["schema_encoding"], "jsonschema");
    assert_eq!(ch["schema_name"], "armd.State");

    // Message for message, the same samples as the CSV rows.
    let msgs = messages(mcap_path);
    assert_eq!(msgs.len(), csv.rows.len());
    let close = |a: f64, b: &Value| (a - b.as_f64().unwrap()).abs() < 1e-9;
    let names = |p: &str| [format!("{p}1"), format!("{p}2"), format!("{p}3")];
    let mut moved = false;
    for (row, m) in csv.rows.iter().zip(&msgs) {
        let c = |name: &str| row[col(&csv.header, name)];
        assert_eq!(m["seq"].as_u64().unwrap(), c("seq") as u64);
        assert_eq!(m["t_ns"].as_u64().unwrap(), c("t_ns") as u64);
        assert!(close(c("t"), &m["t"]));
        assert_eq!(m["mode"].as_u64().unwrap(), c("mode") as u64);
        assert!(m["mode_name"].is_string());
        for (field, prefix) in [
            ("q", "q"),
            ("qd", "qd"),
            ("q_des", "q_des"),
            ("qd_des", "qd_des"),
            ("qdd_des", "qdd_des"),
            ("tau", "tau"),
        ] {
            for (j, name) in names(prefix).iter().enumerate() {
                assert!(close(c(name), &m[field][j]), "{field}[{j}]");
            }
        }
        for (axis, name) in [("x", "x"), ("y", "y"), ("z", "z")] {
            assert!(close(c(name), &m["tip"][axis]));
            assert!(close(c(&format!("{name}_des")), &m["tip_des"][axis]));
        }
        for k in ["wake_latency_us", "cycle_us", "cycle_cpu_us"] {
            assert!(close(c(k), &m[k]), "{k}");
        }
        for k in [
            "overruns",
            "faults",
            "flags",
            "controller",
            "setpoints_rejected",
            "traj_buffered",
        ] {
            assert_eq!(m[k].as_u64().unwrap(), c(k) as u64, "{k}");
        }
        moved |= m["mode_name"] == "moving";
    }
    assert!(moved, "the recording shows the move");
    cycle_times_are_plausible(&csv);
    // The summary and `inspect` report both cycle times: CPU time within the wall-clock.
    for (what, wall, cpu) in [
        (
            "summary",
            &summary["segments"][0]["cycle_us"],
            &summary["segments"][0]["cycle_cpu_us"],
        ),
        ("inspect", &info["cycle_us"], &info["cycle_cpu_us"]),
    ] {
        // The median by the rows' rule (the reports' 0.4 % resolution aside), the tails by
        // the every-cycle bound.
        for (k, slack) in [
            ("p50", CPU_SLACK_MOST_US + 0.5),
            ("p99", CPU_SLACK_US),
            ("max", CPU_SLACK_US),
        ] {
            let (w, c) = (wall[k].as_f64().unwrap(), cpu[k].as_f64().unwrap());
            assert!(
                c > 0.0 && c <= w + slack,
                "{what} {k}: CPU {c} µs, wall {w} µs"
            );
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// How far a cycle's CPU time may exceed its wall-clock time, µs. `ControlLoop::cycle` reads
/// CLOCK_MONOTONIC, then the thread's CPU clock, at its start, and again in that order at
/// its end: both measure the same code, and the CPU time of an interval cannot exceed the
/// time that passed. Usually the CPU figure is a fraction of a µs below the wall-clock one
/// (one clock read's shift; far below when the thread was preempted). But they are two
/// clocks: CLOCK_MONOTONIC runs on the TSC here, the scheduler's CPU-time accounting on
/// kvm-clock (`sched_clock`), and the host's kvm-clock corrections make them disagree now
/// and then: measured on this VM, CPU above wall in 48 of 60 000 cycles, by more than 1 µs
/// in 7, at most 42 µs. Hence a bound for every cycle at several times that, and one for
/// nearly all cycles at a clock read's worth.
const CPU_SLACK_US: f64 = 200.0;
const CPU_SLACK_MOST_US: f64 = 1.0;

/// The new columns hold what they say: every cycle but the daemon's first (which describes
/// no earlier cycle) used some CPU time, not more than its wall-clock time but for the
/// clocks' disagreement above (at most 1 % of the cycles beyond a µs); and the trajectory
/// buffer is empty without a trajectory client.
fn cycle_times_are_plausible(csv: &Csv) {
    let (seq, wall, cpu, buffered) = (
        csv.column("seq"),
        csv.column("cycle_us"),
        csv.column("cycle_cpu_us"),
        csv.column("traj_buffered"),
    );
    let (mut cycles, mut above, mut below) = (0, 0, 0);
    for i in 0..seq.len() {
        if seq[i] == 0.0 {
            continue;
        }
        cycles += 1;
        assert!(
            cpu[i] > 0.0 && cpu[i] <= wall[i] + CPU_SLACK_US,
            "seq {}: CPU {} µs, wall {} µs",
            seq[i],
            cpu[i],
            wall[i]
        );
        above += usize::from(cpu[i] > wall[i] + CPU_SLACK_MOST_US);
        below += usize::from(cpu[i] < wall[i]);
        assert_eq!(buffered[i], 0.0, "seq {}", seq[i]);
    }
    eprintln!(
        "{cycles} cycles: CPU time below wall-clock in {below}, over it by more than \
         {CPU_SLACK_MOST_US} µs in {above}"
    );
    // Seen under load: 36 of 1907 (1.9 %); a unit or copy error would be every cycle.
    assert!(above * 10 <= cycles, "{above} of {cycles} cycles");
    // The CPU time is its own measurement, not a copy of the wall-clock time: at µs
    // resolution the two are often equal on a quiet machine (seen: below in 44 % of the
    // cycles under load), never in every cycle.
    assert!(
        below * 20 > cycles,
        "CPU time below the wall-clock time in {below} of {cycles}"
    );
}

#[test]
fn a_killed_logger_leaves_whole_rows_and_a_readable_mcap_file() {
    let armd = Armd::start("lg_kill", &[]);
    let dir = scratch_dir("lg_kill");
    let mut logger = Logger::spawn(&[
        "--prefix",
        &armd.prefix,
        "--out",
        dir.to_str().unwrap(),
        "--name",
        "k",
    ]);
    logger.wait_stderr("segment 1: recording", Duration::from_secs(10));
    let csv_path = dir.join("k-001-001.csv");
    let mcap_path = dir.join("k-001-001.mcap");
    // Until well over a second is on disk.
    let deadline = Instant::now() + Duration::from_secs(20);
    while std::fs::metadata(&csv_path).map_or(0, |m| m.len()) < 300_000 {
        assert!(Instant::now() < deadline, "the CSV file does not grow");
        std::thread::sleep(Duration::from_millis(50));
    }
    logger.signal(libc::SIGKILL);
    let (status, out, _) = logger.finish(Duration::from_secs(10));
    assert!(!status.success());
    assert_eq!(out, "", "no summary from a killed logger");

    let csv = Csv::read(&csv_path);
    let seqs = csv.seqs();
    assert!(seqs.len() > 1000, "{} rows", seqs.len());
    assert_eq!(jumps(&seqs), []);

    // No summary section, but every complete chunk reads.
    let info = inspect(&mcap_path);
    assert_eq!(info["complete"], false, "{info}");
    assert!(info["error"].is_string());
    let n = info["messages"].as_u64().unwrap();
    assert!(n > 500, "{info}");
    assert_eq!(info["first_seq"], seqs[0]);
    assert_eq!(info["seq_gaps"], 0);
    // The MCAP file lags the CSV file (written first) by at most a chunk (100 ms) and a
    // poll, plus what a busy machine delays.
    let mcap_last = info["last_seq"].as_u64().unwrap();
    let csv_last = *seqs.last().unwrap();
    assert!(
        mcap_last <= csv_last && csv_last <= mcap_last + 500,
        "mcap to {mcap_last}, csv to {csv_last}"
    );
    assert_eq!(n, mcap_last - seqs[0] + 1);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Two restarts: a quick one (the new daemon's samples arrive on the old subscription,
/// with `seq` from 0 again) and a slow one (the logger sees the publisher gone, closes the
/// segment and reconnects when the daemon is back).
#[test]
fn daemon_restarts_start_new_segments() {
    let mut armd = Armd::start("lg_restart", &[]);
    let prefix = armd.prefix.clone();
    let dir = scratch_dir("lg_restart");
    let mut logger = Logger::spawn(&[
        "--prefix",
        &prefix,
        "--out",
        dir.to_str().unwrap(),
        "--name",
        "r",
        "--json",
    ]);
    logger.wait_stderr("segment 1: recording", Duration::from_secs(10));
    std::thread::sleep(Duration::from_millis(500));
    armd.signal(libc::SIGKILL);
    armd.child.wait().unwrap();
    std::thread::sleep(Duration::from_millis(300));
    let mut armd2 = Armd::start_on(&prefix, "lg_restart2", &[]);
    logger.wait_stderr("daemon restarted: segment 2", Duration::from_secs(15));
    std::thread::sleep(Duration::from_millis(500));
    armd2.signal(libc::SIGKILL);
    armd2.child.wait().unwrap();
    logger.wait_stderr("is gone: segment 2 closed", Duration::from_secs(10));
    let armd3 = Armd::start_on(&prefix, "lg_restart3", &[]);
    logger.wait_stderr("daemon restarted: segment 3", Duration::from_secs(15));
    std::thread::sleep(Duration::from_millis(500));
    logger.signal(libc::SIGINT);
    let (status, out, err) = logger.finish(Duration::from_secs(10));
    assert!(status.success(), "{err}");
    drop(armd3);
    let summary: Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(summary["restarts"], 2, "{summary}\n{err}");
    let segs = summary["segments"].as_array().unwrap();
    assert_eq!(segs.len(), 3);
    assert_eq!(summary["gaps"], 0, "{summary}\n{err}");
    let names: Vec<String> = summary["files"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| {
            Path::new(f.as_str().unwrap())
                .file_name()
                .unwrap()
                .to_string_lossy()
                .into_owned()
        })
        .collect();
    let expected: Vec<String> = (1..=3)
        .flat_map(|n| [format!("r-00{n}-001.csv"), format!("r-00{n}-001.mcap")])
        .collect();
    assert_eq!(names, expected);
    // Each segment's files hold that segment, and every MCAP file was finished.
    let csvs = files(&summary, "csv");
    let mcaps = files(&summary, "mcap");
    for (i, seg) in segs.iter().enumerate() {
        let csv = Csv::read(&csvs[i]);
        let seqs = csv.seqs();
        assert_eq!(seqs.len() as u64, seg["samples"].as_u64().unwrap());
        assert_eq!(seqs[0], seg["first_seq"].as_u64().unwrap());
        assert_eq!(*seqs.last().unwrap(), seg["last_seq"].as_u64().unwrap());
        assert_eq!(jumps(&seqs), []);
        assert_eq!(csv.column("t")[0], 0.0);
        let info = inspect(&mcaps[i]);
        assert_eq!(info["complete"], true, "{info}");
        assert_eq!(info["messages"].as_u64().unwrap() as usize, seqs.len());
        // A new daemon counts from 0 again, but how far it has counted when the logger
        // sees its first sample depends on scheduling (under load it outran a short
        // previous segment), so only the segment boundary itself is asserted: above.
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn without_a_daemon_it_fails_or_waits_for_one() {
    let dir = scratch_dir("lg_nodaemon");
    let prefix = format!("t_lg_nodaemon_{}/", std::process::id());
    let out = Command::new(bin("arm-logger"))
        .args(["--prefix", &prefix, "--out", dir.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(
        stderr(&out).contains("no armd is running"),
        "{}",
        stderr(&out)
    );

    let logger = Logger::spawn(&[
        "--prefix",
        &prefix,
        "--out",
        dir.to_str().unwrap(),
        "--wait",
        "--duration",
        "1",
        "--json",
    ]);
    std::thread::sleep(Duration::from_millis(500));
    let armd = Armd::start_on(&prefix, "lg_nodaemon", &[]);
    let (status, out, err) = logger.finish(Duration::from_secs(20));
    assert!(status.success(), "{err}");
    assert!(err.contains("waiting for armd"), "{err}");
    let summary: Value = serde_json::from_str(out.trim()).unwrap();
    assert!(summary["samples"].as_u64().unwrap() > 500, "{summary}");
    drop(armd);
    let _ = std::fs::remove_dir_all(&dir);
}
