//! `arm-traj` for a test: one way to build its command line, to start it with its output
//! piped, and to wait for it to finish.

use crate::bin;
use std::path::Path;
use std::process::{Child, Command, Output, Stdio};
use std::time::Duration;

/// `arm-traj <target…> --no-progress [--config C] <args…>`; `target` says which daemon
/// (`["--prefix", P]`, or a bridge's `remote_args()`).
pub fn command(target: &[&str], config: Option<&Path>, args: &[&str]) -> Command {
    let mut c = Command::new(bin("arm-traj"));
    c.args(target).arg("--no-progress");
    if let Some(config) = config {
        c.arg("--config").arg(config);
    }
    c.args(args);
    c
}

/// Starts `cmd` with stdout and stderr piped, for [`finish`].
pub fn spawn(cmd: &mut Command) -> Child {
    cmd.stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn arm-traj")
}

/// Waits for arm-traj to finish: [`crate::finish`].
pub fn finish(child: Child, timeout: Duration) -> Output {
    crate::finish(child, timeout, "arm-traj")
}
