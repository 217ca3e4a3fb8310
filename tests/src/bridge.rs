//! A real `arm-zenoh` process for one test, serving a test's daemon on a loopback port of
//! its own, stopped with SIGTERM when dropped.

use crate::bin;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// A running `arm-zenoh` for one test.
pub struct Bridge {
    /// The process.
    pub child: Child,
    /// Where it listens, `tcp/127.0.0.1:<port>`.
    pub endpoint: String,
    /// The robot name of its keys (`armd/<robot>/…`), unique to this test process.
    pub robot: String,
    /// The file its stderr goes to.
    pub log: PathBuf,
}

/// A loopback TCP port nobody listens on now (the kernel's pick, released for the bridge).
pub fn free_port() -> u16 {
    let l = std::net::TcpListener::bind("127.0.0.1:0").expect("bind 127.0.0.1:0");
    l.local_addr().unwrap().port()
}

impl Bridge {
    /// Starts `arm-zenoh --listen tcp/127.0.0.1:<free port>` for the daemon on `prefix`
    /// and waits until it says it serves.
    pub fn start(prefix: &str, test: &str, extra: &[&str]) -> Bridge {
        let endpoint = format!("tcp/127.0.0.1:{}", free_port());
        Self::start_at(prefix, test, &endpoint, extra)
    }

    /// As [`Bridge::start`], listening on `endpoint`.
    pub fn start_at(prefix: &str, test: &str, endpoint: &str, extra: &[&str]) -> Bridge {
        let endpoint = endpoint.to_string();
        let robot = format!("t{}", std::process::id());
        let log = std::env::temp_dir().join(format!("arm-zenoh-{test}-{}.log", std::process::id()));
        let child = Command::new(bin("arm-zenoh"))
            .args(["--prefix", prefix, "--robot", &robot, "--listen", &endpoint])
            .args(extra)
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(&log).expect("log file"))
            .spawn()
            .expect("spawn arm-zenoh");
        let mut b = Bridge {
            child,
            endpoint,
            robot,
            log,
        };
        b.wait_log("serving", Duration::from_secs(20));
        b
    }

    /// The bridge's stderr so far.
    pub fn log(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }

    /// Waits for `what` in the bridge's stderr; panics with the log if it exits first.
    pub fn wait_log(&mut self, what: &str, limit: Duration) {
        let t0 = Instant::now();
        while !self.log().contains(what) {
            if let Ok(Some(st)) = self.child.try_wait() {
                panic!("arm-zenoh exited ({st}) before `{what}`:\n{}", self.log());
            }
            assert!(
                t0.elapsed() < limit,
                "no `{what}` from arm-zenoh within {limit:?}:\n{}",
                self.log()
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// `--remote <endpoint> --robot <robot>`, for a client's command line.
    pub fn remote_args(&self) -> [&str; 4] {
        ["--remote", &self.endpoint, "--robot", &self.robot]
    }
}

impl Drop for Bridge {
    fn drop(&mut self) {
        // SIGTERM, so the bridge releases what it holds and closes its session.
        crate::signal(self.child.id(), libc::SIGTERM);
        let _ = self.child.wait();
    }
}

/// Whether python3 has the remote tests' packages (tests/python/requirements.txt), by
/// [`crate::need`]'s policy: without them the test is skipped, or fails where required.
pub fn python_has_zenoh() -> bool {
    crate::need::require(crate::need::PY_REMOTE)
}
