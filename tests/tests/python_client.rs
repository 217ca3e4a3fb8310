//! The Python examples read the live state and send a buffered trajectory with iceoryx2's
//! own Python package, from the documented layout alone. CI installs the package
//! (`.ci/run` sets ARMD_TEST_REQUIRE=all so that a missing package fails there); elsewhere
//! the tests are skipped and say why (`armd_tests::need`).

use armd_client::Connection;
use armd_ipc_types::{flag, Mode};
use armd_tests::daemon::{wait_state, Armd};
use armd_tests::need::{require, PY_ICEORYX2};
use armd_tests::{stderr, stdout};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

#[test]
fn python_example_reads_contiguous_state() {
    if !require(PY_ICEORYX2) {
        return;
    }
    let armd = Armd::start("python", &[]);
    let out = Command::new("python3")
        .args([
            "../clients/python/read_state.py",
            "--prefix",
            &armd.prefix,
            "--count",
            "200",
        ])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    let lines: Vec<String> = stdout(&out).lines().map(str::to_string).collect();
    assert_eq!(lines.len(), 200);
    assert!(
        lines[0].contains("disabled") && lines[0].contains("tip +0.000 +0.000 -20.000"),
        "{}",
        lines[0]
    );
    assert!(!stderr(&out).contains("gap"), "{}", stderr(&out));
}

/// The trajectory example, written from `ipc-types/README.md` alone, against the real
/// daemon: it enables the arm, takes control over request-response, sends the cubic of
/// joint 1 as buffered points and waits for the end, then releases control. The daemon's
/// own counters and state stream must say the same: every point accepted, one trajectory
/// completed, the arm moved by the size and came back to hold, nobody in control.
#[test]
fn python_example_sends_a_buffered_trajectory_and_releases_control() {
    if !require(PY_ICEORYX2) {
        return;
    }
    let armd = Armd::start("python_traj", &[]);
    let conn = Connection::connect(&armd.prefix, "python-traj-test").unwrap();
    let states = conn.state_subscriber().unwrap();
    let diagnostics = conn.diagnostics_subscriber().unwrap();
    let mut child = Command::new("python3")
        .args([
            "../clients/python/send_trajectory.py",
            "--prefix",
            &armd.prefix,
            "--enable",
            "--size",
            "0.2",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Watch the arm while the client runs: the peak of joint 1's desired angle.
    let deadline = Instant::now() + Duration::from_secs(60);
    let (mut peak, mut tracked) = (f64::MIN, false);
    let status = loop {
        states.drain(|s| {
            peak = peak.max(s.q_des[0]);
            tracked |= s.mode == Mode::Tracking.code();
        });
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        assert!(Instant::now() < deadline, "send_trajectory.py did not end");
        std::thread::sleep(Duration::from_millis(5));
    };
    let out = child.wait_with_output().unwrap();
    let (text, err) = (stdout(&out), stderr(&out));
    assert!(status.success(), "{status}\n{text}\n{err}");
    for line in ["took control", "trajectory finished", "released control"] {
        assert!(text.contains(line), "no `{line}` in:\n{text}");
    }
    assert!(tracked, "the daemon never followed the trajectory");
    assert!(
        (peak - 0.2).abs() < 1e-3,
        "joint 1's desired peak {peak} rad"
    );
    let end = wait_state(&conn, Duration::from_secs(5), "holding, released", |s| {
        s.mode == Mode::Hold.code() && s.flags & flag::CONTROL_HELD == 0
    });
    assert!(
        end.q_des[0].abs() < 1e-9,
        "joint 1 held at {} rad",
        end.q_des[0]
    );
    let d = loop {
        let d = diagnostics
            .next(Duration::from_secs(5))
            .expect("diagnostics");
        if d.t_ns >= end.t_ns {
            break d;
        }
    };
    // 2 s of points every 20 ms, both ends included.
    assert_eq!(
        (d.points_accepted, d.points_rejected.iter().sum::<u64>()),
        (101, 0),
        "{d:?}"
    );
    assert_eq!(
        (d.points_lost, d.traj_underruns, d.traj_completed),
        (0, 0, 1),
        "{d:?}"
    );
}
