//! The daemon binary starts and reports its version.

use std::process::Command;

#[test]
fn reports_its_version() {
    let out = Command::new(env!("CARGO_BIN_EXE_armd"))
        .arg("--version")
        .output()
        .unwrap();
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stdout).starts_with("armd "));
}
