//! A real `armd` process for one test: its own service prefix, a real `NOTIFY_SOCKET`
//! that collects its sd_notify messages, stopped with SIGTERM when dropped.
//!
//! The daemon runs as shipped: the `[rt]` section's defaults (`config/armd.toml`: control
//! thread SCHED_FIFO 80 pinned to CPU 1, memory locked, `rt.required = false`), so it gets
//! them where that is permitted (CI runs as root) and warns once and runs at normal
//! priority where not. The test process and the clients it starts stay at normal priority,
//! below the loop, as on a controller: a busy machine then delays the clients, not the
//! daemon, and the tests see the daemon's own behaviour. [`Armd::control_thread_policy`]
//! says which it got.

use crate::bin;
use armd_client::Connection;
use armd_ipc_types::{CommandCode, Reply, State};
use std::os::unix::net::UnixDatagram;
use std::path::PathBuf;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// A running `armd` for one test (see the module documentation); stopped when dropped.
pub struct Armd {
    /// The process.
    pub child: Child,
    /// Its service prefix, `t_<test>_<pid>/`.
    pub prefix: String,
    notify_path: PathBuf,
    /// Every sd_notify datagram received so far, read by a background thread so that the
    /// socket's queue never fills.
    notices: Arc<Mutex<Vec<String>>>,
}

impl Armd {
    /// Starts `armd` on a prefix unique to `test` and waits for READY=1.
    pub fn start(test: &str, extra: &[&str]) -> Armd {
        let prefix = format!("t_{test}_{}/", std::process::id());
        Self::start_on(&prefix, test, extra)
    }

    /// As [`Armd::start`], on the service prefix `prefix`.
    pub fn start_on(prefix: &str, test: &str, extra: &[&str]) -> Armd {
        let notify_path =
            std::env::temp_dir().join(format!("armd-notify-{test}-{}", std::process::id()));
        let _ = std::fs::remove_file(&notify_path);
        let notify = UnixDatagram::bind(&notify_path).expect("bind NOTIFY_SOCKET");
        let notices = Arc::new(Mutex::new(Vec::new()));
        let sink = Arc::clone(&notices);
        // Ends when the test process does; the socket file is removed on drop.
        std::thread::spawn(move || {
            let mut buf = [0u8; 4096];
            while let Ok(n) = notify.recv(&mut buf) {
                let text = String::from_utf8_lossy(&buf[..n]).into_owned();
                sink.lock().unwrap().push(text);
            }
        });
        let child = Command::new(bin("armd"))
            // The shipped real-time settings (see the module documentation).
            .args(["--prefix", prefix])
            .args(extra)
            .env("NOTIFY_SOCKET", &notify_path)
            .env("WATCHDOG_USEC", "200000")
            .stdout(Stdio::null())
            // A file, not a pipe nobody reads: a full pipe would block the daemon's logging.
            .stderr(
                std::fs::File::create(
                    std::env::temp_dir().join(format!("armd-{test}-{}.log", std::process::id())),
                )
                .expect("log file"),
            )
            .spawn()
            .expect("spawn armd");
        let mut armd = Armd {
            child,
            prefix: prefix.to_string(),
            notify_path,
            notices,
        };
        armd.wait_notice("READY=1", Duration::from_secs(15));
        armd
    }

    /// The scheduling of the daemon's control thread (`armd-rt`): `Some(priority)` when it
    /// runs SCHED_FIFO, `None` when at normal priority (real-time not permitted here).
    pub fn control_thread_policy(&self) -> Option<i32> {
        let pid = self.child.id();
        let tasks = std::fs::read_dir(format!("/proc/{pid}/task")).expect("armd's tasks");
        for task in tasks.map(|t| t.unwrap().path()) {
            let comm = std::fs::read_to_string(task.join("comm")).unwrap_or_default();
            if comm.trim() != "armd-rt" {
                continue;
            }
            let tid: libc::pid_t = task.file_name().unwrap().to_str().unwrap().parse().unwrap();
            // SAFETY: plain queries of a thread of our own child; `param` is writable.
            let policy = unsafe { libc::sched_getscheduler(tid) };
            let mut param = libc::sched_param { sched_priority: 0 };
            let got = unsafe { libc::sched_getparam(tid, &mut param) };
            return (policy == libc::SCHED_FIFO && got == 0).then_some(param.sched_priority);
        }
        panic!("armd has no armd-rt thread");
    }

    /// Every sd_notify message received so far.
    pub fn notices(&self) -> Vec<String> {
        self.notices.lock().unwrap().clone()
    }

    /// Waits until an sd_notify message contains `what`; panics after `timeout`.
    pub fn wait_notice(&mut self, what: &str, timeout: Duration) {
        let deadline = Instant::now() + timeout;
        while Instant::now() < deadline {
            if self.notices().iter().any(|n| n.contains(what)) {
                return;
            }
            let exited = self.child.try_wait().ok().flatten();
            std::thread::sleep(Duration::from_millis(10));
            // Messages sent before an exit may still be in flight: look once more.
            if exited.is_some() && !self.notices().iter().any(|n| n.contains(what)) {
                panic!(
                    "armd exited with {exited:?} before {what}; got {:?}",
                    self.notices()
                );
            }
        }
        panic!(
            "no {what} from armd within {timeout:?}; got {:?}",
            self.notices()
        );
    }

    /// Sends SIGTERM and waits for the exit (SIGKILL after 10 s).
    pub fn terminate(&mut self) -> ExitStatus {
        self.signal(libc::SIGTERM);
        let deadline = Instant::now() + Duration::from_secs(10);
        loop {
            if let Some(status) = self.child.try_wait().expect("wait") {
                return status;
            }
            if Instant::now() > deadline {
                let _ = self.child.kill();
                return self.child.wait().expect("wait");
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// SIGKILL, as a crash would: no shutdown, no cleanup. Waits for the exit.
    pub fn kill(&mut self) -> ExitStatus {
        self.signal(libc::SIGKILL);
        self.child.wait().expect("wait")
    }

    /// Sends `sig` to the daemon.
    pub fn signal(&self, sig: libc::c_int) {
        crate::signal(self.child.id(), sig);
    }

    /// Runs `armctl` against this daemon: `armctl <sub> --prefix P <args…>`.
    pub fn armctl(&self, sub: &str, args: &[&str]) -> std::process::Output {
        crate::armctl_on(&self.prefix, sub, args)
    }
}

impl Drop for Armd {
    fn drop(&mut self) {
        if self.child.try_wait().ok().flatten().is_none() {
            self.terminate();
        }
        let _ = std::fs::remove_file(&self.notify_path);
    }
}

/// Polls the daemon's state until `cond` holds; panics with `what` after `timeout`.
pub fn wait_state(
    conn: &Connection,
    timeout: Duration,
    what: &str,
    cond: impl Fn(&State) -> bool,
) -> State {
    let sub = conn.state_subscriber_with_buffer(1).unwrap();
    let deadline = Instant::now() + timeout;
    let mut last = None;
    while Instant::now() < deadline {
        if let Some(s) = sub.next(Duration::from_millis(50)) {
            if cond(&s) {
                return s;
            }
            last = Some(s);
        }
    }
    panic!("{what}: not reached within {timeout:?}; last state {last:?}");
}

/// What a refused command must leave as it was: the daemon's mode, controller, gains and
/// control holder, asked of `conn` now, are those of `before`; `what` names the command.
pub fn assert_settings_unchanged(conn: &Connection, before: &Reply, what: &str) {
    let now = conn
        .request(
            armd_client::command(CommandCode::GetStatus),
            Duration::from_secs(3),
        )
        .expect("status");
    let settings = |r: &Reply| (r.mode, r.controller, r.gains, r.holder_pid);
    assert_eq!(settings(&now), settings(before), "{what} changed the arm");
}
