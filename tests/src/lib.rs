//! Helpers for the end-to-end tests: locate the workspace's binaries and run them.
//!
//! `cargo test --workspace` builds every binary before any test runs (each binary's package
//! has an integration test of its own), so the binaries sit beside this crate's test
//! executables in the target directory.

#![deny(missing_docs)]

pub mod bridge;
pub mod daemon;
pub mod logger;
pub mod need;
pub mod reference;
pub mod ros2;
pub mod traj;
pub mod vdev;
pub mod workspace;

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output};
use std::time::{Duration, Instant};

/// Path of a workspace binary, e.g. `bin("armctl")`.
pub fn bin(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("current_exe");
    // target/<profile>/deps/<test> → target/<profile>/<name>
    let dir = exe.parent().and_then(|d| d.parent()).expect("target dir");
    let path = dir.join(name);
    assert!(
        path.exists(),
        "{} is not built: run the tests with `cargo test --workspace`",
        path.display()
    );
    path
}

/// Runs a workspace binary to completion.
pub fn run(name: &str, args: &[&str]) -> Output {
    Command::new(bin(name)).args(args).output().expect("spawn")
}

/// Waits for `child` (started with its output piped) and returns its output; kills it and
/// fails, naming `what` and with what it printed, after `timeout`.
pub fn finish(mut child: Child, timeout: Duration, what: &str) -> Output {
    let deadline = Instant::now() + timeout;
    while child.try_wait().expect("wait").is_none() {
        if Instant::now() > deadline {
            let _ = child.kill();
            let out = child.wait_with_output().unwrap();
            panic!(
                "{what} did not finish within {timeout:?}\nstdout: {}\nstderr: {}",
                stdout(&out),
                stderr(&out)
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().unwrap()
}

/// Standard output as text.
pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Standard error as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A fresh, empty directory for one test's files.
pub fn scratch_dir(test: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("armd-test-{}-{test}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("create scratch dir");
    dir
}

/// Parses a CSV with a header row into (header, rows of numbers).
pub fn read_csv(text: &str) -> (Vec<String>, Vec<Vec<f64>>) {
    let mut lines = text.lines();
    let header = lines
        .next()
        .unwrap_or("")
        .split(',')
        .map(str::to_string)
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(|v| v.parse().expect("number")).collect())
        .collect();
    (header, rows)
}

/// Column index by name.
pub fn col(header: &[String], name: &str) -> usize {
    header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name}"))
}

/// The numbers of a JSON array.
pub fn floats(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .expect("a JSON array")
        .iter()
        .map(|x| x.as_f64().expect("a number"))
        .collect()
}

/// `armctl identify TRAIN --validate CHECK --out OUT`, then `extra`, then `--json`.
pub fn identify_json(train: &Path, check: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "identify",
        train.to_str().unwrap(),
        "--validate",
        check.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    args.push("--json");
    run("armctl", &args)
}

/// `armd --check-config FILE`, run to completion.
pub fn check_config(file: &Path) -> Output {
    Command::new(bin("armd"))
        .arg("--check-config")
        .arg(file)
        .output()
        .expect("spawn")
}

/// CLOCK_REALTIME − CLOCK_MONOTONIC, ns: how the ROS 2 paths map the daemon's stamps to the
/// system clock, read here on its own (not through the clients' `armd_client::clock`, which
/// is what the tests check).
pub fn clock_offset_ns() -> i128 {
    let read = |c| {
        let mut ts = libc::timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        // SAFETY: clock_gettime writes the valid timespec it is given.
        unsafe { libc::clock_gettime(c, &mut ts) };
        i128::from(ts.tv_sec) * 1_000_000_000 + i128::from(ts.tv_nsec)
    };
    let a = read(libc::CLOCK_MONOTONIC);
    let r = read(libc::CLOCK_REALTIME);
    r - a
}

/// Runs `armctl <sub> --prefix PREFIX <args…>` (the daemon a test started on that prefix).
pub fn armctl_on(prefix: &str, sub: &str, args: &[&str]) -> Output {
    Command::new(bin("armctl"))
        .arg(sub)
        .args(["--prefix", prefix])
        .args(args)
        .output()
        .expect("spawn armctl")
}

/// Sends `sig` to the process `pid`, a child this test started (and has not reaped).
pub fn signal(pid: u32, sig: libc::c_int) {
    // SAFETY: kill(2) takes any pid and signal; our own child's pid is still its own.
    unsafe { libc::kill(pid as libc::pid_t, sig) };
}
