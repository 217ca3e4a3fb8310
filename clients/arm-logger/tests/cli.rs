//! The binary starts, describes itself and fails cleanly without a daemon (recording
//! against the real daemon is tested in `tests/tests/arm_logger_e2e.rs`). This test also
//! makes `cargo test --workspace` build the binary for those end-to-end tests.

use std::process::Command;

fn logger(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_arm-logger"))
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn help_lists_the_options_and_the_inspect_subcommand() {
    let out = logger(&["--help"]);
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    for word in [
        "--prefix",
        "--out",
        "--format",
        "--rotate-mb",
        "--rotate-s",
        "--duration",
        "--buffer",
        "--name",
        "--wait",
        "--json",
        "--poll-ms",
        "inspect",
    ] {
        assert!(text.contains(word), "{word}: {text}");
    }
}

#[test]
fn bad_arguments_exit_2() {
    assert_eq!(logger(&[]).status.code(), Some(2), "--out is required");
    assert_eq!(
        logger(&["--out", "x", "--format", "xml"]).status.code(),
        Some(2)
    );
    assert_eq!(
        logger(&["--out", "x", "--rotate-mb", "0"]).status.code(),
        Some(2)
    );
}

#[test]
fn no_daemon_exits_1_and_says_so() {
    let dir = std::env::temp_dir().join(format!("arm-logger-cli-{}", std::process::id()));
    let prefix = format!("t_logger_cli_nodaemon_{}/", std::process::id());
    let out = logger(&["--prefix", &prefix, "--out", dir.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no armd is running on prefix"), "{err}");
    // Nothing was recorded, so no file was created.
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn inspect_refuses_a_file_that_is_neither_mcap_nor_a_logger_csv() {
    let path = std::env::temp_dir().join(format!("arm-logger-cli-{}.mcap", std::process::id()));
    std::fs::write(&path, b"a,b\n0,1\n").unwrap();
    let out = logger(&["inspect", path.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("neither a readable MCAP file nor an arm-logger CSV file"),
        "{err}"
    );
    std::fs::remove_file(&path).unwrap();
}
