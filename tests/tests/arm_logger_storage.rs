//! `arm-logger` as a long-running service, against the real `armd`: the compact CDR
//! encoding and compressed chunks read back by every reader (arm-logger inspect, armctl
//! plot, and the MCAP project's own Python reader and ROS 2 decoder), retention within a
//! budget across runs, decimation with exact gap accounting, and a full disk (a real tmpfs
//! in a private mount namespace) reported once, counted and outlived.

use armd_tests::daemon::Armd;
use armd_tests::logger::{run_logger, Logger};
use armd_tests::need::{require, require_for, Need, PY_MCAP};
use armd_tests::{bin, col, read_csv, scratch_dir, stderr, stdout};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

fn files(summary: &Value) -> Vec<PathBuf> {
    summary["files"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| PathBuf::from(f.as_str().unwrap()))
        .collect()
}

fn with_ext(files: &[PathBuf], ext: &str) -> Vec<PathBuf> {
    files
        .iter()
        .filter(|f| f.extension().is_some_and(|e| e == ext))
        .cloned()
        .collect()
}

/// `arm-logger inspect [--messages] FILE`.
fn inspect(path: &Path, messages: bool) -> String {
    let mut cmd = Command::new(bin("arm-logger"));
    cmd.arg("inspect");
    if messages {
        cmd.arg("--messages");
    }
    let out = cmd.arg(path).output().unwrap();
    assert!(out.status.success(), "inspect: {}", stderr(&out));
    stdout(&out)
}

/// Messages of an MCAP file as the MCAP project's Python reader yields them through its
/// indexed path (`make_reader(f).iter_messages()`), which needs a footer; `None` without
/// the package (skipped by `armd_tests::need`'s policy).
fn indexed_reader_messages(path: &Path) -> Option<usize> {
    if !require_for(PY_MCAP, "the indexed MCAP reader") {
        return None;
    }
    let script = "import sys\nfrom mcap.reader import make_reader\n\
                  with open(sys.argv[1], 'rb') as f:\n    \
                  print(sum(1 for _ in make_reader(f).iter_messages()))";
    let out = Command::new("python3")
        .args(["-c", script])
        .arg(path)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}: {}", path.display(), stderr(&out));
    Some(stdout(&out).trim().parse().unwrap())
}

/// Every sample the logger received is written, left out by `--rate-hz`, or counted as
/// unwritten, and every segment's gaps are exact.
fn assert_accounts_add_up(summary: &Value) {
    let mut received = 0;
    for seg in summary["segments"].as_array().unwrap() {
        let n = |k: &str| seg[k].as_u64().unwrap();
        assert_eq!(
            n("samples") + n("missing"),
            n("last_seq") - n("first_seq") + 1
        );
        received += n("samples");
    }
    let n = |k: &str| summary[k].as_u64().unwrap();
    assert_eq!(
        n("samples") + n("decimated") + n("unwritten"),
        received,
        "{summary}"
    );
}

#[test]
fn cdr_in_zstd_chunks_reads_back_in_every_reader() {
    let armd = Armd::start("lgs_cdr", &[]);
    let dir = scratch_dir("lgs_cdr");
    let ok = |o: std::process::Output| assert!(o.status.success(), "{}", stderr(&o));
    ok(armd.armctl("enable", &[]));
    let logger = Logger::spawn(&[
        "--prefix",
        &armd.prefix,
        "--out",
        dir.to_str().unwrap(),
        "--encoding",
        "cdr",
        "--compression",
        "zstd",
        "--duration",
        "2",
        "--json",
    ]);
    ok(armd.armctl("move", &["--joint", "0.2,2.9,1.4", "--duration", "1"]));
    let (status, out, err) = logger.finish(Duration::from_secs(20));
    assert!(status.success(), "{err}");
    let summary: Value = serde_json::from_str(out.trim()).unwrap();
    assert_accounts_add_up(&summary);
    let files = files(&summary);
    let (csv_path, mcap_path) = (&with_ext(&files, "csv")[0], &with_ext(&files, "mcap")[0]);
    let (header, rows) = read_csv(&std::fs::read_to_string(csv_path).unwrap());
    let c = |row: &[f64], name: &str| row[col(&header, name)];

    let info: Value = serde_json::from_str(inspect(mcap_path, false).trim()).unwrap();
    assert_eq!(info["complete"], true, "{info}");
    assert_eq!(info["channels"][0]["message_encoding"], "cdr");
    assert_eq!(info["channels"][0]["schema_encoding"], "ros2msg");
    assert_eq!(info["channels"][0]["schema_name"], "armd_msgs/msg/State");
    assert_eq!(info["messages"].as_u64().unwrap() as usize, rows.len());
    assert_eq!(info["invalid"], 0);

    // arm-logger's own reading of the CDR messages: the CSV rows, sample for sample.
    let msgs: Vec<Value> = inspect(mcap_path, true)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(msgs.len(), rows.len());
    // (serde_json's parser, unlike Rust's and Python's, may be an ulp off.)
    let close = |a: &Value, b: f64| (a.as_f64().unwrap() - b).abs() <= 1e-15 * b.abs().max(1.0);
    let mut moved = false;
    for (row, m) in rows.iter().zip(&msgs) {
        assert_eq!(m["seq"].as_u64().unwrap(), c(row, "seq") as u64);
        assert!(close(&m["q"][1], c(row, "q2")));
        assert!(close(&m["tip"]["x"], c(row, "x")));
        moved |= m["mode_name"] == "moving";
    }
    assert!(moved, "the move is in the file");

    // The MCAP project's reader and ROS 2 decoder, from the schema in the file alone.
    if require_for(PY_MCAP, "the Python reader's check") {
        let out = Command::new("python3")
            .arg("../clients/python/read_log.py")
            .arg(mcap_path)
            .output()
            .unwrap();
        assert!(out.status.success(), "read_log.py: {}", stderr(&out));
        let py: Vec<Value> = stdout(&out)
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect();
        assert_eq!(py.len(), rows.len());
        for (row, m) in rows.iter().zip(&py) {
            assert_eq!(m["seq"].as_u64().unwrap(), c(row, "seq") as u64);
            assert_eq!(m["t_ns"].as_u64().unwrap(), c(row, "t_ns") as u64);
            for j in 0..3 {
                let name = format!("q{}", j + 1);
                assert!(close(&m["q"][j], c(row, &name)), "{name}");
                let name = format!("tau{}", j + 1);
                assert!(close(&m["tau"][j], c(row, &name)), "{name}");
            }
            assert!(close(&m["tip_des"]["z"], c(row, "z_des")));
            assert_eq!(m["mode"].as_u64().unwrap(), c(row, "mode") as u64);
            assert_eq!(
                m["traj_buffered"].as_u64().unwrap(),
                c(row, "traj_buffered") as u64
            );
        }
    }

    // armctl plot reads the MCAP file as it reads the CSV file.
    for (log, name) in [(mcap_path, "m.svg"), (csv_path, "c.svg")] {
        let svg = dir.join(name);
        let out = Command::new(bin("armctl"))
            .arg("plot")
            .arg(log)
            .arg("-o")
            .arg(&svg)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "plot {}: {}",
            log.display(),
            stderr(&out)
        );
    }
    let (m, c) = (
        std::fs::read_to_string(dir.join("m.svg")).unwrap(),
        std::fs::read_to_string(dir.join("c.svg")).unwrap(),
    );
    assert_eq!(m, c, "the same plot from either file");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Two runs into one directory under a 0.6 MB budget with 50 kB parts: the second run
/// deletes the first run's oldest parts too, never a file the logger did not write.
#[test]
fn retention_keeps_the_directory_within_budget_across_runs() {
    let armd = Armd::start("lgs_budget", &[]);
    let dir = scratch_dir("lgs_budget");
    let foreign = dir.join("notes-001-001.csv");
    std::fs::write(&foreign, "kept").unwrap();
    let args = |name: &str| {
        vec![
            "--prefix".to_string(),
            armd.prefix.clone(),
            "--out".into(),
            dir.to_str().unwrap().into(),
            "--name".into(),
            name.into(),
            "--format".into(),
            "mcap".into(),
            "--compression".into(),
            "none".into(),
            "--max-total-mb".into(),
            "0.6".into(),
            "--rotate-mb".into(),
            "0.05".into(),
            "--duration".into(),
            "2".into(),
            "--json".into(),
        ]
    };
    let run = |name: &str| {
        let a = args(name);
        run_logger(&a.iter().map(String::as_str).collect::<Vec<_>>())
    };
    let (first, _) = run("one");
    let (second, err) = run("two");
    for s in [&first, &second] {
        assert_accounts_add_up(s);
    }
    let deleted: Vec<String> = second["deleted_files"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f.as_str().unwrap().to_string())
        .collect();
    assert!(
        deleted.iter().any(|f| f.contains("/one-")),
        "the first run's parts go first: {deleted:?}"
    );
    assert!(err.contains("retention: deleted"), "{err}");
    let mut total = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        if name.ends_with(".mcap") {
            total += std::fs::metadata(&path).unwrap().len();
            let info: Value = serde_json::from_str(inspect(&path, false).trim()).unwrap();
            assert_eq!(info["complete"], true, "{name}");
        }
    }
    assert!(total <= 600_000, "{total} bytes on disk");
    assert!(total > 250_000, "{total}: no more deleted than needed");
    assert_eq!(std::fs::read_to_string(&foreign).unwrap(), "kept");
    // The newest parts are there, the oldest of the second run's at most gone.
    let last = with_ext(&files(&second), "mcap");
    assert!(last.last().unwrap().exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn decimation_keeps_one_sample_per_period_and_gaps_stay_exact() {
    let armd = Armd::start("lgs_rate", &[]);
    let dir = scratch_dir("lgs_rate");
    let (summary, _) = run_logger(&[
        "--prefix",
        &armd.prefix,
        "--out",
        dir.to_str().unwrap(),
        "--format",
        "csv",
        "--rate-hz",
        "100",
        "--duration",
        "2",
        "--json",
    ]);
    assert_accounts_add_up(&summary);
    let csv = &with_ext(&files(&summary), "csv")[0];
    let (header, rows) = read_csv(&std::fs::read_to_string(csv).unwrap());
    let t_ns: Vec<u64> = rows
        .iter()
        .map(|r| r[col(&header, "t_ns")] as u64)
        .collect();
    // One sample per 10 ms slot of the daemon's clock: distinct slots, in order.
    let slots: Vec<u64> = t_ns.iter().map(|t| t / 10_000_000).collect();
    assert!(slots.windows(2).all(|w| w[1] > w[0]), "{slots:?}");
    let n = |k: &str| summary[k].as_u64().unwrap();
    assert!(n("decimated") > 8 * n("samples"), "{summary}");
    // inspect reads the CSV file too.
    let info: Value = serde_json::from_str(inspect(csv, false).trim()).unwrap();
    assert_eq!(info["complete"], true, "{info}");
    assert_eq!(info["messages"].as_u64().unwrap() as usize, rows.len());
    assert_eq!(info["first_log_time_ns"].as_u64().unwrap(), t_ns[0]);
    assert!(n("samples") >= 100, "{summary}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Fills the file system holding `dir` (as seen by another mount namespace through
/// /proc/PID/root) with one file until it is full.
fn fill(path: &Path) {
    use std::io::Write;
    let mut f = std::fs::File::create(path).unwrap();
    let block = vec![0u8; 64 * 1024];
    loop {
        match f.write(&block) {
            Ok(0) => break,
            Ok(_) => {}
            Err(e) if e.raw_os_error() == Some(libc::ENOSPC) => break,
            Err(e) => panic!("filling {}: {e}", path.display()),
        }
    }
}

/// The bytes of the files in `dir` whose names end in `ext`.
fn bytes_of(dir: &Path, ext: &str) -> u64 {
    std::fs::read_dir(dir)
        .map(|d| {
            d.filter_map(Result::ok)
                .filter(|e| e.file_name().to_string_lossy().ends_with(ext))
                .map(|e| e.metadata().map_or(0, |m| m.len()))
                .sum()
        })
        .unwrap_or(0)
}

/// Waits until the CSV files in `dir` hold at least `min` bytes.
fn wait_csv_bytes(dir: &Path, min: u64) {
    let deadline = Instant::now() + Duration::from_secs(30);
    while bytes_of(dir, ".csv") < min {
        assert!(
            Instant::now() < deadline,
            "the CSV files did not grow to {min} bytes ({})",
            bytes_of(dir, ".csv")
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn a_full_disk_is_reported_once_counted_and_outlived() {
    // Root: a tmpfs in a private mount namespace.
    if !require(Need::Root) {
        return;
    }
    let armd = Armd::start("lgs_full", &[]);
    let scratch = scratch_dir("lgs_full");
    let disk = scratch.join("disk");
    let kept = scratch.join("kept");
    std::fs::create_dir_all(&disk).unwrap();
    std::fs::create_dir_all(&kept).unwrap();
    // A 3 MB tmpfs visible to this shell and its logger only (unshare -m makes mounts
    // private to the new namespace); when the logger ends, its files are copied out, then
    // the namespace and the tmpfs vanish with the shell. The logger's own budget (2 MB)
    // keeps it from filling the tmpfs by itself: the test's filler file does.
    let script = r#"mount -t tmpfs -o size=3m armd-test "$1" || exit 97
"$3" --prefix "$4" --out "$1" --format both --compression zstd --rotate-mb 0.2 \
    --max-total-mb 2 --json &
echo "$!" > "$2/pid"
wait "$!"; rc=$?
cp -a "$1"/. "$2"/
exit "$rc""#;
    let mut logger = Logger::spawn_command(
        Command::new("unshare")
            .args([
                "--mount",
                "--propagation",
                "private",
                "sh",
                "-c",
                script,
                "sh",
            ])
            .arg(&disk)
            .arg(&kept)
            .arg(bin("arm-logger"))
            .arg(&armd.prefix),
    );
    logger.wait_stderr("segment 1: recording", Duration::from_secs(20));
    let pid: u32 = std::fs::read_to_string(kept.join("pid"))
        .unwrap()
        .trim()
        .parse()
        .unwrap();
    // The logger's view of its directory: inside its mount namespace.
    let inside = PathBuf::from(format!("/proc/{pid}/root")).join(disk.strip_prefix("/").unwrap());
    wait_csv_bytes(&inside, 100_000);
    fill(&inside.join("filler"));
    logger.wait_stderr("the disk is full", Duration::from_secs(30));
    std::fs::remove_file(inside.join("filler")).unwrap();
    logger.wait_stderr("there is room on the disk again", Duration::from_secs(30));
    // Recording goes on.
    wait_csv_bytes(&inside, bytes_of(&inside, ".csv") + 50_000);
    armd_tests::signal(pid, libc::SIGTERM);
    let (status, out, err) = logger.finish(Duration::from_secs(30));
    assert!(status.success(), "{status}: {err}");
    assert_eq!(
        err.matches("the disk is full").count(),
        1,
        "said once: {err}"
    );
    let summary: Value = serde_json::from_str(out.trim()).unwrap();
    assert_accounts_add_up(&summary);
    assert_eq!(summary["disk_full"], 1);
    assert!(summary["unwritten"].as_u64().unwrap() > 0, "{summary}");
    // Every file the summary lists is intact (copied out of the tmpfs): whole CSV rows,
    // MCAP files read to their last complete chunk, each part's two files the same samples,
    // and all of them together exactly the samples the summary says were written.
    let mut rows_total = 0;
    for csv in with_ext(&files(&summary), "csv") {
        let name = csv.file_name().unwrap();
        let text = std::fs::read_to_string(kept.join(name)).unwrap();
        assert!(text.ends_with('\n'), "{name:?} ends with a whole row");
        let (header, rows) = read_csv(&text);
        assert!(rows.iter().all(|r| r.len() == header.len()));
        let mcap = kept.join(name).with_extension("mcap");
        let info: Value = serde_json::from_str(inspect(&mcap, false).trim()).unwrap();
        assert_eq!(
            info["messages"].as_u64().unwrap() as usize,
            rows.len(),
            "{name:?}"
        );
        if let Some(first) = rows.first() {
            assert_eq!(
                info["first_seq"].as_u64().unwrap(),
                first[col(&header, "seq")] as u64
            );
        }
        rows_total += rows.len() as u64;
    }
    assert_eq!(rows_total, summary["samples"].as_u64().unwrap());
    // Every file the logger left, listed or not, is a readable part: no empty files (parts
    // that never got a sample are removed, their reserve pages too), every CSV inspects,
    // and every MCAP file, the one cut at the full disk included, has its footer: the MCAP
    // project's indexed reader reads all its messages, as many as its CSV has rows.
    let listed = files(&summary);
    for entry in std::fs::read_dir(&kept).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        // The test's own file, and retention's manifest (docs: arm-logger's README).
        if name == "pid" || name == ".arm-logger-parts" {
            continue;
        }
        assert!(
            listed.iter().any(|f| f.file_name() == path.file_name()),
            "{name} was left but is not in the summary"
        );
        assert!(
            std::fs::metadata(&path).unwrap().len() > 0,
            "{name} is empty"
        );
        if name.ends_with(".mcap") {
            let text = std::fs::read_to_string(path.with_extension("csv")).unwrap();
            let rows = read_csv(&text).1.len();
            if let Some(n) = indexed_reader_messages(&path) {
                assert_eq!(
                    n, rows,
                    "{name}: the MCAP reader's messages vs its CSV rows"
                );
            }
        } else {
            inspect(&path, false);
        }
    }
    // The daemon never noticed: still running, no fault.
    let status = armd.armctl("status", &["--json"]);
    assert!(status.status.success(), "{}", stderr(&status));
    let status: Value = serde_json::from_str(stdout(&status).trim()).unwrap();
    assert_eq!(status["faults"], serde_json::json!([]), "{status}");
    assert_ne!(status["mode"], "faulted", "{status}");
    std::fs::remove_dir_all(&scratch).unwrap();
}
