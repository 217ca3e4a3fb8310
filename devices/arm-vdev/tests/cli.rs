//! The binary starts, opens a pseudo-terminal and prints its path first. (The protocol
//! behind it is tested end to end against armd in `tests/tests/serial_e2e.rs`.)

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};

#[test]
fn prints_the_path_of_a_pseudo_terminal_that_exists() {
    let mut child = Command::new(env!("CARGO_BIN_EXE_arm-vdev"))
        .args(["--close-after-s", "5"])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut first = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut first)
        .unwrap();
    let path = first.trim();
    let exists = std::path::Path::new(path).exists();
    let _ = child.kill();
    let _ = child.wait();
    assert!(path.starts_with("/dev/pts/"), "first line: {first:?}");
    assert!(exists, "{path} does not exist");
}
