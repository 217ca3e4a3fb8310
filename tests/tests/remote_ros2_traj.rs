//! ROS 2's `/arm/joint_trajectory` through a real `arm-zenoh`: a JointTrajectory published
//! as rmw_zenoh_cpp would (serialized by rosbags, not by the project) goes into the
//! daemon's buffer by joint_trajectory_controller's rules (armd_plan::ros, as arm-ros2's on
//! DDS); a newer one replaces it without a stop; bad ones are refused by name and move
//! nothing.

use armd_client::Connection;
use armd_ipc_types::Mode;
use armd_tests::bridge::{python_has_zenoh, Bridge};
use armd_tests::daemon::{wait_state, Armd};
use armd_tests::{scratch_dir, stderr, stdout};
use std::process::Command;
use std::time::{Duration, Instant};

/// As in arm_traj_e2e.rs: a speed limit a skipped deadline's estimate does not trip.
const CONFIG: &str = "[limits]\nqd_max_rad_s = [40.0, 40.0, 40.0]\n";

fn send(bridge: &Bridge, spec: &str) {
    let o = Command::new("python3")
        .arg(concat!(env!("CARGO_MANIFEST_DIR"), "/python/ros2_send.py"))
        .args([&bridge.endpoint, "0", spec])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        stdout(&o).trim(),
        "matched",
        "the bridge's subscription was not seen"
    );
}

fn wait_log(bridge: &Bridge, what: &str, count: usize) {
    let t0 = Instant::now();
    while bridge.log().matches(what).count() < count {
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "no {what}:\n{}",
            bridge.log()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn a_joint_trajectory_from_ros2_runs_through_the_buffer_and_bad_ones_move_nothing() {
    if !python_has_zenoh() {
        return;
    }
    let config = scratch_dir("ros2_traj").join("armd.toml");
    std::fs::write(&config, CONFIG).unwrap();
    let cfg = config.to_str().unwrap();
    let armd = Armd::start("ros2_traj", &["--config", cfg]);
    let mut bridge = Bridge::start(&armd.prefix, "ros2_traj", &[]);
    assert!(armd.armctl("enable", &[]).status.success());
    let conn = Connection::connect(&armd.prefix, "ros2-traj-test").unwrap();

    // Names in another order than armd's: the bridge maps them.
    send(
        &bridge,
        r#"{"names": ["joint3", "joint1", "joint2"], "points": [[1.5, [1.4, 0.2, 2.9]], [3.0, [1.3, 0.3, 2.8]]]}"#,
    );
    bridge.wait_log("accepted", Duration::from_secs(10));
    wait_log(&bridge, "/arm/joint_trajectory: done", 1);
    let held = wait_state(&conn, Duration::from_secs(5), "hold", |s| {
        s.mode == Mode::Hold.code()
    });
    for (got, want) in held.q_des.iter().zip([0.3, 2.8, 1.3]) {
        assert!((got - want).abs() < 1e-6, "held at {:?}", held.q_des);
    }

    // A joint set that is not the arm's, and a target outside the soft limits: refused,
    // named, and the arm stays where it is.
    send(
        &bridge,
        r#"{"names": ["a", "b", "c"], "points": [[1.0, [0, 0, 0]]]}"#,
    );
    wait_log(&bridge, "refused: joint_names", 1);
    let s = wait_state(&conn, Duration::from_secs(5), "state", |_| true);
    assert_eq!(s.mode, Mode::Hold.code());
    for (got, want) in s.q_des.iter().zip([0.3, 2.8, 1.3]) {
        assert!((got - want).abs() < 1e-6, "moved to {:?}", s.q_des);
    }
    send(
        &bridge,
        r#"{"names": ["joint1", "joint2", "joint3"], "points": [[1.0, [0.3, 9.0, 1.3]]]}"#,
    );
    wait_log(
        &bridge,
        "refused: point 0: joint2 at 9.0000 rad is outside its soft limits",
        1,
    );

    // A newer message 0.8 s into a 2 s one replaces it: the daemon tracks throughout (no
    // hold in between), one "done", holding the newer one's point.
    let states = conn.state_subscriber().unwrap();
    let mut modes = Vec::new();
    // Every state's mode while waiting (the subscriber holds 256 samples).
    let mut record_until = |what: &str, count: usize| {
        let t0 = Instant::now();
        while bridge.log().matches(what).count() < count {
            assert!(t0.elapsed() < Duration::from_secs(60), "no {what}");
            states.drain(|s| modes.push(s.mode));
            std::thread::sleep(Duration::from_millis(20));
        }
        states.drain(|s| modes.push(s.mode));
    };
    send(
        &bridge,
        r#"{"names": ["joint1", "joint2", "joint3"], "points": [[2.0, [0.6, 2.6, 1.1]]]}"#,
    );
    record_until("accepted", 2);
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_millis(800) {
        record_until("accepted", 2);
        std::thread::sleep(Duration::from_millis(20));
    }
    send(
        &bridge,
        r#"{"names": ["joint1", "joint2", "joint3"], "points": [[1.0, [0.1, 2.9, 1.2]]]}"#,
    );
    record_until("accepted", 3);
    record_until("/arm/joint_trajectory: done", 2);
    let first = modes
        .iter()
        .position(|&m| m == Mode::Tracking.code())
        .unwrap();
    let last = modes
        .iter()
        .rposition(|&m| m == Mode::Tracking.code())
        .unwrap();
    assert!(
        modes[first..=last]
            .iter()
            .all(|&m| m == Mode::Tracking.code()),
        "held between the two trajectories"
    );
    let held = wait_state(&conn, Duration::from_secs(5), "hold", |s| {
        s.mode == Mode::Hold.code()
    });
    for (got, want) in held.q_des.iter().zip([0.1, 2.9, 1.2]) {
        assert!((got - want).abs() < 1e-6, "held at {:?}", held.q_des);
    }
}
