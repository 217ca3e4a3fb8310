//! The serial path end to end: `arm-vdev` (the motor board behind a real pseudo-terminal,
//! with fault injection) and `armd --plant serial` on it, for serial_e2e.rs and
//! serial_faults.rs.

use crate::{bin, stderr, stdout};
use armd_client::{Connection, StateSubscriber};
use armd_ipc_types::{Diagnostics, State};
use serde_json::Value;
use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{self, Receiver};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

/// The serial tests of one file run one at a time: each runs a 1 kHz daemon and a 1 kHz
/// device, and the link watchdog (20 ms) must not see this machine's scheduling as a dead
/// link.
pub fn one_at_a_time() -> MutexGuard<'static, ()> {
    ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner())
}

/// A running `arm-vdev`: its pseudo-terminal path and its stdout lines (JSON events).
/// The SCHED_FIFO priority of the serial tests' daemon and device. The link is a 1 kHz
/// conversation with a 20 ms watchdog; at normal priority, a machine busy with builds
/// starves either side for longer than that, and the tests would see the machine instead
/// of the link. Where real-time scheduling is not permitted both warn and run normally.
pub const RT_PRIORITY: &str = "20";

/// A running `arm-vdev` (the virtual motor board on a pty), its JSON events read as they
/// come; killed when dropped.
pub struct Vdev {
    /// The process.
    pub child: Child,
    /// The pseudo-terminal it serves, for armd's `--port`.
    pub path: String,
    lines: Receiver<String>,
    seen: Vec<Value>,
}

impl Vdev {
    /// Starts `arm-vdev` at [`RT_PRIORITY`] with `args` and waits for its pty.
    pub fn start(args: &[&str]) -> Vdev {
        let mut child = Command::new(bin("arm-vdev"))
            .args(["--priority", RT_PRIORITY])
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .expect("spawn arm-vdev");
        let (tx, lines) = mpsc::channel();
        let out = child.stdout.take().unwrap();
        std::thread::spawn(move || {
            for line in BufReader::new(out).lines().map_while(Result::ok) {
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        let path = lines
            .recv_timeout(Duration::from_secs(10))
            .expect("arm-vdev prints its path first");
        assert!(path.starts_with("/dev/"), "{path}");
        Vdev {
            child,
            path,
            lines,
            seen: Vec::new(),
        }
    }

    /// Waits for the JSON event `name`.
    pub fn event(&mut self, name: &str, timeout: Duration) -> Value {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(v) = self.seen.iter().find(|v| v["event"] == name) {
                return v.clone();
            }
            let left = deadline.saturating_duration_since(Instant::now());
            match self.lines.recv_timeout(left) {
                Ok(line) => self
                    .seen
                    .push(serde_json::from_str(&line).expect("a JSON line")),
                Err(_) => panic!("no {name} event from arm-vdev; got {:?}", self.seen),
            }
        }
    }

    /// The event `name` if it has arrived, without waiting.
    pub fn try_event(&mut self, name: &str) -> Option<Value> {
        while let Ok(line) = self.lines.try_recv() {
            self.seen
                .push(serde_json::from_str(&line).expect("a JSON line"));
        }
        self.seen.iter().find(|v| v["event"] == name).cloned()
    }

    /// Every event `name` that has arrived so far, in order, without waiting.
    pub fn events(&mut self, name: &str) -> Vec<Value> {
        let _ = self.try_event(name);
        self.seen
            .iter()
            .filter(|v| v["event"] == name)
            .cloned()
            .collect()
    }

    /// The `t_ns` (CLOCK_MONOTONIC, as armd's `State.t_ns`) of the event `name`.
    pub fn event_t_ns(&mut self, name: &str, timeout: Duration) -> u64 {
        self.event(name, timeout)["t_ns"].as_u64().expect("t_ns")
    }

    /// Sends `sig` to the device.
    pub fn signal(&self, sig: libc::c_int) {
        crate::signal(self.child.id(), sig);
    }

    /// Stops the device (SIGTERM) and returns its final counters.
    pub fn stop(&mut self) -> Value {
        self.signal(libc::SIGTERM);
        let stats = self.event("stats", Duration::from_secs(5));
        let _ = self.child.wait();
        stats
    }
}

impl Drop for Vdev {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// `armd --plant serial` on its own prefix. Not [`crate::daemon::Armd`]: this one sets no
/// NOTIFY_SOCKET and waits for `armctl status` instead (the serial tests are not about
/// sd_notify), and it collects the log as it comes, so tests can wait for a line.
pub struct SerialArmd {
    /// The process.
    pub child: Child,
    /// Its service prefix.
    pub prefix: String,
    log: Arc<Mutex<String>>,
}

impl SerialArmd {
    /// Starts armd on the port `port` (the device's pty or a link to it).
    pub fn start_on(test: &str, port: &str, extra: &[&str]) -> SerialArmd {
        let prefix = format!("t_{test}_{}/", std::process::id());
        let mut child = Command::new(bin("armd"))
            .args([
                "--prefix",
                &prefix,
                "--priority",
                RT_PRIORITY,
                "--cpu",
                "-1",
            ])
            .args(["--no-mlock", "--plant", "serial", "--port", port])
            .args(extra)
            .env_remove("NOTIFY_SOCKET")
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("spawn armd");
        let log = Arc::new(Mutex::new(String::new()));
        let err = child.stderr.take().unwrap();
        let sink = Arc::clone(&log);
        std::thread::spawn(move || {
            for line in BufReader::new(err).lines().map_while(Result::ok) {
                let mut l = sink.lock().unwrap();
                l.push_str(&line);
                l.push('\n');
            }
        });
        let armd = SerialArmd { child, prefix, log };
        let deadline = Instant::now() + Duration::from_secs(15);
        while !armd.armctl("status", &[]).status.success() {
            assert!(Instant::now() < deadline, "armd not up:\n{}", armd.log());
            std::thread::sleep(Duration::from_millis(50));
        }
        armd
    }

    /// armd on `port` with a link watchdog of `periods` cycles (the default is 20) and
    /// device watchdogs allowed up to 1000 ms (the tests' devices use up to that; the
    /// default bound is 100 ms). Tests about what the daemon counts and how it recovers
    /// relax the watchdog: on a machine busy with builds even a real-time process waits for
    /// the kernel's (normal priority) worker that moves bytes across a pseudo-terminal,
    /// which 20 cycles would rightly call a dead link (measured on the 2-vCPU VM with four
    /// CPU-bound processes and builds beside the tests: gaps of 100 to 500 ms).
    pub fn with_link_timeout(test: &str, port: &str, periods: u32) -> SerialArmd {
        let dir = crate::scratch_dir(&format!("{test}_cfg"));
        let cfg = dir.join("armd.toml");
        std::fs::write(
            &cfg,
            format!("[serial]\nlink_timeout_periods = {periods}\ndevice_watchdog_max_ms = 1000\n"),
        )
        .unwrap();
        Self::start_on(test, port, &["--config", cfg.to_str().unwrap()])
    }

    /// Starts armd on `vdev`'s pty.
    pub fn start(test: &str, vdev: &Vdev, extra: &[&str]) -> SerialArmd {
        Self::start_on(test, &vdev.path, extra)
    }

    /// Runs `armctl <sub> --prefix P <args…>` against this daemon.
    pub fn armctl(&self, sub: &str, args: &[&str]) -> std::process::Output {
        crate::armctl_on(&self.prefix, sub, args)
    }

    /// Everything armd logged so far.
    pub fn log(&self) -> String {
        self.log.lock().unwrap().clone()
    }

    /// Waits until the log has a line containing `what`.
    pub fn wait_log(&self, what: &str, timeout: Duration) {
        let deadline = Instant::now() + timeout;
        while !self.log().contains(what) {
            assert!(
                Instant::now() < deadline,
                "no `{what}` in armd's log within {timeout:?}:\n{}",
                self.log()
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

impl Drop for SerialArmd {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// armd on `vdev`'s pty with no extra arguments.
pub fn serial_armd(test: &str, vdev: &Vdev) -> SerialArmd {
    SerialArmd::start(test, vdev, &[])
}

/// Fails, with its output, unless the command succeeded.
pub fn ok(out: &std::process::Output) {
    assert!(
        out.status.success(),
        "stdout: {}\nstderr: {}",
        stdout(out),
        stderr(out)
    );
}

/// Stops armd (SIGTERM), checks the clean exit and returns what it logged.
pub fn log_of(mut armd: SerialArmd) -> String {
    crate::signal(armd.child.id(), libc::SIGTERM);
    let deadline = Instant::now() + Duration::from_secs(10);
    let status = loop {
        if let Some(s) = armd.child.try_wait().unwrap() {
            break s;
        }
        assert!(
            Instant::now() < deadline,
            "armd ignores SIGTERM:\n{}",
            armd.log()
        );
        std::thread::sleep(Duration::from_millis(10));
    };
    // The log thread ends with the pipe.
    std::thread::sleep(Duration::from_millis(100));
    let log = armd.log();
    assert_eq!(
        status.code(),
        Some(0),
        "armd exits cleanly ({status:?}):\n{log}"
    );
    log
}

/// The value of `name=N` in armd's shutdown counters line.
pub fn counter(log: &str, name: &str) -> u64 {
    let line = log
        .lines()
        .find(|l| l.contains("serial link counters at shutdown"))
        .unwrap_or_else(|| panic!("no counters in the log:\n{log}"));
    let key = format!("{name}=");
    let at = line.find(&key).unwrap_or_else(|| panic!("{name}: {line}")) + key.len();
    line[at..]
        .split(|c: char| !c.is_ascii_digit())
        .next()
        .unwrap()
        .parse()
        .unwrap()
}

/// Collects states until `cond` holds for one (returned with everything before it).
pub fn states_until(
    conn: &Connection,
    timeout: Duration,
    what: &str,
    cond: impl Fn(&State) -> bool,
) -> Vec<State> {
    states_until_on(&conn.state_subscriber().unwrap(), timeout, what, cond)
}

/// [`states_until`] on a subscriber made earlier (whose unread states come first).
pub fn states_until_on(
    sub: &StateSubscriber,
    timeout: Duration,
    what: &str,
    cond: impl Fn(&State) -> bool,
) -> Vec<State> {
    let deadline = Instant::now() + timeout;
    let mut got = Vec::new();
    while Instant::now() < deadline {
        let mut done = false;
        sub.drain(|s| {
            if !done {
                got.push(*s);
                done = cond(s);
            }
        });
        if done {
            return got;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    panic!("{what}: not within {timeout:?}; last {:?}", got.last());
}

/// Waits for a diagnostics sample for which `cond` holds.
pub fn diagnostics_until(
    conn: &Connection,
    timeout: Duration,
    what: &str,
    cond: impl Fn(&Diagnostics) -> bool,
) -> Diagnostics {
    let sub = conn.diagnostics_subscriber().unwrap();
    let deadline = Instant::now() + timeout;
    let mut last = None;
    while Instant::now() < deadline {
        if let Some(d) = sub.next(deadline.saturating_duration_since(Instant::now())) {
            if cond(&d) {
                return d;
            }
            last = Some(d);
        }
    }
    panic!(
        "{what}: not within {timeout:?}; last {:?}",
        last.map(|d| d.link)
    );
}

/// The tip's distance from `p`, inches.
pub fn dist_to(s: &State, p: [f64; 3]) -> f64 {
    (0..3)
        .map(|i| (s.tip_in[i] - p[i]).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// Watches the measured angles of successive states for a reading that was not the arm's.
/// A bad reading taken as valid is a spike: an angle that leaves its neighbours and comes
/// straight back at the next measurement. A step alone is no proof: on a busy machine the
/// pseudo-terminal can hold the answers back for hundreds of milliseconds, and the arm
/// then really moves (sags a little under the held torque) between two measurements.
#[derive(Debug, Default)]
pub struct Spikes {
    prev: Option<[f64; 3]>,
    last_step: [f64; 3],
    /// Largest back-and-forth of a joint angle (the smaller of the two steps), rad.
    pub worst_spike: f64,
    /// Largest change of a joint angle between two measurements, rad.
    pub worst_step: f64,
}

impl Spikes {
    /// The angles of the next state (a state that repeats the last measurement is skipped,
    /// so that a spike held for several cycles is still seen).
    pub fn push(&mut self, q: &[f64; 3]) {
        let Some(p) = self.prev.replace(*q) else {
            return;
        };
        if p == *q {
            return;
        }
        for ((&now, &before), last) in q.iter().zip(&p).zip(&mut self.last_step) {
            let step = now - before;
            self.worst_step = self.worst_step.max(step.abs());
            if step * *last < 0.0 {
                self.worst_spike = self.worst_spike.max(step.abs().min(last.abs()));
            }
            *last = step;
        }
    }
}

/// A spike above this is a reading that was not the arm's, rad: 17 encoder counts. The arm
/// holding still jitters by a count or two, and one measurement's correction after a sag
/// moves it by a few µrad.
pub const SPIKE_RAD: f64 = 1e-4;
