//! A running `arm-logger` for the end-to-end tests: its stderr collected line by line, its
//! summary read back.

use crate::{bin, stderr, stdout};
use serde_json::Value;
use std::io::{BufRead, BufReader};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// A running logger whose stderr is collected line by line; killed when dropped.
pub struct Logger {
    child: Child,
    lines: Arc<Mutex<Vec<String>>>,
    reader: Option<std::thread::JoinHandle<()>>,
}

impl Logger {
    /// Starts `arm-logger <args…>`.
    pub fn spawn(args: &[&str]) -> Logger {
        Self::spawn_command(Command::new(bin("arm-logger")).args(args))
    }

    /// Starts `cmd` (a logger, or something that runs one) with piped stdout and stderr.
    pub fn spawn_command(cmd: &mut Command) -> Logger {
        let mut child = cmd
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("spawn arm-logger");
        let lines = Arc::new(Mutex::new(Vec::new()));
        let err = child.stderr.take().unwrap();
        let sink = lines.clone();
        let reader = std::thread::spawn(move || {
            for line in BufReader::new(err).lines().map_while(Result::ok) {
                sink.lock().unwrap().push(line);
            }
        });
        Logger {
            child,
            lines,
            reader: Some(reader),
        }
    }

    /// Its stderr so far.
    pub fn stderr_text(&self) -> String {
        self.lines.lock().unwrap().join("\n")
    }

    /// Waits until a stderr line contains `what`.
    pub fn wait_stderr(&mut self, what: &str, timeout: Duration) {
        let deadline = Instant::now() + timeout;
        while Instant::now() < deadline {
            if self.lines.lock().unwrap().iter().any(|l| l.contains(what)) {
                return;
            }
            if let Some(status) = self.child.try_wait().unwrap() {
                panic!(
                    "arm-logger exited ({status}) before `{what}`:\n{}",
                    self.stderr_text()
                );
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        panic!("no `{what}` within {timeout:?}:\n{}", self.stderr_text());
    }

    /// Sends `sig` to the logger.
    pub fn signal(&self, sig: libc::c_int) {
        crate::signal(self.child.id(), sig);
    }

    /// Waits for the exit (up to `timeout`): status, stdout, stderr.
    pub fn finish(mut self, timeout: Duration) -> (ExitStatus, String, String) {
        let deadline = Instant::now() + timeout;
        let status = loop {
            if let Some(s) = self.child.try_wait().unwrap() {
                break s;
            }
            if Instant::now() > deadline {
                let _ = self.child.kill();
                panic!("arm-logger did not exit:\n{}", self.stderr_text());
            }
            std::thread::sleep(Duration::from_millis(20));
        };
        let mut out = String::new();
        std::io::Read::read_to_string(self.child.stdout.as_mut().unwrap(), &mut out).unwrap();
        self.reader.take().unwrap().join().unwrap();
        (status, out, self.stderr_text())
    }
}

impl Drop for Logger {
    fn drop(&mut self) {
        if self.child.try_wait().ok().flatten().is_none() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// Runs a logger to completion (it must end by itself: --duration).
pub fn run_logger(args: &[&str]) -> (Value, String) {
    let out = Command::new(bin("arm-logger"))
        .args(args)
        .output()
        .expect("spawn arm-logger");
    assert!(
        out.status.success(),
        "arm-logger failed ({}):\nstdout: {}\nstderr: {}",
        out.status,
        stdout(&out),
        stderr(&out)
    );
    let summary: Value = serde_json::from_str(stdout(&out).trim())
        .unwrap_or_else(|e| panic!("summary is not JSON ({e}): {}", stdout(&out)));
    (summary, stderr(&out))
}
