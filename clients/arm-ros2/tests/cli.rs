//! Bad input gets exit 2 and a message that names it; a missing daemon exit 1. (The node in
//! a real ROS 2 graph is tested end to end in `tests/tests/ros2_node.rs`.)

use std::process::Command;

fn run(args: &[&str], env: &[(&str, &str)]) -> (i32, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_arm-ros2"))
        .args(args)
        .envs(env.iter().copied())
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn bad_ros_variables_a_bad_rate_and_a_missing_daemon_are_refused_by_name() {
    let (code, err) = run(&[], &[("ROS_DOMAIN_ID", "300")]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("ROS_DOMAIN_ID must be 0..=232, got \"300\""),
        "{err}"
    );
    let (code, err) = run(&[], &[("ROS_AUTOMATIC_DISCOVERY_RANGE", "lan")]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("ROS_AUTOMATIC_DISCOVERY_RANGE"), "{err}");
    let (code, err) = run(&[], &[("RMW_IMPLEMENTATION", "rmw_zenoh_cpp")]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("run arm-zenoh"), "{err}");
    let (code, err) = run(&["--rate-hz", "5000"], &[]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--rate-hz 5000"), "{err}");
    let (code, err) = run(&["--rate-hz", "0"], &[]);
    assert_eq!(code, 2, "{err}");
    let (code, err) = run(
        &["--prefix", "nobody_here_ros2/"],
        &[("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")],
    );
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("nobody_here_ros2/"), "{err}");
}
