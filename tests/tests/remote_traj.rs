//! Trajectories over Zenoh: `arm-traj --remote` through a real `arm-zenoh` into the
//! daemon's time-stamped buffer, a remote client that vanishes mid-run, and a bridge that
//! is restarted under a running daemon.

use armd_client::Connection;
use armd_ipc_types::Mode;
use armd_tests::bridge::Bridge;
use armd_tests::daemon::{wait_state, Armd};
use armd_tests::traj::{self, finish};
use armd_tests::{bin, scratch_dir, stderr, stdout};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

/// As in arm_traj_e2e.rs: a speed limit that a skipped deadline's speed estimate does not
/// trip on this shared 2-core machine (the tests are about the stream).
const CONFIG: &str = "[limits]\nqd_max_rad_s = [40.0, 40.0, 40.0]\n";

fn start(test: &str) -> (Armd, PathBuf, Bridge) {
    let config = scratch_dir(test).join("armd.toml");
    std::fs::write(&config, CONFIG).unwrap();
    let armd = Armd::start(test, &["--config", config.to_str().unwrap()]);
    let bridge = Bridge::start(&armd.prefix, test, &[]);
    (armd, config, bridge)
}

/// `arm-traj --remote … --no-progress --config C <args…>` (or local with `bridge` None),
/// started with its output piped.
fn arm_traj(armd: &Armd, config: &Path, bridge: Option<&Bridge>, args: &[&str]) -> Child {
    let target: Vec<&str> = match bridge {
        Some(b) => b.remote_args().to_vec(),
        None => vec!["--prefix", &armd.prefix],
    };
    traj::spawn(&mut traj::command(&target, Some(config), args))
}

fn report(out: &Output) -> Value {
    assert!(out.status.success(), "{}\n{}", stdout(out), stderr(out));
    serde_json::from_str(stdout(out).trim()).unwrap_or_else(|e| panic!("{e}: {}", stdout(out)))
}

/// Waits until the daemon tracks `child`'s trajectory for a second; panics with the
/// child's stderr if it exits first.
fn tracking_a_second(conn: &Connection, child: &mut Child) {
    let t0 = Instant::now();
    let sub = conn.state_subscriber_with_buffer(1).unwrap();
    let mut since = None;
    loop {
        if let Some(code) = child.try_wait().unwrap() {
            let mut err = String::new();
            if let Some(mut e) = child.stderr.take() {
                let _ = std::io::Read::read_to_string(&mut e, &mut err);
            }
            panic!("arm-traj exited ({code}) before tracking a second: {err}");
        }
        assert!(
            t0.elapsed() < Duration::from_secs(40),
            "no tracking within 40 s"
        );
        if let Some(s) = sub.next(Duration::from_millis(50)) {
            if s.mode == Mode::Tracking.code() {
                let start = *since.get_or_insert(s.t_ns);
                if s.t_ns > start + 1_000_000_000 {
                    return;
                }
            }
        }
    }
}

fn status(armd: &Armd) -> Value {
    let out = armd.armctl("status", &["--json"]);
    assert!(out.status.success(), "{}", stderr(&out));
    serde_json::from_str(&stdout(&out)).unwrap()
}

#[test]
fn a_remote_circle_runs_through_the_buffer_and_tracks_as_a_local_one() {
    let (armd, config, bridge) = start("remote_circle");
    assert!(armd.armctl("enable", &[]).status.success());
    // The local run first: it also brings the arm to the circle's top, so both runs after
    // it start there and their metrics (taken after any lead-in) compare directly.
    let local = report(&finish(
        arm_traj(&armd, &config, None, &["--json", "circle"]),
        Duration::from_secs(120),
    ));
    let remote = report(&finish(
        arm_traj(&armd, &config, Some(&bridge), &["--json", "circle"]),
        Duration::from_secs(120),
    ));
    eprintln!("local {local}\nremote {remote}");
    assert_eq!(remote["completed"], Value::Bool(true), "{remote}");
    assert_eq!(remote["rejected"].as_u64(), Some(0), "{remote}");
    assert_eq!(remote["underruns"].as_u64(), Some(0), "{remote}");
    let rms = |v: &Value| v["rms_cartesian_in"].as_f64().unwrap();
    // The same daemon follows the same buffered points: the network adds no error unless
    // it delays a point past its time (it did not: no underrun). 30 %, as the local test
    // allows between runs, for the daemon's skipped deadlines on a shared machine.
    assert!(
        (rms(&remote) - rms(&local)).abs() <= 0.3 * rms(&local),
        "remote RMS {} in vs local {} in",
        rms(&remote),
        rms(&local)
    );
    let s = status(&armd);
    assert_eq!(s["mode"], "hold", "{s}");
    assert!(s["control"].is_null(), "released at the end: {s}");
}

#[test]
fn a_remote_client_killed_mid_run_leaves_the_arm_holding_and_control_free() {
    let (armd, config, bridge) = start("remote_vanish");
    assert!(armd.armctl("enable", &[]).status.success());
    let conn = Connection::connect(&armd.prefix, "remote-vanish-test").unwrap();
    let mut child = arm_traj(&armd, &config, Some(&bridge), &["circle"]);
    tracking_a_second(&conn, &mut child);
    assert_eq!(
        status(&armd)["control"]["name"],
        "arm-zenoh",
        "the bridge holds for it"
    );
    child.kill().unwrap();
    child.wait().unwrap();
    // Zenoh closes the dead client's session with its TCP connection; the bridge sees the
    // client's liveliness token go and gives control back. The daemon meanwhile runs out
    // the buffered points, stops along the path and holds.
    let t0 = Instant::now();
    while !bridge.log().contains("released control (client") {
        assert!(t0.elapsed() < Duration::from_secs(15), "{}", bridge.log());
        std::thread::sleep(Duration::from_millis(20));
    }
    wait_state(&conn, Duration::from_secs(10), "hold", |s| {
        s.mode == Mode::Hold.code()
    });
    let st = status(&armd);
    assert!(st["control"].is_null(), "{st}");
    assert_eq!(st["faults"], serde_json::json!([]), "{st}");
    // Another remote client can take the arm at once.
    let out = finish(
        arm_traj(
            &armd,
            &config,
            Some(&bridge),
            &["--json", "cubic", "--amplitude", "0.1"],
        ),
        Duration::from_secs(60),
    );
    assert_eq!(report(&out)["completed"], Value::Bool(true));
}

#[test]
fn a_stopped_remote_client_is_released_when_its_lease_runs_out_and_the_arm_holds() {
    let (armd, config, bridge) = start("remote_sigstop");
    assert!(armd.armctl("enable", &[]).status.success());
    let conn = Connection::connect(&armd.prefix, "remote-sigstop-test").unwrap();
    // A 1 s lease (Zenoh's default is 10 s): the bridge gives up on a silent client after
    // that long, as it would on a cut network.
    let lease = config.with_file_name("lease.json5");
    std::fs::write(&lease, "{ transport: { link: { tx: { lease: 1000 } } } }").unwrap();
    let target = [
        &bridge.remote_args()[..],
        &["--zenoh-config", lease.to_str().unwrap()],
    ]
    .concat();
    let mut child = traj::command(&target, Some(&config), &["circle"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    tracking_a_second(&conn, &mut child);
    armd_tests::signal(child.id(), libc::SIGSTOP);
    let stopped = Instant::now();
    // The buffer (2 s of look-ahead) runs out: the arm comes to rest along the path, holds.
    wait_state(&conn, Duration::from_secs(10), "hold", |s| {
        s.mode == Mode::Hold.code()
    });
    while !bridge.log().contains("released control (client") {
        assert!(
            stopped.elapsed() < Duration::from_secs(15),
            "{}",
            bridge.log()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let st = status(&armd);
    assert!(st["control"].is_null(), "{st}");
    assert_eq!(st["faults"], serde_json::json!([]), "{st}");
    child.kill().unwrap();
    child.wait().unwrap();
}

#[test]
fn a_restarted_bridge_serves_the_same_daemon_again() {
    let (armd, _config, mut bridge) = start("remote_restart");
    bridge.child.kill().unwrap();
    bridge.child.wait().unwrap();
    let again = Bridge::start(&armd.prefix, "remote_restart2", &[]);
    let out = Command::new(bin("armctl"))
        .arg("enable")
        .args(again.remote_args())
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    assert_eq!(status(&armd)["mode"], "hold");
    drop(bridge);
}
