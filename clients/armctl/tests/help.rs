//! The binary starts and describes itself (its full behaviour is tested in `tests/`).

use std::process::Command;

#[test]
fn help_lists_the_subcommands() {
    let out = Command::new(env!("CARGO_BIN_EXE_armctl"))
        .arg("--help")
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    for sub in [
        "ik",
        "fk",
        "sim",
        "status",
        "enable",
        "disable",
        "estop",
        "reset",
        "hold",
        "move",
        "controller",
        "gains",
        "watch",
    ] {
        assert!(text.contains(sub), "{text}");
    }
}
