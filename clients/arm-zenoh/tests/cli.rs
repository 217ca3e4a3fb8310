//! Bad input gets exit 2 and a message that names it; a missing daemon exit 1. (The bridge
//! serving a live daemon is tested end to end in `tests/tests/remote_e2e.rs`.)

use std::process::Command;

fn run(args: &[&str]) -> (i32, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_arm-zenoh"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn no_endpoint_a_bad_robot_name_or_domain_is_refused_by_name() {
    let (code, err) = run(&["--prefix", "nobody_here/"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--listen, --connect or --config"), "{err}");
    let (code, err) = run(&["--robot", "a/b", "--listen", "tcp/127.0.0.1:1"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("`a/b` is not a valid robot name"), "{err}");
    let (code, err) = run(&["--ros-domain", "233", "--listen", "tcp/127.0.0.1:1"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("233"), "{err}");
    let (code, err) = run(&["--config", "/nonexistent/zenoh.json5"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("/nonexistent/zenoh.json5"), "{err}");
}

#[test]
fn without_a_daemon_it_names_the_prefix_and_exits_1() {
    let (code, err) = run(&["--prefix", "nobody_here/", "--listen", "tcp/127.0.0.1:1"]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("nobody_here/"), "{err}");
}
