//! `arm-logger --remote` against a real daemon served by a real `arm-zenoh`: the recording
//! through the network is the local one (same header, same rows for the same cycles,
//! contiguous sequence numbers), the bridge's end is reported like a daemon's, and the
//! options that cannot work are refused by name.

use armd_tests::bridge::{free_port, Bridge};
use armd_tests::daemon::Armd;
use armd_tests::logger::Logger;
use armd_tests::{bin, col, read_csv, scratch_dir, stderr};
use serde_json::Value;
use std::collections::HashMap;
use std::path::Path;
use std::process::Command;
use std::time::Duration;

/// A logger that records for `--duration 3` can take this long to end (start-up included).
const LIMIT: Duration = Duration::from_secs(30);

struct Csv {
    header: Vec<String>,
    rows: Vec<Vec<f64>>,
}

impl Csv {
    fn read(path: &Path) -> Csv {
        let text =
            std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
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

    fn seqs(&self) -> Vec<u64> {
        let c = col(&self.header, "seq");
        self.rows.iter().map(|r| r[c] as u64).collect()
    }
}

/// Waits for the logger's end and reads its `--json` summary.
fn finish(logger: Logger, what: &str) -> (Value, String) {
    let (status, out, err) = logger.finish(LIMIT);
    assert!(status.success(), "{what} failed ({status}):\n{out}\n{err}");
    let summary: Value = serde_json::from_str(out.trim())
        .unwrap_or_else(|e| panic!("{what}: summary is not JSON ({e}): {out}\n{err}"));
    (summary, err)
}

fn logger_output(args: &[&str]) -> std::process::Output {
    Command::new(bin("arm-logger"))
        .args(args)
        .output()
        .expect("spawn arm-logger")
}

#[test]
fn records_through_arm_zenoh_what_the_local_logger_records() {
    let armd = Armd::start("remote_logger", &[]);
    let bridge = Bridge::start(&armd.prefix, "remote_logger", &[]);
    let dir = scratch_dir("remote_logger");
    let out = dir.to_str().unwrap();
    let common = ["--out", out, "--duration", "3", "--json"];
    // Both at once, so that they record (mostly) the same cycles.
    let remote = Logger::spawn_command(
        Command::new(bin("arm-logger"))
            .args(bridge.remote_args())
            .args(common)
            .args(["--name", "r"]),
    );
    let local = Logger::spawn_command(
        Command::new(bin("arm-logger"))
            .args(["--prefix", &armd.prefix])
            .args(common)
            .args(["--name", "l"]),
    );
    let (rs, rerr) = finish(remote, "arm-logger --remote");
    let (ls, lerr) = finish(local, "arm-logger");

    // The remote recording: one segment, no gap, reported as locally.
    assert!(
        rerr.contains("arm-logger: segment 1: recording from seq"),
        "{rerr}"
    );
    assert!(!rerr.contains("gap:"), "{rerr}");
    for k in ["gaps", "missing", "restarts"] {
        assert_eq!(rs[k], 0, "{k}: {rs}\n{rerr}");
        assert_eq!(ls[k], 0, "{k} (local): {ls}\n{lerr}");
    }
    let files: Vec<String> = rs["files"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f.as_str().unwrap().to_string())
        .collect();
    assert_eq!(
        files,
        [
            dir.join("r-001-001.csv").display().to_string(),
            dir.join("r-001-001.mcap").display().to_string()
        ],
        "{rs}"
    );

    let r = Csv::read(&dir.join("r-001-001.csv"));
    let l = Csv::read(&dir.join("l-001-001.csv"));
    assert_eq!(r.header, l.header, "the same columns");
    let documented = documented_columns();
    assert_eq!(
        r.header[..documented.len()],
        documented[..],
        "the README's columns first: {:?}",
        r.header
    );
    let seqs = r.seqs();
    assert_eq!(seqs.len() as u64, rs["samples"].as_u64().unwrap(), "{rs}");
    for w in seqs.windows(2) {
        assert_eq!(w[1], w[0] + 1, "a jump in seq through the bridge");
    }
    // Three seconds at 1 kHz, less the deadlines a busy machine skipped (no cycle, no
    // sample: the daemon counts them as overruns).
    let overruns = col(&r.header, "overruns");
    let skipped = (r.rows.last().unwrap()[overruns] - r.rows[0][overruns]) as usize;
    assert!(
        (2_800..=3_200).contains(&(seqs.len() + skipped)),
        "{} rows + {skipped} skipped deadlines",
        seqs.len()
    );
    let t = col(&r.header, "t");
    assert_eq!(r.rows[0][t], 0.0);

    // The daemon's values: at rest at the configured initial pose...
    let q: Vec<usize> = ["q1", "q2", "q3"]
        .iter()
        .map(|c| col(&r.header, c))
        .collect();
    for row in &r.rows {
        for (c, want) in q
            .iter()
            .zip([0.0, std::f64::consts::PI, std::f64::consts::FRAC_PI_2])
        {
            assert!(
                (row[*c] - want).abs() < 1e-9,
                "{} = {} at seq {}",
                r.header[*c],
                row[*c],
                row[1]
            );
        }
    }
    // ...and every column but `t` (from each file's first sample) equal to the local
    // recording's row for the same cycle.
    let local_rows: HashMap<u64, &Vec<f64>> = l.seqs().into_iter().zip(&l.rows).collect();
    let mut common_rows = 0;
    for row in &r.rows {
        let Some(lrow) = local_rows.get(&(row[1] as u64)) else {
            continue;
        };
        common_rows += 1;
        for (i, name) in r.header.iter().enumerate().filter(|(_, n)| *n != "t") {
            let (a, b) = (row[i], lrow[i]);
            assert!(
                a == b || (a.is_nan() && b.is_nan()),
                "{name} at seq {}: remote {a}, local {b}",
                row[1]
            );
        }
    }
    assert!(
        common_rows >= seqs.len() / 2,
        "only {common_rows} of {} cycles in both recordings",
        seqs.len()
    );

    // The MCAP file holds the same samples, and says where they came from.
    let o = logger_output(&["inspect", dir.join("r-001-001.mcap").to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let mcap: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(mcap["complete"], true, "{mcap}");
    assert_eq!(mcap["messages"].as_u64(), Some(seqs.len() as u64), "{mcap}");
    assert_eq!(mcap["seq_gaps"], 0, "{mcap}");
    let raw = std::fs::read(dir.join("r-001-001.mcap")).unwrap();
    let place = format!("robot `{}` via {}", bridge.robot, bridge.endpoint);
    assert!(
        raw.windows(place.len()).any(|w| w == place.as_bytes()),
        "the metadata names {place}"
    );

    // A robot that this bridge does not serve: said at once, exit 1.
    let o = logger_output(&[
        "--remote",
        &bridge.endpoint,
        "--robot",
        "nobody-here",
        "--out",
        out,
        "--duration",
        "1",
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("no arm-zenoh serves robot `nobody-here`"),
        "{}",
        stderr(&o)
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// The first CSV columns, as arm-logger's README lists them (the rest is checked against
/// the local logger's header).
fn documented_columns() -> Vec<String> {
    let mut c = vec!["t", "seq", "mode"];
    c.extend(["q1", "q2", "q3", "qd1", "qd2", "qd3"]);
    c.extend(["q_des1", "q_des2", "q_des3"]);
    c.extend(["qd_des1", "qd_des2", "qd_des3"]);
    c.extend(["qdd_des1", "qdd_des2", "qdd_des3"]);
    c.extend(["tau1", "tau2", "tau3"]);
    c.extend(["x", "y", "z", "x_des", "y_des", "z_des"]);
    c.into_iter().map(String::from).collect()
}

#[test]
fn the_bridge_going_away_closes_the_segment_like_a_daemon_exit() {
    let armd = Armd::start("remote_logger_gone", &[]);
    let bridge = Bridge::start(&armd.prefix, "remote_logger_gone", &[]);
    let dir = scratch_dir("remote_logger_gone");
    let mut logger = Logger::spawn_command(
        Command::new(bin("arm-logger"))
            .args(bridge.remote_args())
            .args(["--out", dir.to_str().unwrap(), "--format", "csv", "--json"])
            .args(["--name", "g"]),
    );
    logger.wait_stderr("segment 1: recording from seq", Duration::from_secs(20));
    let place = format!("robot `{}` via {}", bridge.robot, bridge.endpoint);
    drop(bridge);
    logger.wait_stderr(
        &format!("arm-logger: armd on {place} is gone: segment 1 closed after seq"),
        Duration::from_secs(20),
    );
    logger.signal(libc::SIGINT);
    let (summary, err) = finish(logger, "arm-logger --remote");
    assert_eq!(summary["gaps"], 0, "{summary}\n{err}");
    let csv = Csv::read(&dir.join("g-001-001.csv"));
    assert_eq!(
        csv.rows.len() as u64,
        summary["samples"].as_u64().unwrap(),
        "{summary}"
    );
    assert!(!csv.rows.is_empty());
    drop(armd);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn no_bridge_and_offline_subcommands_are_refused_by_name() {
    let dir = scratch_dir("remote_logger_refused");
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    // Nothing listens there: exit 1, saying what was tried.
    let o = logger_output(&[
        "--remote",
        &endpoint,
        "--robot",
        "r1",
        "--out",
        dir.to_str().unwrap(),
        "--duration",
        "1",
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains(&format!("cannot open a Zenoh session to {endpoint}")),
        "{}",
        stderr(&o)
    );
    // `inspect` reads a file: --remote is refused, naming it, exit 2.
    let o = logger_output(&["inspect", "x.mcap", "--remote", &endpoint]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("--remote does not apply to `arm-logger inspect`"),
        "{}",
        stderr(&o)
    );
    // A robot name that cannot be a key expression chunk: a bad argument.
    let o = logger_output(&[
        "--remote",
        &endpoint,
        "--robot",
        "a/b",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("`a/b`"), "{}", stderr(&o));
    let _ = std::fs::remove_dir_all(&dir);
}
