//! The binary on its own: help, and input that is refused before any daemon is asked (the
//! behaviour against a running daemon is tested in the workspace's `tests/`).

use std::process::{Command, Output};

fn arm_traj(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_arm-traj"))
        .args(args)
        // A prefix no daemon serves.
        .args([
            "--prefix",
            &format!("t_arm_traj_cli_{}/", std::process::id()),
        ])
        .output()
        .unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn help_lists_the_trajectory_kinds() {
    let out = Command::new(env!("CARGO_BIN_EXE_arm-traj"))
        .arg("--help")
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    for word in [
        "step",
        "cubic",
        "circle",
        "infinity",
        "excite",
        "file",
        "--json",
        "--no-progress",
    ] {
        assert!(text.contains(word), "{text}");
    }
}

#[test]
fn a_bad_waypoint_file_is_refused_naming_the_line() {
    let dir = std::env::temp_dir().join(format!("arm-traj-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("bad.csv");
    std::fs::write(&f, "t,q1,q2,q3\n0,0,3.14,1.57\n1,0,3.0,oops\n").unwrap();
    let out = arm_traj(&["file", f.to_str().unwrap()]);
    let _ = std::fs::remove_dir_all(&dir);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("bad.csv: line 3: `oops` is not a number"),
        "{}",
        stderr(&out)
    );
}

#[test]
fn bad_flags_exit_2_and_no_daemon_exits_1() {
    let out = arm_traj(&["circle", "--radius", "-1"]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    let out = arm_traj(&["circle"]);
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("no armd is running"),
        "{}",
        stderr(&out)
    );
}
